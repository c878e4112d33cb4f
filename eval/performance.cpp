#include "eval/performance.hpp"

#include <algorithm>
#include <string>
#include <unistd.h>

#include <fmt/format.h>

#include "core/frame.hpp"
#include "core/landmarks.hpp"
#include "io/open.hpp"
#include "io/spec.hpp"
#include "io/y4m_sink.hpp"
#include "render/avatar_renderer.hpp"
#include "render/oral_cavity.hpp"

namespace guise::eval {

namespace {

Result<avatar::Landmarks> expression_points(const avatar::Avatar& a, const std::string& name) {
  if (name == "neutral") return a.landmarks;
  std::string known;
  for (const auto& k : a.keyframes) {
    if (k.name == name) return k.landmarks;
    known += (known.empty() ? "" : ", ") + k.name;
  }
  return make_error(Errc::kInvalidArgument,
                    fmt::format("avatar '{}' has no keyframe '{}' (it has: {})", a.name, name,
                                known.empty() ? "none" : known));
}

}  // namespace

Result<Performance> perform(const avatar::Avatar& avatar, const std::vector<Act>& script,
                            cv::Size size, const std::filesystem::path& out, int fps,
                            double ease_s) {
  render::RenderOptions o;
  o.output = size;
  o.backend = render::Backend::kCpu;  // the same pixels on every machine
  auto r = render::AvatarRenderer::create(o);
  if (!r) return r.error();
  if (auto s = (*r)->set_avatar(avatar); !s) return s.error();
  auto sink = io::open_y4m_sink(io::Spec{"y4m", out.string(), {}},
                                {size.width, size.height, fps, PixelFormat::kI420});
  if (!sink) return sink.error();
  Performance p;
  p.fps = fps;
  BufferPool pool(size.width, size.height, CV_8UC3, 1);
  render::RenderInput in = (*r)->neutral_input();
  avatar::Landmarks from = avatar.landmarks;
  std::uint64_t sequence = 0;
  for (std::size_t a = 0; a < script.size(); ++a) {
    auto to = expression_points(avatar, script[a].expression);
    if (!to) return to.error();
    const int frames = static_cast<int>(std::lround(script[a].seconds * fps));
    for (int n = 0; n < frames; ++n, ++sequence) {
      const double t = static_cast<double>(n) / fps;
      const double u = ease_s > 0 ? std::clamp(t / ease_s, 0.0, 1.0) : 1.0;
      const float w = static_cast<float>(u * u * (3 - 2 * u));  // smoothstep
      in.target = (*r)->to_output(from + w * (*to - from));
      in.mouth_openness = render::mouth_openness_of(in.target);
      RenderedFrame f(*pool.acquire(), sequence,
                      static_cast<TimestampNs>(sequence) * 1'000'000'000 / fps);
      if (auto s = (*r)->render(in, nullptr, f); !s) return s.error();
      if (auto w2 = (*sink)->write(f); !w2) return w2.error();
      p.act.push_back(static_cast<int>(a));
      p.weight.push_back(w);
    }
    from = *to;
  }
  if (auto c = (*sink)->close(); !c) return c.error();
  return p;
}

Result<pipeline::UserProfile> capture_profile(const std::filesystem::path& clip,
                                              const pipeline::Settings& settings,
                                              std::vector<std::string> expressions,
                                              std::vector<pipeline::CaptureEvent>* events) {
  auto pipe = pipeline::Pipeline::create(settings);
  if (!pipe) return pipe.error();
  const bool guided = !expressions.empty();
  if (guided) {
    if (auto r = (*pipe)->start_expression_capture(std::move(expressions)); !r) return r.error();
  } else {
    (*pipe)->recalibrate(true);
  }
  auto source = io::open_source("replay:" + clip.string(), {});
  if (!source) return source.error();
  std::string last_refusal;
  for (;;) {
    auto frame = (*source)->read(std::chrono::milliseconds(60'000));
    if (!frame) {
      if (frame.error().code != Errc::kEndOfStream) return frame.error();
      return make_error(Errc::kEndOfStream,
                        fmt::format("{}: the clip ended before the capture did{}", clip.string(),
                                    last_refusal.empty() ? "" : " (last refused: " + last_refusal + ")"));
    }
    if (auto r = (*pipe)->process(*frame); !r) return r.error();
    for (auto& e : (*pipe)->take_capture_events()) {
      if (e.kind == pipeline::CaptureEvent::Kind::kRefused) last_refusal = e.step + ": " + e.message;
      if (events) events->push_back(std::move(e));
    }
    if (auto p = (*pipe)->take_captured_profile()) return std::move(*p);
  }
}

pipeline::UserProfile transplant_expressions(const pipeline::UserProfile& user,
                                             const pipeline::UserProfile& donor) {
  pipeline::UserProfile out = user;
  out.expressions.clear();
  const float scale = eye_distance(user.neutral) / std::max(eye_distance(donor.neutral), 1e-6f);
  for (const auto& e : donor.expressions) {
    out.expressions.push_back({e.name, user.neutral + scale * (e.shape - donor.neutral), e.captured});
  }
  return out;
}

Result<pipeline::UserProfile> stand_in_profile(const std::filesystem::path& clip,
                                               const pipeline::Settings& settings) {
  auto neutral = capture_profile(clip, settings, {});
  if (!neutral) return neutral.error();
  auto cartoon = avatar::make_builtin_avatar("cartoon", 512);
  if (!cartoon) return cartoon.error();
  const auto dir = std::filesystem::temp_directory_path() /
                   ("guise-stand-in-profile." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  constexpr double kAct = 3.6;  // a capture step: 1.5 s of prompt, a 2 s hold
  auto acts = perform(*cartoon, {{"neutral", kAct}, {"joy", kAct}, {"surprise", kAct}},
                      {480, 360}, dir / "driver.y4m");
  Result<pipeline::UserProfile> donor =
      acts ? capture_profile(dir / "driver.y4m", settings, {"joy", "surprise"})
           : Result<pipeline::UserProfile>(acts.error());
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  if (!donor) return donor.error();
  return transplant_expressions(*neutral, *donor);
}

}  // namespace guise::eval
