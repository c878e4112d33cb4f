#include "track/shape_model.hpp"


#include <gtest/gtest.h>

#include "support/data.hpp"
#include "track/pts.hpp"

namespace guise::track {
namespace {

constexpr float kPoseToleranceDeg = 0.5f;   // exact synthetic projections
constexpr float kSymmetryToleranceMm = 1e-3f;

ShapeModel model() {
  auto m = parse_shape_model(guise::test::committed_model("shape_model.txt"), "models/shape_model.txt");
  EXPECT_TRUE(m.ok()) << (m.ok() ? "" : m.error().message);
  return m.value();
}

TEST(ShapeModel, IsBilaterallySymmetric) {
  const ShapeModel m = model();
  const auto& perm = mirror_permutation();
  for (int i = 0; i < kNumPoints; ++i) {
    EXPECT_NEAR(m.mean(i, 0), -m.mean(perm[i], 0), kSymmetryToleranceMm) << i;
    EXPECT_NEAR(m.mean(i, 1), m.mean(perm[i], 1), kSymmetryToleranceMm) << i;
    EXPECT_NEAR(m.mean(i, 2), m.mean(perm[i], 2), kSymmetryToleranceMm) << i;
  }
  // The nose tip is the point nearest the camera.
  int nearest = 0;
  for (int i = 0; i < kNumPoints; ++i) if (m.mean(i, 2) < m.mean(nearest, 2)) nearest = i;
  EXPECT_EQ(nearest, 30);
}

TEST(ShapeModel, ParseErrorsNameFileAndLine) {
  auto m = parse_shape_model("guise-shape-model 1\npoints 12\n", "x.txt");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("x.txt:2"), std::string::npos) << m.error().message;
  auto missing = load_shape_model("/nonexistent/shape_model.txt");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/shape_model.txt"), std::string::npos);
}

// Synthetic projections of the model with known pose come back with that pose.
TEST(ShapeModel, FitRecoversKnownPose) {
  const ShapeModel m = model();
  const struct { float yaw, pitch, roll; } poses[] = {{0, 0, 0}, {25, -10, 5}, {-30, 15, -20}, {10, 20, 40}};
  for (const auto& p : poses) {
    ShapeFit truth;
    truth.rotation = rotation_from_euler(p.yaw, p.pitch, p.roll);
    truth.pose.scale = 1.7f;
    truth.pose.tx = 320.f;
    truth.pose.ty = 240.f;
    truth.gamma(0) = 0.5f;  // jaw open
    truth.shape3d = m.shape(truth.gamma);
    const Shape2D pts = project(truth);
    const ShapeFit fit = fit_shape_model(m, pts);
    EXPECT_NEAR(fit.pose.yaw_deg, p.yaw, kPoseToleranceDeg);
    EXPECT_NEAR(fit.pose.pitch_deg, p.pitch, kPoseToleranceDeg);
    EXPECT_NEAR(fit.pose.roll_deg, p.roll, kPoseToleranceDeg);
    EXPECT_NEAR(fit.pose.scale, 1.7f, 0.02f);
  }
}

// A few grossly wrong points do not move the robust fit.
TEST(ShapeModel, FitIsRobustToOutliers) {
  const ShapeModel m = model();
  ShapeFit truth;
  truth.rotation = rotation_from_euler(15, 5, -10);
  truth.pose.scale = 2.f;
  truth.pose.tx = 300.f;
  truth.pose.ty = 200.f;
  truth.shape3d = m.mean;
  Shape2D pts = project(truth);
  for (int i : {3, 20, 48, 60}) pts.row(i) += Eigen::RowVector2f(60.f, -45.f);
  const ShapeFit fit = fit_shape_model(m, pts);
  EXPECT_NEAR(fit.pose.yaw_deg, 15.f, 2.f);
  EXPECT_NEAR(fit.pose.pitch_deg, 5.f, 2.f);
  EXPECT_NEAR(fit.pose.roll_deg, -10.f, 1.f);
}

}  // namespace
}  // namespace guise::track
