#include "transfer/lifting.hpp"

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "transfer_support.hpp"

namespace guise::transfer {
namespace {

constexpr float kMaxRotationErrorDeg = 1.f;
constexpr float kMaxScaleError = 0.01f;      // relative
constexpr float kReprojectionTolPx = 1e-3f;  // eq. 3 inverts the image formation exactly

float angle_deg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  return Eigen::AngleAxisf(a.transpose() * b).angle() * 180.f / std::numbers::pi_v<float>;
}

struct Case { float yaw, pitch, roll, s; };

TEST(Lifting, RecoversKnownPoseOfSyntheticShapes) {
  const auto& m = test::model();
  std::mt19937 rng(7);
  std::normal_distribution<float> g(0.f, 0.5f);
  for (const Case c : {Case{0, 0, 0, 2.f}, Case{20, -10, 15, 3.2f}, Case{-30, 12, -8, 1.1f},
                       Case{10, 20, 30, 5.f}}) {
    track::ShapeParams gamma;
    for (int k = 0; k < track::kShapeModes; ++k) gamma(k) = g(rng);
    const Eigen::Matrix3f r = track::rotation_from_euler(c.yaw, c.pitch, c.roll);
    const track::Shape2D pts = test::project(m.shape(gamma), r, c.s, {400.f, 300.f});
    auto l = lift(m, pts);
    ASSERT_TRUE(l.ok()) << l.error().message;
    EXPECT_LT(angle_deg(l->pose.rotation, r), kMaxRotationErrorDeg) << c.yaw << " " << c.pitch;
    EXPECT_NEAR(l->pose.scale / c.s, 1.f, kMaxScaleError);
    // Eq. 3 keeps the annotation: re-posing x-bar gives the 2D points back.
    const track::Shape2D back = test::project(l->shape, l->pose.rotation, l->pose.scale, l->pose.t);
    EXPECT_LT((back - pts).cwiseAbs().maxCoeff(), kReprojectionTolPx);
  }
}

TEST(Lifting, TwentyPercentCorruptedPointsLeaveTheFitUnaffected) {
  const auto& m = test::model();
  std::mt19937 rng(11);
  const Eigen::Matrix3f r = track::rotation_from_euler(15.f, -8.f, 10.f);
  const float s = 3.f;
  track::Shape2D pts = test::project(m.mean, r, s, {350.f, 320.f});
  std::vector<int> idx(68);
  for (int i = 0; i < 68; ++i) idx[i] = i;
  std::shuffle(idx.begin(), idx.end(), rng);
  std::uniform_real_distribution<float> off(-1.f, 1.f);
  const int corrupted = 68 / 5;  // 20 %
  for (int k = 0; k < corrupted; ++k) {
    // 30 to 60 mm of the face moved: gross annotation errors, not noise.
    Eigen::Vector2f d(off(rng), off(rng));
    d = d.normalized() * s * (30.f + 30.f * std::abs(off(rng)));
    pts.row(idx[k]) += d.transpose();
  }
  auto l = lift(m, pts);
  ASSERT_TRUE(l.ok());
  EXPECT_LT(angle_deg(l->pose.rotation, r), kMaxRotationErrorDeg);
  EXPECT_NEAR(l->pose.scale / s, 1.f, kMaxScaleError);
}

TEST(Lifting, RejectsNonFinitePoints) {
  track::Shape2D pts = test::project(test::model().mean, Eigen::Matrix3f::Identity(), 2.f, {200, 200});
  pts(12, 0) = std::numeric_limits<float>::quiet_NaN();
  auto l = lift(test::model(), pts);
  ASSERT_FALSE(l.ok());
  EXPECT_NE(l.error().message.find("NaN"), std::string::npos);
}

}  // namespace
}  // namespace guise::transfer
