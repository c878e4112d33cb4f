// Renderer speed at 1280x720 on one core (cv::setNumThreads(1); for GLES on llvmpipe set
// LP_NUM_THREADS=1 in the environment for a one-core figure). Report medians:
//   build/bench/render_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only
// Issue 5's goal is BM_TransferRenderYuyv (shape transfer + render + YUYV, <= 4 ms);
// *Yuyv uses core's whole-frame bgr_to_yuyv, *YuyvCached AvatarRenderer::convert_yuyv().
#include <benchmark/benchmark.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "avatar/import.hpp"
#include "track/aligner.hpp"
#include "core/pixel_format.hpp"
#include "render/avatar_renderer.hpp"
#include "render/gles_warper.hpp"
#include "render/oral_cavity.hpp"
#include "render/texture_basis.hpp"
#include "track/shape_model.hpp"
#include "transfer/transfer.hpp"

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

std::shared_ptr<const TextureBasis> texture_basis() {
  static const auto b = [] {
    auto r = load_texture_basis(std::string(GUISE_SOURCE_DIR) + "/models/texture_basis.txt");
    if (!r) {
      std::fprintf(stderr, "%s\n", r.error().message.c_str());
      std::exit(1);
    }
    return std::make_shared<const TextureBasis>(std::move(*r));
  }();
  return b;
}

enum class Convert { kNone, kWhole, kCached };

void run(benchmark::State& state, Backend backend, Convert convert, bool texture = false,
         YuyvConversion yuyv_site = YuyvConversion::kAuto) {
  cv::setNumThreads(1);
  RenderOptions o;
  o.output = kOutput;
  o.backend = backend;
  o.yuyv = yuyv_site;
  if (texture) o.texture = texture_basis();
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
    if (convert == Convert::kWhole) bgr_to_yuyv(out.pixels(), yuyv, scratch);
    if (convert == Convert::kCached) (*r)->convert_yuyv(out, yuyv);
    benchmark::DoNotOptimize(out.pixels().data);
    benchmark::DoNotOptimize(yuyv.data());
  }
  state.SetLabel((*r)->backend_description() + ((*r)->yuyv_in_shader() ? ", shader YUYV" : "") +
                 (texture ? ", texture basis" : ""));
}

void BM_RenderCpu(benchmark::State& s) { run(s, Backend::kCpu, Convert::kNone); }
void BM_RenderCpuPlusYuyv(benchmark::State& s) { run(s, Backend::kCpu, Convert::kWhole); }
void BM_RenderCpuPlusYuyvCached(benchmark::State& s) { run(s, Backend::kCpu, Convert::kCached); }
void BM_RenderCpuTexture(benchmark::State& s) { run(s, Backend::kCpu, Convert::kNone, true); }
void BM_RenderCpuTexturePlusYuyvCached(benchmark::State& s) {
  run(s, Backend::kCpu, Convert::kCached, true);
}
void BM_RenderGles(benchmark::State& s) { run(s, Backend::kGles, Convert::kNone); }
void BM_RenderGlesPlusYuyv(benchmark::State& s) { run(s, Backend::kGles, Convert::kWhole); }
// convert_yuyv() with the shader pass forced (auto takes the CPU on llvmpipe).
void BM_RenderGlesPlusShaderYuyv(benchmark::State& s) {
  run(s, Backend::kGles, Convert::kCached, false, YuyvConversion::kShader);
}

// The colour photo avatar (Debian python3-skimage's astronaut.png, scripts/fetch-data),
// imported as `guisectl avatar import` does: annotation and foreground matte.
const avatar::Avatar* astronaut() {
  static const std::optional<avatar::Avatar> a = []() -> std::optional<avatar::Avatar> {
    const char* cache = std::getenv("GUISE_CACHE");
    const std::filesystem::path dir =
        cache && *cache ? std::filesystem::path(cache)
                        : std::filesystem::path(std::getenv("HOME") ? std::getenv("HOME") : "/root") /
                              ".cache/guise";
    auto aligner = track::Aligner::load();
    if (!aligner) return std::nullopt;
    auto av = avatar::import_avatar(dir / "data/skimage/astronaut.png", {}, **aligner);
    if (!av) return std::nullopt;
    return std::move(*av);
  }();
  return a ? &*a : nullptr;
}

// The figure: eq. 12 + head pose (the transfer), render, YUYV, CPU renderer.
void transfer_render_yuyv(benchmark::State& state, bool texture, const avatar::Avatar* photo = nullptr,
                          const char* background = "auto") {
  cv::setNumThreads(1);
  auto model = track::load_shape_model(std::string(GUISE_SOURCE_DIR) + "/models/shape_model.txt");
  if (!model) {
    state.SkipWithError(model.error().message.c_str());
    return;
  }
  RenderOptions o;
  o.output = kOutput;
  o.backend = Backend::kCpu;
  if (texture) o.texture = texture_basis();
  o.background_override = parse_background(background).value();
  auto r = AvatarRenderer::create(o).value();
  static const avatar::Avatar mask = avatar::make_builtin_avatar("mask", 512).value();
  const avatar::Avatar& a = photo ? *photo : mask;
  if (auto s = r->set_avatar(a); !s) {
    state.SkipWithError(s.error().message.c_str());
    return;
  }
  transfer::Transfer t(*model);
  (void)t.register_avatar(a);
  // A user face: the model mean seen frontally, then two expressive, turned frames.
  auto face = [&](float yaw, float jaw) {
    track::FaceState f;
    f.ok = true;
    f.pose = {yaw, -3.f, 2.f, 2.4f, 320.f, 240.f};
    track::Shape3D x = model->mean + jaw * transfer::fap_field(12, transfer::FapUnits{1, 1, 1, 1, 1});
    f.shape3d = x;
    const Eigen::Matrix3f rot = track::rotation_from_euler(yaw, -3.f, 2.f);
    for (int i = 0; i < track::kNumPoints; ++i) {
      const Eigen::Vector3f q = 2.4f * (rot * x.row(i).transpose());
      f.points(i, 0) = q.x() + 320.f;
      f.points(i, 1) = q.y() + 240.f;
    }
    return f;
  };
  (void)t.register_user(face(0.f, 0.f));
  const std::array<track::FaceState, 2> faces{face(8.f, 6.f), face(-6.f, 14.f)};
  RenderInput in = r->neutral_input();
  BufferPool pool(kOutput.width, kOutput.height, CV_8UC3, 1);
  RenderedFrame out(*pool.acquire(), 0, 0);
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, kOutput.width, kOutput.height));
  std::size_t k = 0;
  for (auto _ : state) {
    in.target = r->to_output(t.apply(faces[k++ & 1]));
    if (auto s = r->render(in, nullptr, out); !s) {
      state.SkipWithError(s.error().message.c_str());
      return;
    }
    r->convert_yuyv(out, yuyv);
    benchmark::DoNotOptimize(yuyv.data());
  }
  state.SetLabel(std::string(texture ? "cpu, texture basis" : "cpu") + ", " + a.name + ", " +
                 background);
}
void BM_TransferRenderYuyv(benchmark::State& s) { transfer_render_yuyv(s, false); }
// A photo on its backdrop (blur) and on a flat colour: the backdrop is made once per
// avatar, so the per-frame cost is the mask's.
void BM_TransferRenderYuyvPhotoBlur(benchmark::State& s) {
  if (!astronaut()) return s.SkipWithError("astronaut.png missing or not annotated: scripts/fetch-data");
  transfer_render_yuyv(s, false, astronaut(), "blur");
}
void BM_TransferRenderYuyvPhotoColour(benchmark::State& s) {
  if (!astronaut()) return s.SkipWithError("astronaut.png missing or not annotated: scripts/fetch-data");
  transfer_render_yuyv(s, false, astronaut(), "#2a5d8f");
}

// The astronaut's own teeth put back into her mouth opened by 20 px at 1280x720, alone
// (paint_own_teeth(), part of every frame of BM_TransferRenderYuyvPhotoBlur).
void BM_OwnTeeth(benchmark::State& state) {
  if (!astronaut()) return state.SkipWithError("astronaut.png missing or not annotated: scripts/fetch-data");
  RenderOptions o;
  o.output = kOutput;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  if (auto s = r->set_avatar(*astronaut()); !s) return state.SkipWithError(s.error().message.c_str());
  avatar::Landmarks target = r->neutral_target();
  for (int i : {65, 66, 67}) target(i, 1) += 20.f;
  cv::Mat out = r->framed_avatar().clone();
  MouthScratch scratch;
  for (auto _ : state) {
    paint_own_teeth(out, r->framed_avatar(), r->neutral_target(), target, scratch);
    benchmark::DoNotOptimize(out.data);
  }
}

// Switching to an imported photo at 1280x720: framing, backdrop, matte, irises, mesh.
void BM_AvatarSwitchPhoto(benchmark::State& state) {
  cv::setNumThreads(1);
  if (!astronaut()) return state.SkipWithError("astronaut.png missing or not annotated");
  RenderOptions o;
  o.output = kOutput;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  static const avatar::Avatar mask = avatar::make_builtin_avatar("mask", 512).value();
  std::size_t k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    (void)r->set_avatar(mask);
    state.ResumeTiming();
    if (auto s = r->set_avatar(*astronaut()); !s) return state.SkipWithError(s.error().message.c_str());
    ++k;
  }
  state.SetLabel("astronaut, blur");
}
void BM_TransferRenderYuyvTexture(benchmark::State& s) { transfer_render_yuyv(s, true); }

// The texture basis alone (eq. 17 at run time: the change added to the texture's face box).
void BM_TextureSynth(benchmark::State& state) {
  cv::setNumThreads(1);
  RenderOptions o;
  o.output = kOutput;
  o.backend = Backend::kCpu;
  auto r = AvatarRenderer::create(o).value();
  static const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  (void)r->set_avatar(a);
  TextureSynth synth;
  synth.prepare(*texture_basis(), r->neutral_target(), kOutput);
  const auto in = poses(*r);
  cv::Mat texture = r->framed_avatar().clone(), textured = texture.clone();
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(synth.apply(in[k++ & 1].target, 1.f, texture, textured));
  }
  state.SetLabel(std::to_string(synth.box().width) + "x" + std::to_string(synth.box().height) +
                 " face box");
}

// The GLES warp alone (draw + PBO readback into BGR, no CPU compositing), and the YUYV
// conversion after it: BGR readback + CPU bgr_to_yuyv, against the shader pass (YUYV
// readback only). On llvmpipe the pass is the slower one.
enum class GlesOut { kBgr, kCpuYuyv, kShaderYuyv };
void gles_warp(benchmark::State& state, GlesOut mode) {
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
  if (mode == GlesOut::kShaderYuyv) {
    if (auto y = (*g)->set_yuyv_pass(true); !y) {
      state.SkipWithError(y.error().message.c_str());
      return;
    }
    (*g)->set_bgr_readback(false);
  }
  const auto in = poses(*r);
  std::array<std::vector<cv::Point2f>, 2> targets;
  for (int k = 0; k < 2; ++k) mesh_targets(r->mesh(), in[k].target, targets[k]);
  cv::Mat out(kOutput, CV_8UC3), scratch;
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, kOutput.width, kOutput.height));
  std::size_t k = 0;
  for (auto _ : state) {
    switch (mode) {
      case GlesOut::kBgr:
        (void)(*g)->warp(targets[k++ & 1], out);
        benchmark::DoNotOptimize(out.data);
        break;
      case GlesOut::kCpuYuyv:
        (void)(*g)->submit(targets[k++ & 1]);
        (void)(*g)->fetch(out);
        bgr_to_yuyv(out, yuyv, scratch);
        benchmark::DoNotOptimize(yuyv.data());
        break;
      case GlesOut::kShaderYuyv:
        (void)(*g)->submit(targets[k++ & 1]);
        (void)(*g)->fetch_yuyv(yuyv);
        benchmark::DoNotOptimize(yuyv.data());
        break;
    }
  }
  state.SetLabel((*g)->renderer());
}
void BM_GlesWarpReadback(benchmark::State& s) { gles_warp(s, GlesOut::kBgr); }
void BM_GlesWarpCpuYuyv(benchmark::State& s) { gles_warp(s, GlesOut::kCpuYuyv); }
void BM_GlesWarpShaderYuyv(benchmark::State& s) { gles_warp(s, GlesOut::kShaderYuyv); }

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
BENCHMARK(BM_RenderCpuPlusYuyvCached)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderCpuTexture)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderCpuTexturePlusYuyvCached)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TransferRenderYuyv)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TransferRenderYuyvPhotoBlur)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TransferRenderYuyvPhotoColour)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OwnTeeth)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AvatarSwitchPhoto)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TransferRenderYuyvTexture)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TextureSynth)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderGles)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGlesPlusYuyv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGlesPlusShaderYuyv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlesWarpReadback)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlesWarpCpuYuyv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlesWarpShaderYuyv)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
