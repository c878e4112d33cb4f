#include "render/cpu_warper.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "render/avatar_renderer.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

// remap and warpAffine both use 5-bit fixed-point interpolation; rounding of the
// per-triangle affine maps may move a sample by 1/32 px.
constexpr double kAffineMad = 0.25;
constexpr double kAffineMax = 8;  // grey levels, at the sharpest anti-aliased edges
constexpr double kIdentityExact = 0;

struct Fixture {
  std::unique_ptr<AvatarRenderer> renderer;
  avatar::Avatar avatar;
};

Fixture make(const char* name, cv::Size out = {1280, 720}) {
  RenderOptions o;
  o.output = out;
  o.backend = Backend::kCpu;
  Fixture f{AvatarRenderer::create(o).value(), avatar::make_builtin_avatar(name, 512).value()};
  EXPECT_TRUE(f.renderer->set_avatar(f.avatar).ok());
  return f;
}

TEST(CpuWarper, NeutralTargetsCopyTheCachedFrameAndRenderNothing) {
  auto f = make("cartoon");
  const Mesh& mesh = f.renderer->mesh();
  CpuWarper w;
  const cv::Mat tex = f.renderer->framed_avatar();
  w.set_mesh(mesh, tex);
  cv::Mat out(tex.size(), CV_8UC3, cv::Scalar(1, 2, 3));
  w.warp(mesh.vertices, out);
  EXPECT_TRUE(w.last_region().empty());
  EXPECT_EQ(cv::norm(out, tex, cv::NORM_INF), kIdentityExact);
}

TEST(CpuWarper, AKnownAffineTargetReproducesWarpAffine) {
  auto f = make("mask");
  const Mesh& mesh = f.renderer->mesh();
  const cv::Mat tex = f.renderer->framed_avatar();
  const cv::Matx23f a(std::cos(0.1f) * 1.07f, -std::sin(0.1f) * 1.07f, 40.f, std::sin(0.1f) * 1.07f,
                      std::cos(0.1f) * 1.07f, -55.f);
  std::vector<cv::Point2f> targets;
  for (const auto& v : mesh.vertices) targets.push_back(a * cv::Vec3f(v.x, v.y, 1));
  CpuWarper w;
  w.set_mesh(mesh, tex);
  cv::Mat out(tex.size(), CV_8UC3);
  w.warp(targets, out);
  cv::Mat expected;
  cv::warpAffine(tex, expected, cv::Mat(a), tex.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  EXPECT_LT(test::mad(out, expected), kAffineMad);
  // The frame's outermost pixels sit on the clamped border in both; compare the inside.
  const cv::Rect inner(2, 2, tex.cols - 4, tex.rows - 4);
  cv::Mat d;
  cv::absdiff(out(inner), expected(inner), d);
  cv::Mat grey;
  cv::cvtColor(d, grey, cv::COLOR_BGR2GRAY);
  // Where the target's preimage leaves the texture, the mesh (anchored at the frame's
  // corners) and warpAffine's replicated border show different parts of the backdrop:
  // compare where both sample the texture itself.
  cv::Mat inside;
  cv::warpAffine(cv::Mat(tex.size(), CV_8UC1, cv::Scalar(255)), inside, cv::Mat(a), tex.size(),
                 cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::erode(inside, inside, cv::Mat(), cv::Point(-1, -1), 2);
  grey.setTo(0, inside(inner) == 0);
  double worst = 0;
  cv::Point where;
  cv::minMaxLoc(grey, nullptr, &worst, nullptr, &where);
  EXPECT_LE(worst, kAffineMax) << "at " << where;
  EXPECT_EQ(w.last_region(), cv::Rect(0, 0, tex.cols, tex.rows));
}

TEST(CpuWarper, OnlyTheMovingRegionIsRendered) {
  auto f = make("robot");
  const Mesh& mesh = f.renderer->mesh();
  CpuWarper w;
  w.set_mesh(mesh, f.renderer->framed_avatar());
  std::vector<cv::Point2f> targets;
  mesh_targets(mesh, test::open_mouth(f.renderer->neutral_target(), 10), targets);
  cv::Mat out(mesh.frame, CV_8UC3);
  w.warp(targets, out);
  const cv::Rect r = w.last_region();
  EXPECT_FALSE(r.empty());
  EXPECT_LT(r.area(), mesh.frame.area() / 4) << "a mouth opening re-renders only the lower face";
}

}  // namespace
}  // namespace guise::render
