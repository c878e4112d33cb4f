#pragma once

#include <array>
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "core/landmarks.hpp"

namespace guise::track {

using guise::kNumPoints;  // core/landmarks.hpp
/// \brief Number of deformation modes of the 3D shape model (models/shape_model.txt).
inline constexpr int kShapeModes = 6;

using guise::Shape2D;  // 68 image points (core/landmarks.hpp), pixels of the tracked image
/// \brief 68 model points (x right, y down, z away from the camera), millimetres.
using Shape3D = Eigen::Matrix<float, kNumPoints, 3>;
/// \brief Deformation coefficients gamma of eq. 1 (see docs/models.md for each mode).
using ShapeParams = Eigen::Matrix<float, kShapeModes, 1>;

/// \brief Head pose from the weak-perspective fit S = s R (mean + Gamma gamma) + t.
///
/// R = Rz(roll) Ry(yaw) Rx(pitch) in image axes (x right, y down, z into the scene), so
/// an in-plane image rotation adds to roll, and a horizontally mirrored face has yaw and
/// roll negated and pitch unchanged. Roll is positive clockwise on screen (the eye-line
/// angle atan2(dy, dx)); yaw is positive when the face turns towards image right
/// (the subject's left); pitch is positive when the face tilts down.
struct Pose {
  float yaw_deg = 0.f;
  float pitch_deg = 0.f;
  float roll_deg = 0.f;
  float scale = 0.f;  ///< pixels per model millimetre
  float tx = 0.f;     ///< image position of the model origin, pixels
  float ty = 0.f;
};

/// \brief One eye: pupil estimate (eq. 19) and lid opening.
///
/// The eye-corner frame has its origin at the outer corner, x towards the inner corner
/// (1 = at the inner corner) and y perpendicular to the eye line pointing down the face
/// (0 = on the corner line), both in units of the corner distance. The transfer stage
/// places the avatar's pupil at the same relative position.
struct EyeState {
  Eigen::Vector2f pupil_px = Eigen::Vector2f::Zero();   ///< pixels of the tracked image
  Eigen::Vector2f pupil_rel = Eigen::Vector2f::Zero();  ///< eye-corner frame
  float openness = 0.f;  ///< mean lid distance / corner distance (about 0.3 open, < 0.15 closed)
  bool pupil_ok = false; ///< false when the eye region was too small or flat to weigh
};

/// \brief How the points of this frame were found.
enum class TrackSource : std::uint8_t {
  kNone,      ///< no fit this frame
  kDetected,  ///< fit seeded from a face-detector box (acquisition)
  kTracked,   ///< fit seeded by NCC re-initialisation from the previous frame
};

/// \brief What the tracker knows about the face in one frame; the transfer and renderer
/// stages consume it. Plain value, copyable; no heap memory except \c reason beyond SSO.
struct FaceState {
  bool ok = false;          ///< true only when a face is tracked and the failure check passed
  float confidence = 0.f;   ///< failure-detector margin mapped to [0,1]; 0.5 at the threshold
  std::string reason;       ///< why ok is false ("no-face", "lost", "failure-check", ...)
  TrackSource source = TrackSource::kNone;
  std::int64_t timestamp_ns = 0;

  Shape2D points = Shape2D::Zero();  ///< smoothed landmarks (output); valid when ok
  Pose pose;                         ///< from the robust 3D fit of \c points
  ShapeParams shape = ShapeParams::Zero();  ///< gamma of eq. 1
  Shape3D shape3d = Shape3D::Zero();        ///< pose-normalised 3D shape, mean + Gamma gamma

  /// eyes[0]: image-left eye (points 36-41, the subject's right eye); eyes[1]: points 42-47.
  std::array<EyeState, 2> eyes{};
  float mouth_openness = 0.f;  ///< inner-lip gap (62-66) / mouth width (60-64)
};

/// \brief Short text for a TrackSource (logs, CSV debugging).
const char* to_string(TrackSource s);

}  // namespace guise::track
