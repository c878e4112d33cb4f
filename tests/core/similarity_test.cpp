#include "core/similarity.hpp"

#include <array>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace guise {
namespace {

// A known similarity (scale 1.7, 30 degrees, a shift) is recovered from noiseless points,
// in double and in float.
TEST(FitSimilarity, RecoversAKnownSimilarity) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-100, 100);
  std::array<std::array<double, 2>, 20> src{}, dst{};
  const double s = 1.7, th = 30 * 3.14159265358979 / 180, a = s * std::cos(th), b = s * std::sin(th);
  for (std::size_t i = 0; i < src.size(); ++i) {
    src[i] = {u(rng), u(rng)};
    dst[i] = {a * src[i][0] - b * src[i][1] + 12.5, b * src[i][0] + a * src[i][1] - 7.25};
  }
  const auto at = [](const auto& pts) { return [&pts](std::size_t i, int c) { return pts[i][c]; }; };
  const Similarity2<double> d = fit_similarity<double>(src.size(), at(src), at(dst));
  EXPECT_NEAR(d.a, a, 1e-12);
  EXPECT_NEAR(d.b, b, 1e-12);
  EXPECT_NEAR(d.tx, 12.5, 1e-9);
  EXPECT_NEAR(d.ty, -7.25, 1e-9);
  const Similarity2<float> f = fit_similarity<float>(
      src.size(), [&](std::size_t i, int c) { return static_cast<float>(src[i][c]); },
      [&](std::size_t i, int c) { return static_cast<float>(dst[i][c]); });
  EXPECT_NEAR(f.a, a, 1e-5);
  EXPECT_NEAR(f.b, b, 1e-5);
}

// Points all on one spot have no rotation or scale: the centroids' shift is the answer.
TEST(FitSimilarity, OnePointGivesTheShiftOnly) {
  const std::array<std::array<double, 2>, 3> src{{{5, 5}, {5, 5}, {5, 5}}};
  const std::array<std::array<double, 2>, 3> dst{{{1, 2}, {3, 4}, {5, 6}}};
  const auto r = fit_similarity<double>(3, [&](std::size_t i, int c) { return src[i][c]; },
                                        [&](std::size_t i, int c) { return dst[i][c]; });
  EXPECT_EQ(r.a, 1);
  EXPECT_EQ(r.b, 0);
  EXPECT_DOUBLE_EQ(r.tx, -2);
  EXPECT_DOUBLE_EQ(r.ty, -1);
}

}  // namespace
}  // namespace guise
