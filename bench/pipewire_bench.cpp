// The PipeWire sink's cost per frame against the v4l2 sink's write path, 1280x720 YUY2, in
// one run. Both are paced as guised's output clock paces them (30 frames a second: the
// consumer keeps up, each write fills a real buffer) and timed around write() alone
// (manual time: the wall time of the call, on the calling thread).
//
//   BM_PipewireSinkWrite   the `pipewire` sink with a GStreamer pipewiresrc consumer
//                          attached (started here; needs a PipeWire server, e.g. inside
//                          tests/e2e/pipewire's session, else skipped)
//   BM_V4l2SinkWritePath   the v4l2 sink's write: the loopback device labelled "guise"
//                          when it is loaded, else its path without the device: the same
//                          conversion into the sink's buffer and a write(2) of the frame
//                          into a memfd (the kernel copy v4l2loopback's write makes)
//
// Run: build/bench/pipewire_bench --benchmark_repetitions=5 --benchmark_format=json
// tests/e2e/pipewire/run runs it with its consumer session and prints the medians.
#include <benchmark/benchmark.h>

#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <memory>
#include <thread>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "core/pixel_format.hpp"
#include "io/devices.hpp"
#include "io/open.hpp"
#include "io/pipewire_sink.hpp"
#include "render/access.hpp"

extern char** environ;

namespace {

using namespace guise;
using Clock = std::chrono::steady_clock;

constexpr int kW = 1280, kH = 720, kFps = 30;

// The sink's log lines (spdlog writes to standard output) would break the JSON report.
const bool kQuiet = [] {
  spdlog::set_level(spdlog::level::warn);
  return true;
}();
const io::OutputFormat kFormat{kW, kH, kFps, PixelFormat::kYuyv};

/// Frames that move a little every tick, as a rendered avatar does. No precomputed YUYV:
/// both sinks convert, as they do when the renderer attached none.
struct Frames {
  BufferPool pool{kW, kH, CV_8UC3, 2};
  std::vector<RenderedFrame> frames;
  Frames() {
    cv::RNG rng(7);
    for (int i = 0; i < 2; ++i) {
      RenderedFrame f(*pool.acquire(), static_cast<std::uint64_t>(i), 0);
      cv::Mat& m = f.mutable_pixels(RenderAccess::key());
      cv::Mat knots(9, 16, CV_8UC3);
      rng.fill(knots, cv::RNG::UNIFORM, 0, 256);
      cv::resize(knots, m, m.size(), 0, 0, cv::INTER_CUBIC);
      frames.push_back(std::move(f));
    }
  }
  const RenderedFrame& operator[](std::size_t i) const { return frames[i % frames.size()]; }
};

/// Runs write() once per output period, timing only the call.
template <typename Write>
void paced(benchmark::State& state, Write write) {
  Frames frames;
  const auto period = std::chrono::nanoseconds(1'000'000'000 / kFps);
  auto next = Clock::now();
  std::size_t n = 0;
  for (auto _ : state) {
    std::this_thread::sleep_until(next);
    next += period;
    const auto t0 = Clock::now();
    if (!write(frames[n++])) {
      state.SkipWithError("write failed");
      return;
    }
    state.SetIterationTime(std::chrono::duration<double>(Clock::now() - t0).count());
  }
}

/// A pipewiresrc consumer of node NAME, started with posix_spawnp and killed at the end.
class Consumer {
 public:
  explicit Consumer(const std::string& node) {
    const std::string target = "target-object=" + node;
    std::vector<std::string> args = {"gst-launch-1.0", "-q", "pipewiresrc", target, "!",
                                     "video/x-raw,format=YUY2", "!", "fakesink"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawnp(&pid_, "gst-launch-1.0", nullptr, nullptr, argv.data(), environ) != 0) {
      pid_ = -1;
    }
  }
  ~Consumer() {
    if (pid_ > 0) {
      ::kill(pid_, SIGINT);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  bool started() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
};

void BM_PipewireSinkWrite(benchmark::State& state) {
  if (!io::pipewire_server_reachable()) {
    state.SkipWithError("no PipeWire server answers (run inside a session, e.g. "
                        "tests/e2e/pipewire/run's)");
    return;
  }
  auto sink = io::open_sink("pipewire:guise-bench", kFormat);
  if (!sink) {
    state.SkipWithError(sink.error().message.c_str());
    return;
  }
  Consumer consumer("guise-bench");
  // Frames flow only while a consumer streams: wait for it (10 s at most).
  Frames warm;
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  while (consumer.started() && (*sink)->status().state != "streaming" && Clock::now() < deadline) {
    (void)(*sink)->write(warm[0]);
    std::this_thread::sleep_for(std::chrono::milliseconds(33));
  }
  if ((*sink)->status().state != "streaming") {
    state.SkipWithError("no consumer started streaming within 10 s (gst-launch-1.0 and "
                        "gstreamer1.0-pipewire installed?)");
    return;
  }
  const io::SinkStatus before = (*sink)->status();
  paced(state, [&](const RenderedFrame& f) { return (*sink)->write(f).ok(); });
  const io::SinkStatus after = (*sink)->status();
  state.counters["delivered"] = static_cast<double>(after.delivered.value_or(0) -
                                                    before.delivered.value_or(0));
  state.counters["dropped"] = static_cast<double>(after.dropped - before.dropped);
}
BENCHMARK(BM_PipewireSinkWrite)->Iterations(90)->UseManualTime()->Unit(benchmark::kMicrosecond);

void BM_V4l2SinkWritePath(benchmark::State& state) {
  if (io::find_loopback_device("guise")) {
    auto sink = io::open_sink("v4l2:guise", kFormat);
    if (!sink) {
      state.SkipWithError(sink.error().message.c_str());
      return;
    }
    state.SetLabel("v4l2loopback device");
    paced(state, [&](const RenderedFrame& f) { return (*sink)->write(f).ok(); });
    return;
  }
  // The V4l2Sink::write path without the device: bgr_to_yuyv into a buffer allocated once,
  // then one write(2) of the frame (v4l2loopback copies it into its buffer the same way).
  const int fd = ::memfd_create("guise-bench-v4l2", MFD_CLOEXEC);
  if (fd < 0) {
    state.SkipWithError("memfd_create failed");
    return;
  }
  std::vector<std::uint8_t> out(frame_bytes(PixelFormat::kYuyv, kW, kH));
  cv::Mat scratch;
  state.SetLabel("no loopback device: conversion + write(2) into a memfd");
  paced(state, [&](const RenderedFrame& f) {
    bgr_to_yuyv(f.pixels(), out, scratch);
    return ::pwrite(fd, out.data(), out.size(), 0) == static_cast<ssize_t>(out.size());
  });
  ::close(fd);
}
BENCHMARK(BM_V4l2SinkWritePath)->Iterations(90)->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
