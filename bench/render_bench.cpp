// Renderer speed at 1280x720 on one core (cv::setNumThreads(1); for GLES on llvmpipe set
// LP_NUM_THREADS=1 in the environment for a one-core figure). Report medians:
//   build/bench/render_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>

#include <array>
#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/pixel_format.hpp"
#include "render/avatar_renderer.hpp"
#include "render/gles_warper.hpp"

namespace {

using namespace guise;
using namespace guise::render;

const cv::Size kOutput(1280, 720);

// Two talking, turning poses, alternated so no frame repeats the last one.
std::array<RenderInput, 2> poses(const AvatarRenderer& r) {
  std::array<RenderInput, 2> in{r.neutral_input(), r.neutral_input()};
  for (int k = 0; k < 2; ++k) {
    auto& t = in[k].target;
    const float open = k ? 22.f : 8.f, deg = k ? 6.f : -4.f;
    for (int i : {5, 6, 7, 8, 9, 10, 11, 55, 56, 57, 58, 59, 65, 66, 67}) t(i, 1) += open;
    const float cx = t.col(0).mean(), cy = t.col(1).mean();
    const float c = std::cos(deg * 0.0174533f), s = std::sin(deg * 0.0174533f);
    for (int i = 0; i < 68; ++i) {
      const float x = t(i, 0) - cx, y = t(i, 1) - cy;
      t(i, 0) = cx + c * x - s * y + (k ? 12.f : -9.f);
      t(i, 1) = cy + s * x + c * y;
    }
    in[k].pupil_rel[0].x += k ? 0.1f : -0.1f;
    in[k].pupil_rel[1].x += k ? 0.1f : -0.1f;
    in[k].eye_openness = {k ? 0.7f : 1.f, k ? 0.7f : 1.f};
    in[k].mouth_openness = k ? 0.8f : 0.3f;
  }
  return in;
}

void run(benchmark::State& state, Backend backend, bool convert) {
  cv::setNumThreads(1);
  RenderOptions o;
  o.output = kOutput;
  o.backend = backend;
  auto r = AvatarRenderer::create(o);
  if (!r) {
    state.SkipWithError(r.error().message.c_str());
    return;
  }
  static const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  if (auto s = (*r)->set_avatar(a); !s) {
    state.SkipWithError(s.error().message.c_str());
    return;
  }
  const auto in = poses(**r);
  BufferPool pool(kOutput.width, kOutput.height, CV_8UC3, 1);
  RenderedFrame out(*pool.acquire(), 0, 0);
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, kOutput.width, kOutput.height));
  cv::Mat scratch;
  std::size_t k = 0;
  for (auto _ : state) {
    if (auto s = (*r)->render(in[k++ & 1], nullptr, out); !s) {
      state.SkipWithError(s.error().message.c_str());
      return;
    }
    if (convert) bgr_to_yuyv(out.pixels(), yuyv, scratch);
    benchmark::DoNotOptimize(out.pixels().data);
  }
  state.SetLabel((*r)->backend_description());
}

void BM_RenderCpu(benchmark::State& s) { run(s, Backend::kCpu, false); }
void BM_RenderCpuPlusYuyv(benchmark::State& s) { run(s, Backend::kCpu, true); }
void BM_RenderGles(benchmark::State& s) { run(s, Backend::kGles, false); }
void BM_RenderGlesPlusYuyv(benchmark::State& s) { run(s, Backend::kGles, true); }

// The GLES warp alone: draw + PBO readback into BGR, no CPU compositing.
void BM_GlesWarpReadback(benchmark::State& state) {
  cv::setNumThreads(1);
  RenderOptions o;
  o.output = kOutput;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  static const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  (void)r->set_avatar(a);
  auto g = GlesWarper::create(kOutput, false);
  if (!g) {
    state.SkipWithError(g.error().message.c_str());
    return;
  }
  (void)(*g)->set_mesh(r->mesh(), r->framed_avatar());
  const auto in = poses(*r);
  std::array<std::vector<cv::Point2f>, 2> targets;
  for (int k = 0; k < 2; ++k) mesh_targets(r->mesh(), in[k].target, targets[k]);
  cv::Mat out(kOutput, CV_8UC3);
  std::size_t k = 0;
  for (auto _ : state) {
    (void)(*g)->warp(targets[k++ & 1], out);
    benchmark::DoNotOptimize(out.data);
  }
  state.SetLabel((*g)->renderer());
}

// Mesh targets (similarity fit + support points): part of every frame.
void BM_MeshTargets(benchmark::State& state) {
  RenderOptions o;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  static const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  (void)r->set_avatar(a);
  const auto in = poses(*r);
  std::vector<cv::Point2f> t;
  std::size_t k = 0;
  for (auto _ : state) {
    mesh_targets(r->mesh(), in[k++ & 1].target, t);
    benchmark::DoNotOptimize(t.data());
  }
}

}  // namespace

BENCHMARK(BM_MeshTargets);
BENCHMARK(BM_RenderCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderCpuPlusYuyv)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderGles)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGlesPlusYuyv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlesWarpReadback)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
