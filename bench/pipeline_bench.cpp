// The whole per-frame chain (issue 5), on one core (cv::setNumThreads(1)): 640x480 MJPEG
// decode, tracking, transfer, CPU render, 1280x720 YUYV conversion (the pipeline attaches
// it to the frame, converting only what changed; the v4l2 sink writes those bytes). The stages alone are
// in track_bench, transfer_bench and render_bench.
// Run: build/bench/pipeline_bench --benchmark_format=json
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/mjpeg_decoder.hpp"
#include "core/pixel_format.hpp"
#include "pipeline/pipeline.hpp"

namespace {

using namespace guise;

std::string clip_path() {
  const char* c = std::getenv("GUISE_CACHE");
  const std::string cache = c && *c ? c : std::string(std::getenv("HOME")) + "/.cache/guise";
  return cache + "/data/carphone.mp4";
}

/// The clip upscaled to 640x480 and MJPEG-encoded, as a webcam would deliver it.
const std::vector<std::vector<std::uint8_t>>& mjpeg_frames() {
  static const auto frames = [] {
    std::vector<std::vector<std::uint8_t>> out;
    cv::VideoCapture cap(clip_path(), cv::CAP_FFMPEG);
    cv::Mat f, big;
    while (cap.read(f)) {
      cv::resize(f, big, {640, 480}, 0, 0, cv::INTER_CUBIC);
      out.emplace_back();
      cv::imencode(".jpg", big, out.back(), {cv::IMWRITE_JPEG_QUALITY, 85});
    }
    return out;
  }();
  return frames;
}

std::unique_ptr<pipeline::Pipeline> make_pipeline() {
  pipeline::Settings s;
  s.output = {1280, 720, 30, PixelFormat::kYuyv};
  s.backend = render::Backend::kCpu;
  s.avatar = "mask";
  auto p = pipeline::Pipeline::create(s);
  return p ? std::move(*p) : nullptr;
}

void BM_WholePipeline(benchmark::State& state) {
  cv::setNumThreads(1);
  auto p = make_pipeline();
  if (!p) {
    state.SkipWithError("pipeline");
    return;
  }
  const auto& frames = mjpeg_frames();
  BufferPool camera_pool(640, 480, CV_8UC3, 2);
  MjpegDecoder dec;
  cv::Mat decoded(480, 640, CV_8UC3), scratch;
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, 1280, 720));
  std::size_t i = 0;
  std::uint64_t seq = 0;
  int ok = 0, n = 0;
  for (auto _ : state) {
    CameraFrame cam(*camera_pool.acquire(), seq, static_cast<TimestampNs>(seq) * 33'366'667);
    ++seq;
    if (!dec.decode(frames[i], cam.mutable_pixels(CaptureAccess::key())).ok()) state.SkipWithError("decode");
    auto out = p->process(cam);
    if (!out) {
      state.SkipWithError(out.error().message.c_str());
      break;
    }
    // What the v4l2 sink does: the renderer's attached YUYV, else a whole conversion.
    if (out->yuyv() == nullptr) bgr_to_yuyv(out->pixels(), yuyv, scratch);
    ok += p->face().ok;
    ++n;
    i = (i + 1) % frames.size();
  }
  state.counters["tracked_fraction"] = n ? static_cast<double>(ok) / n : 0;
}
BENCHMARK(BM_WholePipeline)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
