// Tracker speed at 640x480 (the daemon's tracking size), one core:
//   BM_TrackStep            the whole per-frame step (scene-cut check + re-init + fit + 3D +
//                           failure check + pupils + smoothing) in steady state
//   BM_TrackStepWithoutCutCheck  the same with the scene-cut check off
//   BM_DetectAndFitEveryFrame  the naive alternative: HOG detection + 68-point fit per frame
//   BM_Detect               detection when lost
//   BM_Fit, BM_NccSearch, BM_ShapeFit  the parts
// Input: the carphone clip upscaled to 640x480, played forwards then backwards so the
// steady state has no jump at the loop point.
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "track/tracker.hpp"
#include "models/training_data.hpp"

namespace {

using namespace guise::track;

const std::vector<cv::Mat>& frames() {
  static const std::vector<cv::Mat> f = [] {
    std::vector<cv::Mat> out;
    cv::VideoCapture cap((default_data_dir() / "carphone.mp4").string());
    cv::Mat bgr, g, big;
    while (cap.read(bgr)) {
      cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
      cv::resize(g, big, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
      out.push_back(big.clone());
    }
    if (out.empty()) {
      std::fprintf(stderr, "track_bench: cannot read carphone.mp4 under %s: run scripts/fetch-data\n",
                   default_data_dir().c_str());
      std::exit(66);
    }
    for (int i = static_cast<int>(out.size()) - 2; i > 0; --i) out.push_back(out[i]);
    return out;
  }();
  return f;
}

Tracker make(const TrackerOptions& o) {
  auto r = Tracker::create(o);
  if (!r) {
    std::fprintf(stderr, "track_bench: %s\n", r.error().message.c_str());
    std::exit(66);
  }
  return std::move(r.value());
}

Tracker& tracker() {
  static Tracker t = make({});
  return t;
}

// The same without the scene-cut check (its cost on the frame path is the difference).
Tracker& tracker_without_cut_check() {
  static Tracker t = [] {
    TrackerOptions o;
    o.scene_cut_ncc = 0.f;
    return make(o);
  }();
  return t;
}

void track_step(benchmark::State& state, Tracker& t) {
  const auto& f = frames();
  t.reset();
  std::size_t i = 0;
  (void)t.process(f[0], 0);
  std::int64_t lost = 0, n = 0;
  const std::int64_t passes0 = t.second_passes();
  for (auto _ : state) {
    i = (i + 1) % f.size();
    FaceState s = t.track(f[i], static_cast<std::int64_t>(++n) * 33'333'333);
    benchmark::DoNotOptimize(s.points.data());
    if (!s.ok) {
      state.PauseTiming();
      ++lost;
      (void)t.process(f[i], n * 33'333'333);
      state.ResumeTiming();
    }
  }
  state.counters["lost"] = static_cast<double>(lost);
  state.counters["second_pass_rate"] =
      static_cast<double>(t.second_passes() - passes0) / static_cast<double>(std::max<std::int64_t>(n, 1));
}
void BM_TrackStep(benchmark::State& state) { track_step(state, tracker()); }
BENCHMARK(BM_TrackStep)->Unit(benchmark::kMillisecond)->MinTime(2.0);
void BM_TrackStepWithoutCutCheck(benchmark::State& state) {
  track_step(state, tracker_without_cut_check());
}
BENCHMARK(BM_TrackStepWithoutCutCheck)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_DetectAndFitEveryFrame(benchmark::State& state) {
  const auto& f = frames();
  Detector det;
  const Aligner& al = tracker().aligner();
  std::size_t i = 0;
  std::int64_t missed = 0;
  for (auto _ : state) {
    i = (i + 1) % f.size();
    const auto boxes = det.detect(f[i]);
    if (boxes.empty()) { ++missed; continue; }
    Shape2D s = al.fit(f[i], cv::Rect2f(boxes.front()));
    benchmark::DoNotOptimize(s.data());
  }
  state.counters["missed"] = static_cast<double>(missed);
}
BENCHMARK(BM_DetectAndFitEveryFrame)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_Detect(benchmark::State& state) {
  const auto& f = frames();
  Detector det;
  std::size_t i = 0;
  for (auto _ : state) {
    i = (i + 1) % f.size();
    auto boxes = det.detect(f[i]);
    benchmark::DoNotOptimize(boxes.data());
  }
}
BENCHMARK(BM_Detect)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_Fit(benchmark::State& state) {
  const auto& f = frames();
  Detector det;
  const auto boxes = det.detect(f[0]);
  if (boxes.empty()) { state.SkipWithError("no face in frame 0"); return; }
  const Aligner& al = tracker().aligner();
  for (auto _ : state) {
    Shape2D s = al.fit(f[0], cv::Rect2f(boxes.front()));
    benchmark::DoNotOptimize(s.data());
  }
}
BENCHMARK(BM_Fit)->Unit(benchmark::kMillisecond)->MinTime(1.0);

void BM_NccSearch(benchmark::State& state) {
  const auto& f = frames();
  Tracker& t = tracker();
  t.reset();
  const FaceState s = t.process(f[0], 0);
  if (!s.ok) { state.SkipWithError("no face in frame 0"); return; }
  Reinitializer r;
  r.update(f[0], box_from_shape(s.points));
  for (auto _ : state) {
    auto res = r.search(f[1], 0.f);
    benchmark::DoNotOptimize(res.score);
  }
}
BENCHMARK(BM_NccSearch)->Unit(benchmark::kMicrosecond)->MinTime(1.0);

void BM_ShapeFit(benchmark::State& state) {
  const auto& f = frames();
  Tracker& t = tracker();
  t.reset();
  const FaceState s = t.process(f[0], 0);
  if (!s.ok) { state.SkipWithError("no face in frame 0"); return; }
  for (auto _ : state) {
    ShapeFit fit = fit_shape_model(t.shape_model(), s.points);
    benchmark::DoNotOptimize(fit.pose.yaw_deg);
  }
}
BENCHMARK(BM_ShapeFit)->Unit(benchmark::kMicrosecond)->MinTime(1.0);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one core, as the goal is stated
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
