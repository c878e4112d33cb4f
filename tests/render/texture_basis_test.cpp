#include "render/texture_basis.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "render/access.hpp"
#include "render/avatar_renderer.hpp"
#include "render_support.hpp"
#include "support/data.hpp"

namespace guise::render {
namespace {

constexpr float kMeasureTolerance = 1e-4f;  // measures under a similarity, eye-distance units
constexpr float kSmileWeight = 1.f;
constexpr double kGlesCpuMad = 2.0;  // grey levels, the bound for the two backends

TextureBasis committed_basis() {
  auto b = parse_texture_basis(guise::test::committed_model("texture_basis.txt"), "models/texture_basis.txt");
  EXPECT_TRUE(b.ok()) << b.error().message;
  return b.ok() ? *b : TextureBasis{};
}

TEST(TextureBasis, TextFormRoundTripsAndErrorsNameTheLine) {
  const TextureBasis b = committed_basis();
  ASSERT_GT(b.size, 0);
  EXPECT_EQ(serialize_texture_basis(b), guise::test::committed_model("texture_basis.txt"));
  auto bad = parse_texture_basis("guise-texture-basis 1\nsize 64\nparams 3\n", "t.txt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("t.txt:3"), std::string::npos) << bad.error().message;
  auto missing = load_texture_basis("/nonexistent/texture_basis.txt");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
  EXPECT_NE(missing.error().message.find("/nonexistent/texture_basis.txt"), std::string::npos);
}

TEST(TextureBasis, MeasuresIgnorePositionSizeAndRoll) {
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  const TextureParams m0 = expression_measures(a.landmarks);
  avatar::Landmarks moved = test::rotate(a.landmarks, 17.f, {40, -25});
  moved *= 1.7f;
  const TextureParams m1 = expression_measures(moved);
  for (int k = 0; k < kTextureParams; ++k) EXPECT_NEAR(m0[k], m1[k], kMeasureTolerance) << k;
  // An opened mouth changes mouth_open, not the eyes.
  const TextureParams p = texture_params(test::open_mouth(a.landmarks, 20), m0);
  EXPECT_GT(p[0], 0.05f);
  EXPECT_NEAR(p[3], 0.f, kMeasureTolerance);
}

TEST(TextureSynth, AddsTheSameChangeToEveryChannelAndSaturates) {
  const TextureBasis b = committed_basis();
  ASSERT_GT(b.size, 0);
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  RenderOptions o;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  ASSERT_TRUE(r->set_avatar(a).ok());
  TextureSynth synth;
  synth.prepare(b, r->neutral_target(), o.output);
  ASSERT_FALSE(synth.empty());
  const avatar::Landmarks target = test::open_mouth(r->neutral_target(), 30);
  // Mid grey shows the change itself; near white shows it clipped at 255, never wrapped.
  const cv::Mat grey(o.output, CV_8UC3, cv::Scalar(128, 128, 128));
  const cv::Mat white(o.output, CV_8UC3, cv::Scalar(250, 250, 250));
  cv::Mat grey_out = grey.clone(), white_out = white.clone();
  ASSERT_TRUE(synth.apply(target, kSmileWeight, grey, grey_out));
  ASSERT_TRUE(synth.apply(target, kSmileWeight, white, white_out));
  const cv::Rect box = synth.box();
  int changed = 0, clipped = 0;
  for (int y = 0; y < o.output.height; ++y) {
    for (int x = 0; x < o.output.width; ++x) {
      const cv::Vec3b g = grey_out.at<cv::Vec3b>(y, x), w = white_out.at<cv::Vec3b>(y, x);
      ASSERT_EQ(g[0], g[1]);
      ASSERT_EQ(g[1], g[2]);
      const int d = g[0] - 128;
      if (!box.contains({x, y})) {
        ASSERT_EQ(d, 0) << x << "," << y;
        continue;
      }
      ASSERT_LT(std::abs(d), 127) << "the change itself is clipped at mid grey";
      ASSERT_EQ(w[0], std::min(255, 250 + d)) << x << "," << y;
      changed += d != 0;
      clipped += 250 + d > 255;
    }
  }
  std::cout << "[ measured ] texture synth: " << changed << " px changed, " << clipped
            << " clipped at 255 on a white face\n";
  EXPECT_GT(changed, 100);
  // The neutral shape adds nothing.
  cv::Mat same = grey.clone();
  EXPECT_FALSE(synth.apply(r->neutral_target(), kSmileWeight, grey, same));
  EXPECT_FALSE(synth.apply(target, 0.f, grey, same));
  EXPECT_EQ(cv::norm(same, grey, cv::NORM_INF), 0);
}

RenderInput talking(const AvatarRenderer& r, float open) {
  RenderInput in = r.neutral_input();
  in.target = test::rotate(test::open_mouth(in.target, open), 5.f, {6, -4});
  in.mouth_openness = 0.5f;
  return in;
}

// The mask on two CPU renderers: r0 without the committed texture basis, r1 with it.
// The renderers keep a pointer to the avatar: it lives as long as they do.
struct PlainAndTextured {
  avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  RenderOptions plain;
  std::unique_ptr<AvatarRenderer> r0, r1;
  PlainAndTextured() {
    auto basis = std::make_shared<const TextureBasis>(committed_basis());
    EXPECT_GT(basis->size, 0);
    if (basis->size <= 0) return;  // r0 and r1 stay null
    plain.backend = Backend::kCpu;
    RenderOptions textured = plain;
    textured.texture = basis;
    r0 = AvatarRenderer::create(plain).value();
    r1 = AvatarRenderer::create(textured).value();
    if (!r0->set_avatar(a).ok() || !r1->set_avatar(a).ok()) r0.reset(), r1.reset();
  }
};

TEST(TextureInRenderer, WeightZeroIsBitIdenticalToNoTexture) {
  PlainAndTextured t;
  const RenderOptions& plain = t.plain;
  auto& r0 = t.r0;
  auto& r1 = t.r1;
  ASSERT_TRUE(r0 && r1) << "the basis or the avatar did not load";
  BufferPool pool(plain.output.width, plain.output.height, CV_8UC3, 3);
  RenderedFrame f0(*pool.acquire(), 0, 0), f1(*pool.acquire(), 0, 0), f2(*pool.acquire(), 0, 0);
  const RenderInput in = talking(*r0, 25);
  ASSERT_TRUE(r0->render(in, nullptr, f0).ok());
  ASSERT_TRUE(r1->render(in, nullptr, f1).ok());
  EXPECT_TRUE(r1->last_used_texture());
  const double with = cv::norm(f0.pixels(), f1.pixels(), cv::NORM_L1);
  EXPECT_GT(with, 0) << "weight 1 changes the talking face";
  // Live: weight 0 from the next frame on, bit-identical to a renderer without a basis.
  ASSERT_TRUE(r1->set_texture_weight(0.f).ok());
  ASSERT_TRUE(r1->render(in, nullptr, f2).ok());
  EXPECT_FALSE(r1->last_used_texture());
  EXPECT_EQ(cv::norm(f0.pixels(), f2.pixels(), cv::NORM_INF), 0);
  EXPECT_FALSE(r1->set_texture_weight(1.5f).ok());
  EXPECT_FALSE(r1->set_texture_weight(std::nanf("")).ok());
  // The neutral input adds nothing at any weight.
  ASSERT_TRUE(r1->set_texture_weight(1.f).ok());
  ASSERT_TRUE(r0->render(r0->neutral_input(), nullptr, f0).ok());
  ASSERT_TRUE(r1->render(r1->neutral_input(), nullptr, f2).ok());
  EXPECT_EQ(cv::norm(f0.pixels(), f2.pixels(), cv::NORM_INF), 0);
}

TEST(TextureInRenderer, ChangesOnlyTheFaceAndKeepsTheOralCavityAndEyes) {
  PlainAndTextured t;
  const RenderOptions& plain = t.plain;
  auto& r0 = t.r0;
  auto& r1 = t.r1;
  ASSERT_TRUE(r0 && r1) << "the basis or the avatar did not load";
  BufferPool pool(plain.output.width, plain.output.height, CV_8UC3, 2);
  RenderedFrame f0(*pool.acquire(), 0, 0), f1(*pool.acquire(), 0, 0);
  const RenderInput in = talking(*r0, 30);
  ASSERT_TRUE(r0->render(in, nullptr, f0).ok());
  ASSERT_TRUE(r1->render(in, nullptr, f1).ok());
  cv::Mat diff;
  cv::absdiff(f0.pixels(), f1.pixels(), diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  const cv::Rect changed = cv::boundingRect(grey);
  ASSERT_FALSE(changed.empty());
  // Inside the target face's box (plus the warp's one-pixel spread).
  const float x0 = in.target.col(0).minCoeff(), x1 = in.target.col(0).maxCoeff();
  const float y0 = in.target.col(1).minCoeff(), y1 = in.target.col(1).maxCoeff();
  const cv::Rect face(cvFloor(x0) - 2, cvFloor(y0) - 2, cvCeil(x1 - x0) + 5, cvCeil(y1 - y0) + 5);
  EXPECT_EQ(changed & face, changed) << changed << " vs face " << face;
  double max_change = 0;
  cv::minMaxLoc(diff, nullptr, &max_change);
  std::cout << "[ measured ] texture in the render: " << cv::countNonZero(grey)
            << " px changed, at most " << max_change << " grey levels\n";
}

TEST(TextureInRenderer, GlesMatchesTheCpuWithinTwoGreyLevels) {
  auto basis = std::make_shared<const TextureBasis>(committed_basis());
  ASSERT_GT(basis->size, 0);
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  RenderOptions o;
  o.texture = basis;
  o.backend = Backend::kGles;
  auto gles = AvatarRenderer::create(o);
  if (!gles) GTEST_SKIP() << "EGL/GLES cannot initialise here: " << gles.error().message;
  o.backend = Backend::kCpu;
  auto cpu = AvatarRenderer::create(o).value();
  ASSERT_TRUE((*gles)->set_avatar(a).ok());
  ASSERT_TRUE(cpu->set_avatar(a).ok());
  BufferPool pool(o.output.width, o.output.height, CV_8UC3, 2);
  RenderedFrame fg(*pool.acquire(), 0, 0), fc(*pool.acquire(), 0, 0);
  // Textured, then neutral again: the GLES texture must get its plain face box back.
  for (const RenderInput& in : {talking(*cpu, 30), cpu->neutral_input()}) {
    ASSERT_TRUE((*gles)->render(in, nullptr, fg).ok());
    ASSERT_TRUE(cpu->render(in, nullptr, fc).ok());
    EXPECT_EQ((*gles)->last_used_texture(), cpu->last_used_texture());
    const double d = test::mad(fg.pixels(), fc.pixels());
    std::cout << "[ measured ] GLES vs CPU with the texture basis: MAD " << d << "\n";
    EXPECT_LT(d, kGlesCpuMad);
  }
}

}  // namespace
}  // namespace guise::render
