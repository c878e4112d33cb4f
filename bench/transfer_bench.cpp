// Expression transfer timings (issue 4): avatar switch (lifting + q_e) for a 1024^2
// avatar, image decode excluded; new-user registration (p_e + R); per-frame eq. 12 + pose.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>

#include "avatar/avatar.hpp"
#include "track/shape_model.hpp"
#include "transfer/transfer.hpp"

namespace {

using namespace guise;

const track::ShapeModel& model() {
  static const track::ShapeModel m = [] {
    auto r = track::load_shape_model(std::string(GUISE_SOURCE_DIR) + "/models/shape_model.txt");
    if (!r) {
      std::fprintf(stderr, "%s\n", r.error().message.c_str());
      std::exit(1);
    }
    return *r;
  }();
  return m;
}

const avatar::Avatar& avatar1024() {
  static const avatar::Avatar a = *avatar::make_builtin_avatar("robot", 1024);
  return a;
}

track::FaceState face(float yaw, float jaw_mm) {
  track::FaceState f;
  f.ok = true;
  f.pose = {yaw, -4.f, 3.f, 2.4f, 320.f, 240.f};
  f.shape3d = model().mean;
  track::Shape3D x = model().mean;
  x += jaw_mm * transfer::fap_field(12, transfer::FapUnits{1, 1, 1, 1, 1});
  const Eigen::Matrix3f r = track::rotation_from_euler(yaw, -4.f, 3.f);
  for (int i = 0; i < track::kNumPoints; ++i) {
    const Eigen::Vector3f q = 2.4f * (r * x.row(i).transpose());
    f.points(i, 0) = q.x() + 320.f;
    f.points(i, 1) = q.y() + 240.f;
  }
  return f;
}

void BM_RegisterAvatar1024(benchmark::State& state) {
  transfer::Transfer t(model());
  const auto& a = avatar1024();
  for (auto _ : state) {
    auto r = t.register_avatar(a);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_RegisterAvatar1024)->Unit(benchmark::kMillisecond);

void BM_RegisterUser(benchmark::State& state) {
  transfer::Transfer t(model());
  (void)t.register_avatar(avatar1024());
  const auto n = face(2.f, 0.f);
  for (auto _ : state) {
    auto r = t.register_user(n);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_RegisterUser)->Unit(benchmark::kMillisecond);

// With a profile (docs/profile.md): the user's joy, surprise and anger paired with the
// robot's keyframes of the same names join the semantic term (issue: <= 20 ms).
void BM_RegisterUserWithProfileExpressions(benchmark::State& state) {
  transfer::Transfer t(model());
  (void)t.register_avatar(avatar1024());
  const auto n = face(2.f, 0.f);
  std::vector<transfer::UserExpression> expressions;
  const char* names[] = {"joy", "surprise", "anger"};
  for (int k = 0; k < 3; ++k) {
    expressions.push_back(*transfer::expression_from(names[k], face(2.f, 4.f + 4.f * k)));
  }
  for (auto _ : state) {
    auto r = t.register_user(n, expressions);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_RegisterUserWithProfileExpressions)->Unit(benchmark::kMillisecond);

void BM_ApplyPerFrame(benchmark::State& state) {
  transfer::Transfer t(model());
  (void)t.register_avatar(avatar1024());
  (void)t.register_user(face(2.f, 0.f));
  const auto f = face(14.f, 7.f);
  for (auto _ : state) {
    track::Shape2D x = t.apply(f);
    benchmark::DoNotOptimize(x);
  }
}
BENCHMARK(BM_ApplyPerFrame)->Unit(benchmark::kMicrosecond);

void BM_NeutralCaptureAdd(benchmark::State& state) {
  transfer::NeutralCapture cap;
  auto f = face(1.f, 0.f);
  std::int64_t t = 0;
  for (auto _ : state) {
    f.timestamp_ns = t;
    t += 1;  // stays inside the window; capacity bounds the frames kept
    benchmark::DoNotOptimize(cap.add(f));
    if (cap.frames() >= 300) cap.reset();
  }
}
BENCHMARK(BM_NeutralCaptureAdd)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
