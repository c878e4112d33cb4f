// AvatarRenderer::convert_yuyv(): the cached-static-part conversion on the CPU backend and
// the GLES shader pass (llvmpipe here), against core's bgr_to_yuyv().
#include <gtest/gtest.h>

#include <iostream>

#include "core/pixel_format.hpp"
#include "render/avatar_renderer.hpp"
#include "render/gles_warper.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr double kShaderMad = 2.0;  // grey levels, the bound for the shader pass
constexpr int kShaderMaxDiff = 1;   // float shader vs OpenCV's fixed point: one rounding step

std::vector<RenderInput> poses(const AvatarRenderer& r) {
  std::vector<RenderInput> v;
  v.push_back(r.neutral_input());
  RenderInput talk = r.neutral_input();
  talk.target = test::rotate(test::open_mouth(talk.target, 25), 8.f, {14, -9});
  talk.pupil_rel[0].x += 0.15f;
  talk.eye_openness = {0.6f, 0.6f};
  talk.mouth_openness = 0.7f;
  v.push_back(talk);
  RenderInput far = r.neutral_input();
  far.target = test::rotate(far.target, -12.f, {-30, 12});
  v.push_back(far);
  return v;
}

double yuyv_mad(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b, int* max_diff) {
  double sum = 0;
  int m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const int d = std::abs(int(a[i]) - int(b[i]));
    sum += d;
    m = std::max(m, d);
  }
  if (max_diff) *max_diff = m;
  return sum / static_cast<double>(a.size());
}

TEST(AvatarRendererYuyv, CpuConversionOfChangedPartsEqualsTheWholeFrameConversion) {
  for (const char* name : {"mask", "robot"}) {
    RenderOptions o;
    o.backend = Backend::kCpu;
    auto r = AvatarRenderer::create(o).value();
    const avatar::Avatar a = avatar::make_builtin_avatar(name, 512).value();  // outlives r's use
    ASSERT_TRUE(r->set_avatar(a).ok());
    EXPECT_FALSE(r->yuyv_in_shader());
    BufferPool pool(o.output.width, o.output.height, CV_8UC3, 2);
    RenderedFrame f(*pool.acquire(), 0, 0), other(*pool.acquire(), 0, 0);
    const std::size_t n = frame_bytes(PixelFormat::kYuyv, o.output.width, o.output.height);
    std::vector<std::uint8_t> fast(n, 0xAB), whole(n);
    cv::Mat scratch;
    for (const auto& in : poses(*r)) {
      auto rendered = r->render(in, nullptr, f);
    ASSERT_TRUE(rendered.ok()) << rendered.error().message;
      EXPECT_FALSE(r->last_changed().empty());
      EXPECT_LT(r->last_changed().area(), o.output.width * o.output.height);
      r->convert_yuyv(f, fast);
      EXPECT_FALSE(r->last_yuyv_from_shader());
      bgr_to_yuyv(f.pixels(), whole, scratch);
      ASSERT_TRUE(fast == whole) << name << ": the partial conversion differs";
    }
    // A frame that is not the last rendered one is converted whole.
    ASSERT_TRUE(r->render(poses(*r)[1], nullptr, other).ok());
    ASSERT_TRUE(r->render(poses(*r)[2], nullptr, f).ok());
    r->convert_yuyv(other, fast);
    bgr_to_yuyv(other.pixels(), whole, scratch);
    EXPECT_TRUE(fast == whole);
  }
}

TEST(AvatarRendererYuyv, ShaderPassMatchesTheCpuConversionOnLlvmpipe) {
  const cv::Size size(1280, 720);
  auto probe = GlesWarper::create({64, 64}, false);
  if (!probe) GTEST_SKIP() << "EGL/GLES cannot initialise here: " << probe.error().message;
  probe->reset();
  RenderOptions o;
  o.output = size;
  o.backend = Backend::kGles;
  o.yuyv = YuyvConversion::kAuto;
  auto automatic = AvatarRenderer::create(o).value();
  const std::string gl = automatic->backend_description();
  if (gl.find("llvmpipe") != std::string::npos || gl.find("softpipe") != std::string::npos) {
    EXPECT_FALSE(automatic->yuyv_in_shader()) << "auto must convert on the CPU on " << gl;
  } else {
    EXPECT_TRUE(automatic->yuyv_in_shader()) << "auto must use the shader on " << gl;
  }
  automatic.reset();
  o.yuyv = YuyvConversion::kShader;
  auto r = AvatarRenderer::create(o).value();
  ASSERT_TRUE(r->yuyv_in_shader());
  const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  ASSERT_TRUE(r->set_avatar(a).ok());
  BufferPool pool(size.width, size.height, CV_8UC3, 1);
  RenderedFrame f(*pool.acquire(), 0, 0);
  const std::size_t n = frame_bytes(PixelFormat::kYuyv, size.width, size.height);
  std::vector<std::uint8_t> gpu(n), cpu(n);
  cv::Mat scratch;
  // The first conversion switches the pass on (and converts on the CPU).
  ASSERT_TRUE(r->render(r->neutral_input(), nullptr, f).ok());
  r->convert_yuyv(f, gpu);
  for (const auto& in : poses(*r)) {
    auto rendered = r->render(in, nullptr, f);
    ASSERT_TRUE(rendered.ok()) << rendered.error().message;
    r->convert_yuyv(f, gpu);
    EXPECT_TRUE(r->last_yuyv_from_shader());
    bgr_to_yuyv(f.pixels(), cpu, scratch);
    int max_diff = 0;
    const double d = yuyv_mad(gpu, cpu, &max_diff);
    std::cout << "[ measured ] shader YUYV vs CPU on " << gl << ": MAD " << d << ", max "
              << max_diff << "\n";
    EXPECT_LT(d, kShaderMad);
    EXPECT_LE(max_diff, kShaderMaxDiff);
  }
}

TEST(AvatarRendererYuyv, GlesYuyvPassAloneMatchesBgrToYuyv) {
  const cv::Size size(640, 480);
  auto g = GlesWarper::create(size, false);
  if (!g) GTEST_SKIP() << "EGL/GLES cannot initialise here: " << g.error().message;
  RenderOptions o;
  o.output = size;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  ASSERT_TRUE(r->set_avatar(avatar::make_builtin_avatar("mask", 512).value()).ok());
  ASSERT_TRUE((*g)->set_mesh(r->mesh(), r->framed_avatar()).ok());
  ASSERT_TRUE((*g)->set_yuyv_pass(true).ok());
  std::vector<cv::Point2f> targets;
  mesh_targets(r->mesh(), test::rotate(test::open_mouth(r->neutral_target(), 20), 10.f), targets);
  ASSERT_TRUE((*g)->submit(targets).ok());
  cv::Mat bgr(size, CV_8UC3);
  ASSERT_TRUE((*g)->fetch(bgr).ok());
  std::vector<std::uint8_t> gpu(frame_bytes(PixelFormat::kYuyv, size.width, size.height)), cpu(gpu.size());
  ASSERT_TRUE((*g)->fetch_yuyv(gpu).ok());
  cv::Mat scratch;
  bgr_to_yuyv(bgr, cpu, scratch);
  int max_diff = 0;
  const double d = yuyv_mad(gpu, cpu, &max_diff);
  std::cout << "[ measured ] GLES YUYV pass vs bgr_to_yuyv of its own BGR: MAD " << d << ", max "
            << max_diff << "\n";
  EXPECT_LE(max_diff, kShaderMaxDiff);
  // Without the BGR readback only the YUYV comes back.
  (*g)->set_bgr_readback(false);
  ASSERT_TRUE((*g)->submit(targets).ok());
  EXPECT_FALSE((*g)->fetch(bgr).ok());
  EXPECT_TRUE((*g)->fetch_yuyv(gpu).ok());
  EXPECT_FALSE((*g)->fetch_yuyv(gpu).ok()) << "one fetch per submit";
}

}  // namespace
}  // namespace guise::render
