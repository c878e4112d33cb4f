#pragma once

#include <Eigen/Core>

#include "core/result.hpp"
#include "track/face_state.hpp"
#include "track/shape_model.hpp"

namespace guise::transfer {

/// \brief A rigid weak-perspective pose: image = s R X + (t, 0).
struct RigidPose {
  Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();
  float scale = 1.f;  ///< pixels per model millimetre
  Eigen::Vector2f t = Eigen::Vector2f::Zero();
};

/// \brief Options of the lifting (eq. 2): the robust fit of the shape model.
struct LiftOptions {
  int iterations = 40;  ///< IRLS iterations; the avatar is fitted once, so afford many
  float shape_prior_mm2 = 10.f;
  float min_sigma_mm = 0.25f;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief A 2D annotation lifted to 3D (eq. 2-3).
struct Lifted {
  track::Shape3D shape = track::Shape3D::Zero();  ///< pose-normalised x-bar (eq. 3), mm
  RigidPose pose;                                 ///< the rigid part of theta
  track::ShapeFit fit;                            ///< the full fit of eq. 2
};

/// \brief Eq. 3: s^-1 R^T ([x; y; z] - [tx; ty; 0]) for each point, the depth z taken
/// from \p model_shape (pose-normalised, mm) posed by \p pose. Allocation-free.
track::Shape3D pose_normalise(const track::Shape2D& points, const track::Shape3D& model_shape,
                              const RigidPose& pose);

/// \brief The rigid pose in a tracker FaceState (rotation rebuilt from its Euler angles).
RigidPose pose_of(const track::FaceState& state);

/// \brief Lifts \p points (avatar image pixels) to a pose-normalised 3D shape by the robust
/// (Geman-McClure IRLS, sigma from the median error) fit of \p model (eq. 2), then eq. 3.
/// Errors when the points are not finite or the fit is degenerate.
Result<Lifted> lift(const track::ShapeModel& model, const track::Shape2D& points,
                    const LiftOptions& options = {});

}  // namespace guise::transfer
