#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "avatar/avatar.hpp"
#include "avatar/load.hpp"

namespace guise::avatar {
namespace {

TEST(BuiltinAvatars, AreDeterministicWithLandmarksInsideTheImage) {
  for (const auto& name : builtin_avatar_names()) {
    auto a = make_builtin_avatar(name, 256);
    auto b = make_builtin_avatar(name, 256);
    ASSERT_TRUE(a.ok() && b.ok()) << name;
    EXPECT_EQ(cv::norm(a->image, b->image, cv::NORM_INF), 0) << name;
    EXPECT_EQ(a->landmarks, b->landmarks);
    EXPECT_GT(a->landmarks.minCoeff(), 0) << name;
    EXPECT_LT(a->landmarks.maxCoeff(), 256) << name;
    ASSERT_TRUE(a->has_pupils);
    for (int e = 0; e < 2; ++e) {
      std::vector<cv::Point2f> lids;
      for (int i = 36 + 6 * e; i < 42 + 6 * e; ++i) lids.emplace_back(a->landmarks(i, 0), a->landmarks(i, 1));
      EXPECT_GT(cv::pointPolygonTest(lids, a->pupils[e].centre, false), 0) << name << " eye " << e;
    }
  }
}

TEST(BuiltinAvatars, LayoutIsBilaterallySymmetric) {
  const Landmarks& p = canonical_layout();
  // iBUG mirror pairs: jaw, brows, eye corners, mouth corners.
  const int pairs[][2] = {{0, 16}, {4, 12}, {17, 26}, {21, 22}, {36, 45}, {39, 42}, {48, 54}, {31, 35}};
  for (auto [l, r] : pairs) {
    EXPECT_FLOAT_EQ(p(l, 0), -p(r, 0)) << l << "/" << r;
    EXPECT_FLOAT_EQ(p(l, 1), p(r, 1)) << l << "/" << r;
  }
  EXPECT_LT(p(36, 0), p(39, 0)) << "point 36 (outer corner of the right eye) is on the image left";
  EXPECT_LT(p(19, 1), p(37, 1)) << "brows above eyes";
  EXPECT_LT(p(33, 1), p(51, 1)) << "nose above mouth";
}

TEST(LoadAvatar, UnknownNamesListTheChoices) {
  auto r = load_avatar("nobody", "/nonexistent");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kNotFound);
  EXPECT_NE(r.error().message.find("mask, cartoon, robot"), std::string::npos);
  EXPECT_FALSE(make_builtin_avatar("mask", 10).ok());
}

}  // namespace
}  // namespace guise::avatar
