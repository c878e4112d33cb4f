#include "render/gles_warper.hpp"

#include <gtest/gtest.h>

#include <iostream>

#include "render/access.hpp"
#include "render/avatar_renderer.hpp"
#include "render/cpu_warper.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr double kGlesCpuMad = 2.0;  // grey levels, the bound

std::unique_ptr<GlesWarper> open_or_skip(cv::Size size, std::string& why) {
  auto g = GlesWarper::create(size, false);
  if (!g) {
    why = g.error().message;
    return nullptr;
  }
  return std::move(*g);
}

TEST(GlesWarper, MatchesTheCpuWarperWithinTwoGreyLevels) {
  const cv::Size size(1280, 720);
  std::string why;
  auto gles = open_or_skip(size, why);
  if (!gles) GTEST_SKIP() << "EGL/GLES cannot initialise here: " << why;
  RecordProperty("gl_renderer", gles->renderer());
  for (const auto& name : avatar::builtin_avatar_names()) {
    RenderOptions o;
    o.backend = Backend::kCpu;
    auto r = AvatarRenderer::create(o).value();
    ASSERT_TRUE(r->set_avatar(avatar::make_builtin_avatar(name, 512).value()).ok());
    const Mesh& mesh = r->mesh();
    ASSERT_TRUE(gles->set_mesh(mesh, r->framed_avatar()).ok());
    CpuWarper cpu;
    cpu.set_mesh(mesh, r->framed_avatar());
    std::vector<cv::Point2f> targets;
    for (float deg : {0.f, 12.f}) {
      mesh_targets(mesh, test::rotate(test::open_mouth(r->neutral_target(), 20), deg, {15, -10}),
                   targets);
      cv::Mat a(size, CV_8UC3), b(size, CV_8UC3);
      cpu.warp(targets, a);
      auto w = gles->warp(targets, b);
      ASSERT_TRUE(w.ok()) << w.error().message;
      const double d = test::mad(a, b);
      EXPECT_LT(d, kGlesCpuMad) << name << " roll " << deg << " on " << gles->renderer();
      std::cout << "[ measured ] " << name << " roll " << deg << ": GLES vs CPU MAD " << d << "\n";
    }
  }
}

TEST(GlesWarper, WholeRenderersAgreeAndSubmitFetchCanBeSplit) {
  std::string why;
  if (!open_or_skip({64, 64}, why)) GTEST_SKIP() << "EGL/GLES cannot initialise here: " << why;
  RenderOptions o;
  o.output = {640, 480};
  o.backend = Backend::kCpu;
  auto cpu = AvatarRenderer::create(o).value();
  o.backend = Backend::kGles;
  auto gl = AvatarRenderer::create(o);
  ASSERT_TRUE(gl.ok()) << gl.error().message;
  EXPECT_EQ((*gl)->backend(), Backend::kGles);
  const auto a = avatar::make_builtin_avatar("robot", 400).value();
  ASSERT_TRUE(cpu->set_avatar(a).ok());
  ASSERT_TRUE((*gl)->set_avatar(a).ok());
  BufferPool pool(640, 480, CV_8UC3, 2);
  RenderedFrame fa(*pool.acquire(), 0, 0), fb(*pool.acquire(), 0, 0);
  RenderInput in = cpu->neutral_input();
  in.target = test::rotate(test::open_mouth(in.target, 12), -8);
  in.pupil_rel[0].x += 0.1f;
  in.eye_openness = {0.6f, 0.6f};
  in.mouth_openness = 0.5f;
  ASSERT_TRUE(cpu->render(in, nullptr, fa).ok());
  ASSERT_TRUE((*gl)->render(in, nullptr, fb).ok());
  EXPECT_LT(test::mad(fa.pixels(), fb.pixels()), kGlesCpuMad);

  auto g = GlesWarper::create({640, 480}, false).value();
  ASSERT_TRUE(g->set_mesh(cpu->mesh(), cpu->framed_avatar()).ok());
  EXPECT_FALSE(g->fetch(fa.mutable_pixels(RenderAccess::key())).ok()) << "fetch before submit";
  ASSERT_TRUE(g->submit(cpu->mesh().vertices).ok());
  cv::Mat out(480, 640, CV_8UC3);
  ASSERT_TRUE(g->fetch(out).ok());
  EXPECT_LT(test::mad(out, cpu->framed_avatar()), kGlesCpuMad) << "neutral vertices: the texture";
}

}  // namespace
}  // namespace guise::render
