#include "eval/performance.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "core/frame.hpp"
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

}  // namespace guise::eval
