#include "track/one_euro.hpp"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace guise::track {
namespace {

constexpr float kDt = 1.f / 30.f;
constexpr float kScale = 100.f;  // speed scale, like an eye distance in pixels

TEST(OneEuro, SmoothsNoiseAtRest) {
  OneEuro<2> f;
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0.f, 1.f);
  double var_in = 0, var_out = 0;
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector2f x(n(rng), n(rng));
    const auto& y = f.filter(x, kDt, kScale);
    if (i >= 30) {
      var_in += x.squaredNorm();
      var_out += y.squaredNorm();
    }
  }
  EXPECT_LT(std::sqrt(var_out / var_in), 0.5);
}

// A fast move (10 px per frame at a 100 px eye distance) lags by less than a frame.
TEST(OneEuro, FollowsFastMotionWithLittleLag) {
  OneEuro<1> f;
  Eigen::Matrix<float, 1, 1> x;
  float lag = 0.f;
  for (int i = 0; i < 60; ++i) {
    x(0) = i < 20 ? 0.f : 10.f * (i - 20);
    lag = x(0) - f.filter(x, kDt, kScale)(0);
  }
  EXPECT_LT(lag, 10.f) << "more than one frame of lag at steady fast motion";
}

TEST(OneEuro, FirstSampleAndResetPassThrough) {
  OneEuro<1> f;
  Eigen::Matrix<float, 1, 1> x;
  x(0) = 5.f;
  EXPECT_EQ(f.filter(x, kDt)(0), 5.f);
  f.reset();
  x(0) = -3.f;
  EXPECT_EQ(f.filter(x, kDt)(0), -3.f);
}

}  // namespace
}  // namespace guise::track
