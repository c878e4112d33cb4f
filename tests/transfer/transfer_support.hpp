#pragma once

#include <gtest/gtest.h>

#include "support/data.hpp"
#include "track/shape_model.hpp"

namespace guise::transfer::test {

/// \brief The committed 3D shape model of the tracker (models/shape_model.txt).
inline const track::ShapeModel& model() {
  static const track::ShapeModel m = [] {
    auto r = track::load_shape_model(guise::test::source_dir() / "models/shape_model.txt");
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
    return r.ok() ? *r : track::ShapeModel{};
  }();
  return m;
}

/// \brief s R X + t, the weak-perspective image of \p x.
inline track::Shape2D project(const track::Shape3D& x, const Eigen::Matrix3f& r, float s,
                              Eigen::Vector2f t) {
  track::Shape2D p;
  for (int i = 0; i < track::kNumPoints; ++i) {
    const Eigen::Vector3f q = s * (r * x.row(i).transpose());
    p(i, 0) = q.x() + t.x();
    p(i, 1) = q.y() + t.y();
  }
  return p;
}

/// \brief A tracker-like FaceState of the 3D shape \p x seen with the given pose; the
/// depth the tracker would give comes from the model mean.
inline track::FaceState face_state(const track::Shape3D& x, float yaw, float pitch, float roll,
                                   float s, Eigen::Vector2f t, std::int64_t ts = 0) {
  track::FaceState f;
  f.ok = true;
  f.confidence = 1.f;
  f.timestamp_ns = ts;
  f.pose = {yaw, pitch, roll, s, t.x(), t.y()};
  f.shape3d = model().mean;
  f.points = project(x, track::rotation_from_euler(yaw, pitch, roll), s, t);
  return f;
}

}  // namespace guise::transfer::test
