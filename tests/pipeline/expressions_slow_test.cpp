// The user's own expressions end to end (docs/profile.md): a rendered "user" (the cartoon
// driven through its own keyframes: neutral, joy, surprise) is replayed through the
// pipeline with the guided capture, and the profile it makes maps the user's joy onto the
// avatar's own joy keyframe.
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "avatar/avatar.hpp"
#include "core/landmarks.hpp"
#include "eval/performance.hpp"
#include "io/open.hpp"
#include "pipeline/pipeline.hpp"
#include "support/data.hpp"

namespace guise::pipeline {
namespace {

namespace fs = std::filesystem;
using Kind = CaptureEvent::Kind;

constexpr double kActSeconds = 3.6;  // a capture step is 1.5 s of prompt and a 2 s hold
const cv::Size kDriverSize{480, 360};

// The driver clip, made once: neutral, joy, surprise; then neutral again, and joy.
struct Driver {
  fs::path clip;
  eval::Performance acts;
};
const Driver& driver() {
  static const Driver d = [] {
    Driver r;
    r.clip = test::temp_dir("expressions") / "driver.y4m";
    auto cartoon = avatar::make_builtin_avatar("cartoon", 512);
    EXPECT_TRUE(cartoon.ok());
    auto p = eval::perform(*cartoon,
                           {{"neutral", kActSeconds}, {"joy", kActSeconds}, {"surprise", kActSeconds},
                            {"neutral", kActSeconds}, {"joy", kActSeconds}},
                           kDriverSize, r.clip);
    EXPECT_TRUE(p.ok()) << p.error().message;
    if (p) r.acts = std::move(*p);
    return r;
  }();
  return d;
}

// Runs the clip through \p p; \p each(n) after every frame.
template <typename Each>
void run(Pipeline& p, const fs::path& clip, Each each) {
  auto src = io::open_source("replay:" + clip.string(), {});
  ASSERT_TRUE(src.ok()) << src.error().message;
  int n = 0;
  while (auto cam = (*src)->read(std::chrono::milliseconds(1000))) {
    ASSERT_TRUE(p.process(*cam).ok()) << "frame " << n;
    each(n++);
  }
}

Settings mask_settings() {
  Settings s;
  s.output = {320, 240, 30, PixelFormat::kI420};
  s.avatar = "mask";
  return s;
}

// The profile the guided capture makes of the driver's first three acts.
const UserProfile& captured() {
  static const UserProfile profile = [] {
    std::vector<CaptureEvent> events;
    auto made = eval::capture_profile(driver().clip, mask_settings(), {"joy", "surprise"}, &events);
    for (const auto& e : events) {
      if (e.kind != Kind::kPrepare && e.kind != Kind::kHold) {
        std::printf("[ capture  ] %s %s: %s\n", e.step.c_str(), to_string(e.kind), e.message.c_str());
      }
    }
    EXPECT_TRUE(made.ok()) << made.error().message;
    return made.ok() ? *made : UserProfile{};
  }();
  return profile;
}

TEST(Expressions, TheGuidedCaptureOnTheDriverClipRecordsNeutralJoyAndSurprise) {
  const UserProfile& p = captured();
  ASSERT_EQ(p.expressions.size(), 2u);
  EXPECT_EQ(p.expressions[0].name, "joy");
  EXPECT_EQ(p.expressions[1].name, "surprise");
  // The recorded joy lifts the mouth corners and the surprise opens the mouth, in the
  // shape model's frame (y down). (The brows' rise of the cartoon's surprise is read by
  // the tracker's 3D fit partly as the head pitching up, 16 to 7 degrees, so it is not
  // asserted here.)
  using namespace landmark;
  const float eyes = eye_distance(p.neutral);
  const auto gap = [](const track::Shape3D& s) { return s(kInnerBottom, 1) - s(kInnerTop, 1); };
  EXPECT_LT(p.expressions[0].shape(kMouthRight, 1), p.neutral(kMouthRight, 1) - 0.03f * eyes);
  EXPECT_GT(gap(p.expressions[1].shape), gap(p.neutral) + 0.1f * eyes);
}

// Mean distance over the brows and the mouth, in output pixels.
double brow_mouth_distance(const avatar::Landmarks& a, const avatar::Landmarks& b) {
  double sum = 0;
  int n = 0;
  for (PointRange r : {landmark::kBrows, landmark::kMouth}) {
    for (int i = r.first; i < r.end(); ++i, ++n) sum += (a.row(i) - b.row(i)).norm();
  }
  return sum / n;
}

TEST(Expressions, WithTheProfileTheUsersJoyBecomesTheAvatarsOwnJoy) {
  const UserProfile& profile = captured();
  ASSERT_EQ(profile.expressions.size(), 2u);
  const Driver& d = driver();
  // The peak of the second joy (act 4, after the capture's acts), and a neutral frame.
  const int fps = d.acts.fps;
  const int joy_peak = static_cast<int>(4.5 * kActSeconds * fps);
  const int neutral = static_cast<int>(3.5 * kActSeconds * fps);
  ASSERT_EQ(d.acts.act[joy_peak], 4);
  ASSERT_EQ(d.acts.act[neutral], 3);
  struct Seen {
    avatar::Landmarks joy, neutral, keyframe, rest;
    float eyes = 0;
  };
  auto watch = [&](bool with_profile) {
    Seen s;
    auto p = Pipeline::create(mask_settings());
    EXPECT_TRUE(p.ok());
    if (with_profile) (*p)->use_profile(profile);
    const avatar::Avatar mask = *avatar::make_builtin_avatar("mask", 512);
    run(**p, d.clip, [&](int n) {
      if (n == joy_peak) s.joy = (*p)->shown().target;
      if (n == neutral) s.neutral = (*p)->shown().target;
    });
    for (const auto& k : mask.keyframes) {
      if (k.name == "joy") s.keyframe = (*p)->renderer().to_output(k.landmarks);
    }
    s.rest = (*p)->renderer().neutral_target();
    s.eyes = eye_distance(s.rest);
    return s;
  };
  const Seen with = watch(true), without = watch(false);
  const double d_with = brow_mouth_distance(with.joy, with.keyframe);
  const double d_without = brow_mouth_distance(without.joy, without.keyframe);
  std::printf("[ measured ] at the joy peak, the avatar's brows and mouth are %.2f px from its "
              "joy keyframe with the profile, %.2f px without (%.0f%% closer)\n",
              d_with, d_without, 100 * (1 - d_with / d_without));
  EXPECT_LE(d_with, 0.7 * d_without) << "at least 30% closer to the avatar's own joy";
  const double rest = (with.neutral - with.rest).rowwise().norm().mean();
  std::printf("[ measured ] at neutral, %.2f%% of the eye distance from the avatar's neutral\n",
              100 * rest / with.eyes);
  EXPECT_LT(rest, 0.01 * with.eyes) << "the avatar rests at its neutral";
}

}  // namespace
}  // namespace guise::pipeline
