#include <map>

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

// Each built-in has joy, surprise and anger keyframes that read as those expressions, in
// its own style: the cartoon's moves are larger than the mask's, the robot's brows are
// rigid bars.
TEST(BuiltinAvatars, HaveJoySurpriseAndAngerKeyframesInTheirOwnStyle) {
  using namespace landmark;
  std::map<std::string, float> amplitude;  // the joy's mean point move, in eye distances
  for (const auto& name : builtin_avatar_names()) {
    auto a = make_builtin_avatar(name, 512);
    ASSERT_TRUE(a.ok()) << name;
    const Landmarks& n = a->landmarks;
    const float eyes = eye_distance(n);
    auto key = [&](const std::string& k) -> const Landmarks* {
      for (const auto& f : a->keyframes) {
        if (f.name == k) return &f.landmarks;
      }
      return nullptr;
    };
    for (const char* k : {"joy", "surprise", "anger"}) {
      const Landmarks* f = key(k);
      ASSERT_NE(f, nullptr) << name << " has no " << k;
      EXPECT_TRUE(f->allFinite());
      EXPECT_GT(f->minCoeff(), 0) << name << " " << k;
      EXPECT_LT(f->maxCoeff(), 512) << name << " " << k;
      // The eyes' corners stay: the keyframe is an expression, not a move of the head.
      EXPECT_LT((f->row(kRightEyeOuter) - n.row(kRightEyeOuter)).norm(), 1e-3f);
      // Symmetric, like the layout.
      EXPECT_NEAR((*f)(kMouthRight, 1), (*f)(kMouthLeft, 1), 1e-3f) << name << " " << k;
    }
    const Landmarks& joy = *key("joy");
    const Landmarks& surprise = *key("surprise");
    const Landmarks& anger = *key("anger");
    // y grows downwards.
    EXPECT_LT(joy(kMouthRight, 1), n(kMouthRight, 1) - 0.05f * eyes) << name << ": joy lifts the corners";
    EXPECT_LT(joy(kMouthRight, 0), n(kMouthRight, 0)) << name << ": and widens the mouth";
    EXPECT_LT(surprise(19, 1), n(19, 1) - 0.05f * eyes) << name << ": surprise raises the brows";
    EXPECT_GT(surprise(kInnerBottom, 1) - surprise(kInnerTop, 1),
              n(kInnerBottom, 1) - n(kInnerTop, 1) + 0.1f * eyes)
        << name << ": and opens the mouth";
    EXPECT_GT(anger(21, 1), n(21, 1) + 0.03f * eyes) << name << ": anger lowers the inner brows";
    EXPECT_GT(anger(21, 1) - anger(17, 1), n(21, 1) - n(17, 1) + 0.02f * eyes)
        << name << ": more than the outer ends";
    EXPECT_LT(anger(kInnerBottom, 1) - anger(kInnerTop, 1), n(kInnerBottom, 1) - n(kInnerTop, 1))
        << name << ": and presses the lips";
    amplitude[name] = (joy - n).rowwise().norm().mean() / eyes;
    if (name == "robot") {
      // A straight bar stays straight: every brow point's move is on the line through
      // the outer and inner ends' moves.
      for (const Landmarks* k : {&joy, &surprise, &anger}) {
        const Landmarks d = *k - n;
        const float x0 = n(17, 0), x1 = n(21, 0);
        for (int i = kRightBrow.first; i < kRightBrow.end(); ++i) {
          const float f = (n(i, 0) - x0) / (x1 - x0);
          EXPECT_NEAR(d(i, 1), d(17, 1) + f * (d(21, 1) - d(17, 1)), 1e-3f)
              << "the robot's brow bends at " << i;
          EXPECT_NEAR(d(i, 0), d(17, 0), 1e-3f);
        }
      }
    }
  }
  EXPECT_GT(amplitude["cartoon"], 1.4f * amplitude["mask"]) << "the cartoon exaggerates";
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
