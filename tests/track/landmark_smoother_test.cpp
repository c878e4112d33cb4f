#include "track/landmark_smoother.hpp"

#include <cstdio>
#include <random>

#include <gtest/gtest.h>

namespace guise::track {
namespace {

constexpr float kDt = 1.f / 30.f;
constexpr float kEyeDistance = 60.f;
constexpr float kBlinkPx = 6.f;  // lids close by a tenth of the eye distance

Shape2D face_at(float dx) {
  Shape2D s;
  for (int i = 0; i < kNumPoints; ++i) {
    s(i, 0) = 200.f + 3.f * static_cast<float>(i % 17) + dx;
    s(i, 1) = 150.f + 4.f * static_cast<float>(i / 17);
  }
  return s;
}

// How far the upper lids (37, 38, 43, 44) have come down, as a fraction of a blink, after
// \p frames frames of it.
float blink_followed(LandmarkSmoothingOptions o, int frames) {
  LandmarkSmoother f(o);
  const Shape2D rest = face_at(0);
  for (int i = 0; i < 30; ++i) f.filter(rest, kDt, kEyeDistance);
  Shape2D closed = rest;
  for (int p : {37, 38, 43, 44}) closed(p, 1) += kBlinkPx;
  Shape2D out;
  for (int i = 0; i < frames; ++i) out = f.filter(closed, kDt, kEyeDistance);
  float moved = 0;
  for (int p : {37, 38, 43, 44}) moved += (out(p, 1) - rest(p, 1)) / kBlinkPx;
  return moved / 4.f;
}

TEST(LandmarkSmoother, TheLidsFollowABlinkFasterThanTheWholeFaceWould) {
  LandmarkSmoothingOptions whole;
  whole.expression_d_cutoff_hz = 0.f;
  const LandmarkSmoothingOptions groups;
  // Three frames: a blink is over in four or five.
  const float a = blink_followed(whole, 3), b = blink_followed(groups, 3);
  // What is still missing of the blink: at most half of what the whole-face filter misses.
  EXPECT_LT(1.f - b, 0.5f * (1.f - a)) << "whole face " << a << ", lid group " << b;
  EXPECT_GT(b, 0.8f);
  std::printf("lids after 3 frames of a blink: whole face %.2f, lid group %.2f\n", a, b);
}

TEST(LandmarkSmoother, WithoutGroupsItIsTheWholeFaceFilter) {
  LandmarkSmoothingOptions o;
  o.expression_d_cutoff_hz = 0.f;
  LandmarkSmoother f(o);
  OneEuro<2 * kNumPoints> plain(o.face);
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.f, 1.f);
  for (int i = 0; i < 50; ++i) {
    Shape2D s = face_at(2.f * i);
    for (int k = 0; k < kNumPoints; ++k) s(k, 0) += n(rng), s(k, 1) += n(rng);
    const Shape2D a = f.filter(s, kDt, kEyeDistance);
    Eigen::Map<const Eigen::Matrix<float, 2 * kNumPoints, 1>> v(s.data());
    const auto& b = plain.filter(v, kDt, kEyeDistance);
    ASSERT_EQ(0.f, (Eigen::Map<const Eigen::Matrix<float, 2 * kNumPoints, 1>>(a.data()) - b)
                       .cwiseAbs()
                       .maxCoeff())
        << i;
  }
}

// The groups must not tear the face: while the head moves, lids and lips stay where the
// rest of the face puts them (within a pixel at 10 px per frame).
TEST(LandmarkSmoother, GroupsMoveWithTheFace) {
  LandmarkSmoother f;
  Shape2D out;
  for (int i = 0; i < 60; ++i) out = f.filter(face_at(i < 10 ? 0.f : 10.f * (i - 10)), kDt, kEyeDistance);
  const Shape2D truth = face_at(10.f * 49);
  const float face_lag = out(0, 0) - truth(0, 0);
  for (int p : LandmarkSmoother::kLidPoints) EXPECT_NEAR(out(p, 0) - truth(p, 0), face_lag, 1.f) << p;
  for (int p : LandmarkSmoother::kLipPoints) EXPECT_NEAR(out(p, 0) - truth(p, 0), face_lag, 1.f) << p;
}

TEST(LandmarkSmoother, JitterAtRestStaysSmall) {
  LandmarkSmoother f;
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.f, 0.5f);
  const Shape2D rest = face_at(0);
  double in = 0, out = 0;
  for (int i = 0; i < 300; ++i) {
    Shape2D s = rest;
    for (int k = 0; k < kNumPoints; ++k) s(k, 0) += n(rng), s(k, 1) += n(rng);
    const Shape2D y = f.filter(s, kDt, kEyeDistance);
    if (i < 30) continue;
    for (int p : LandmarkSmoother::kLidPoints) {
      in += (s.row(p) - rest.row(p)).squaredNorm();
      out += (y.row(p) - rest.row(p)).squaredNorm();
    }
  }
  // Noise of 0.5 px at a 60 px eye distance (0.008 of it per frame, several times the
  // tracker's own) still loses more than a third; the tracker's jitter on a real still
  // face is Tracker.StillImageWithNoiseHasLittleJitter's.
  EXPECT_LT(std::sqrt(out / in), 0.65) << "the lid group passes most of the noise";
}

}  // namespace
}  // namespace guise::track
