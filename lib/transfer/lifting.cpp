#include "transfer/lifting.hpp"

#include <cmath>

#include <fmt/format.h>

#include "core/option_check.hpp"

namespace guise::transfer {

track::Shape3D pose_normalise(const track::Shape2D& points, const track::Shape3D& model_shape,
                              const RigidPose& pose) {
  const float inv_s = 1.f / pose.scale;
  const Eigen::RowVector3f r2 = pose.rotation.row(2);
  track::Shape3D out;
  for (int i = 0; i < track::kNumPoints; ++i) {
    const Eigen::Vector3f img(points(i, 0) - pose.t.x(), points(i, 1) - pose.t.y(),
                              pose.scale * r2.dot(model_shape.row(i)));
    out.row(i) = (inv_s * (pose.rotation.transpose() * img)).transpose();
  }
  return out;
}

RigidPose pose_of(const track::FaceState& state) {
  RigidPose p;
  p.rotation = track::rotation_from_euler(state.pose.yaw_deg, state.pose.pitch_deg,
                                          state.pose.roll_deg);
  p.scale = state.pose.scale;
  p.t = Eigen::Vector2f(state.pose.tx, state.pose.ty);
  return p;
}

Result<Lifted> lift(const track::ShapeModel& model, const track::Shape2D& points,
                    const LiftOptions& options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  if (!points.allFinite()) {
    return make_error(Errc::kInvalidArgument, "lifting: landmarks contain NaN or infinity");
  }
  track::ShapeFitOptions fo;
  fo.iterations = options.iterations;
  fo.shape_prior_mm2 = options.shape_prior_mm2;
  fo.min_sigma_mm = options.min_sigma_mm;
  Lifted l;
  l.fit = track::fit_shape_model(model, points, fo);
  l.pose.rotation = l.fit.rotation;
  l.pose.scale = l.fit.pose.scale;
  l.pose.t = Eigen::Vector2f(l.fit.pose.tx, l.fit.pose.ty);
  if (!(l.pose.scale > 1e-6f) || !l.pose.rotation.allFinite() || !l.fit.shape3d.allFinite()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("lifting: the shape model does not fit the landmarks "
                                  "(scale {}); check the annotation is a face in iBUG order",
                                  l.pose.scale));
  }
  l.shape = pose_normalise(points, l.fit.shape3d, l.pose);
  return l;
}

Result<void> LiftOptions::validate() const {
  return OptionCheck("lifting options")
      .in_range("iterations", iterations, 1, 1000)
      .at_least("shape_prior_mm2", shape_prior_mm2, 0)
      .above("min_sigma_mm", min_sigma_mm, 0)
      .result();
}

}  // namespace guise::transfer
