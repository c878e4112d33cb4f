// Foundation benchmarks (issue 2): colour conversion for the sinks, MJPEG decode for
// cameras, y4m writing. Run: build/bench/io_bench --benchmark_format=json
#include <benchmark/benchmark.h>

#include <cstdio>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/mjpeg_decoder.hpp"
#include "core/pixel_format.hpp"
#include "io/y4m_sink.hpp"
#include "render/access.hpp"

namespace {

using namespace guise;

cv::Mat test_image(int w, int h) {
  // A natural-looking frame: smooth colour plus texture, not flat (flat JPEGs decode fast).
  cv::Mat knots(9, 16, CV_8UC3), img, noise(h, w, CV_8UC3);
  cv::RNG rng(42);
  rng.fill(knots, cv::RNG::UNIFORM, 0, 256);
  cv::resize(knots, img, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  rng.fill(noise, cv::RNG::NORMAL, 0, 12);
  img += noise;
  return img;
}

void BM_BgrToYuyv_1280x720(benchmark::State& state) {
  const cv::Mat bgr = test_image(1280, 720);
  std::vector<std::uint8_t> out(frame_bytes(PixelFormat::kYuyv, 1280, 720));
  cv::Mat scratch;
  for (auto _ : state) {
    bgr_to_yuyv(bgr, out, scratch);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_BgrToYuyv_1280x720)->Unit(benchmark::kMillisecond);

void BM_BgrToI420_1280x720(benchmark::State& state) {
  const cv::Mat bgr = test_image(1280, 720);
  std::vector<std::uint8_t> out(frame_bytes(PixelFormat::kI420, 1280, 720));
  for (auto _ : state) {
    bgr_to_i420(bgr, out);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_BgrToI420_1280x720)->Unit(benchmark::kMillisecond);

void BM_MjpegDecode_1280x720(benchmark::State& state) {
  std::vector<std::uint8_t> jpeg;
  cv::imencode(".jpg", test_image(1280, 720), jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
  MjpegDecoder dec;
  cv::Mat out;
  for (auto _ : state) {
    if (!dec.decode(jpeg, out).ok()) state.SkipWithError("decode failed");
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["jpeg_kB"] = static_cast<double>(jpeg.size()) / 1024;
}
BENCHMARK(BM_MjpegDecode_1280x720)->Unit(benchmark::kMillisecond);

void BM_Y4mWrite_1280x720(benchmark::State& state) {
  const char* path = "/tmp/guise-bench.y4m";
  const io::OutputFormat fmt{1280, 720, 30, PixelFormat::kI420};
  BufferPool pool(1280, 720, CV_8UC3, 1);
  RenderedFrame frame(*pool.acquire(), 0, 0);
  test_image(1280, 720).copyTo(frame.mutable_pixels(RenderAccess::key()));
  auto sink = io::open_y4m_sink({"y4m", path, {}}, fmt);
  if (!sink) {
    state.SkipWithError(sink.error().message.c_str());
    return;
  }
  for (auto _ : state) {
    if (!(*sink)->write(frame).ok()) state.SkipWithError("write failed");
  }
  sink->reset();
  std::remove(path);
}
BENCHMARK(BM_Y4mWrite_1280x720)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
