#pragma once
// The 68 facial points every stage shares: the tracker's fit, an avatar's annotation, the
// transfer's shapes and the renderer's mesh are all this one type.

#include <Eigen/Core>

namespace guise {

/// \brief Number of landmarks (iBUG-68 layout, the order dlib's predictor and menpo use).
inline constexpr int kNumPoints = 68;

/// \brief 68 image points, one row per landmark, (x, y) in pixels of their image.
using Shape2D = Eigen::Matrix<float, kNumPoints, 2>;

/// \brief A run of consecutive landmark indices, [first, first + count).
struct PointRange {
  int first;
  int count;
  constexpr int end() const { return first + count; }
  constexpr int last() const { return first + count - 1; }
  constexpr bool contains(int i) const { return i >= first && i < end(); }
};

/// \brief The iBUG-68 regions and the single points the code names. "Right" and "left" are
/// the person's own: their right eye is on the image's left.
namespace landmark {

inline constexpr PointRange kJaw{0, 17};        ///< ear to ear along the chin
inline constexpr PointRange kRightBrow{17, 5};  ///< outer to inner end
inline constexpr PointRange kLeftBrow{22, 5};   ///< inner to outer end
inline constexpr PointRange kBrows{17, 10};
inline constexpr PointRange kNoseBridge{27, 4};  ///< top to tip
inline constexpr PointRange kNostrils{31, 5};    ///< the nose's base, right to left
inline constexpr PointRange kNose{27, 9};
inline constexpr PointRange kRightEye{36, 6};  ///< outer corner, upper lid, inner corner, lower lid
inline constexpr PointRange kLeftEye{42, 6};   ///< inner corner, upper lid, outer corner, lower lid
inline constexpr PointRange kOuterLips{48, 12};  ///< from the right corner, upper lip first
inline constexpr PointRange kInnerLips{60, 8};   ///< from the right corner, upper lip first
inline constexpr PointRange kMouth{48, 20};      ///< outer and inner lips

inline constexpr int kChin = 8;
inline constexpr int kRightEyeOuter = 36, kRightEyeInner = 39;
inline constexpr int kLeftEyeInner = 42, kLeftEyeOuter = 45;
inline constexpr int kNoseTip = 30, kNoseBase = 33;
inline constexpr int kMouthRight = 48, kMouthLeft = 54;    ///< outer lip corners
inline constexpr int kUpperLipTop = 51, kLowerLipBottom = 57;  ///< outer lips' midpoints
inline constexpr int kInnerRight = 60, kInnerLeft = 64;    ///< inner lip corners
inline constexpr int kInnerTop = 62, kInnerBottom = 66;    ///< inner lips' midpoints

/// \brief Eye \p e's six points: 0 the right eye, 1 the left (avatar pupils use this order).
constexpr PointRange eye(int e) { return e == 0 ? kRightEye : kLeftEye; }
/// \brief Eye \p e's corners, for e = 0 (right) and 1 (left). The right eye lists its outer
/// corner first and the left its inner one, so these are not first/last of eye(e).
constexpr int eye_outer(int e) { return e == 0 ? kRightEyeOuter : kLeftEyeOuter; }
constexpr int eye_inner(int e) { return e == 0 ? kRightEyeInner : kLeftEyeInner; }

}  // namespace landmark

/// \brief Distance between the outer eye corners: the face's unit of size.
template <typename Derived>
typename Derived::Scalar eye_distance(const Eigen::MatrixBase<Derived>& s) {
  return (s.row(landmark::kLeftEyeOuter) - s.row(landmark::kRightEyeOuter)).norm();
}

}  // namespace guise
