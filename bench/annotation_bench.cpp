// `guisectl annotate`'s redraw cost: the window's picture is drawn on the CPU (OpenCV) on
// every mouse motion while dragging, so it must stay well under a display frame (16 ms).
//   build/bench/annotation_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "avatar/annotation_editor.hpp"

namespace {

using namespace guise::avatar;

Editor make_editor(cv::Size image, cv::Size window) {
  Avatar a;
  a.name = "bench";
  a.image = cv::Mat(image, CV_8UC3);
  cv::randu(a.image, 0, 255);  // cv's default RNG state: deterministic
  a.landmarks = place_template(*frontal_template(), image);
  a.pupils = pupils_from_eyes(a.landmarks);
  a.has_pupils = true;
  return Editor(std::move(*Annotation::create(std::move(a))), {}, window);
}

// A 1024x1024 avatar shown at fit zoom in a 1280x800 window.
void BM_EditorRender(benchmark::State& state) {
  cv::setNumThreads(1);
  Editor e = make_editor({1024, 1024}, {1280, 800});
  for (auto _ : state) {
    cv::Mat m = e.render();
    benchmark::DoNotOptimize(m.data);
  }
}
BENCHMARK(BM_EditorRender)->Unit(benchmark::kMillisecond);

// One drag step: move the grabbed point, then redraw.
void BM_EditorDragStep(benchmark::State& state) {
  cv::setNumThreads(1);
  Editor e = make_editor({1024, 1024}, {1280, 800});
  const cv::Point2f s = e.view().to_screen(e.annotation().point(30));
  e.on_mouse_move(s);
  e.on_mouse_button(EditorButton::kLeft, true, {});
  float dx = 0;
  for (auto _ : state) {
    dx = dx > 20 ? 0 : dx + 1;
    e.on_mouse_move(s + cv::Point2f(dx, 0));
    cv::Mat m = e.render();
    benchmark::DoNotOptimize(m.data);
  }
}
BENCHMARK(BM_EditorDragStep)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
