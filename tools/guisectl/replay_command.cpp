// guisectl replay INPUT --avatar AVATAR --out OUT.y4m [--size WxH] [--framing F]
//                 [--background B]
// The daemon's pipeline, offline: one output frame per input frame, no pacing, deterministic.
#include <unistd.h>

#include <cstdio>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "avatar/load.hpp"
#include "command.hpp"
#include "offline.hpp"
#include "config/config.hpp"
#include "config/value.hpp"
#include "io/open.hpp"
#include "io/y4m_sink.hpp"
#include "pipeline/pipeline.hpp"

namespace guise::cli {
namespace {

/// The y4m header's rate is F<fps>:1; beyond this no player or encoder takes it seriously.
constexpr int kMaxFps = 240;

struct ReplayArgs {
  std::string input;
  std::string avatar = "mask";
  std::string out;
  std::string size = "1280x720";
  std::string framing = "portrait";
  std::string background = "auto";
  std::string profile;  ///< a user profile (docs/profile.md); empty: none
  std::string save_profile;              ///< where the capture from the recording goes
  std::vector<std::string> expressions;  ///< with --capture-expressions: the guided capture
  bool capture_expressions = false;
  int fps = 30;
  bool quiet = false;
};

int run_replay(const ReplayArgs& a) {
  auto report = [](const Error& e) {
    std::fprintf(stderr, "guisectl replay: %s\n", e.message.c_str());
    return exit_code_for(e.code);
  };
  const auto size = config::parse_size(a.size);
  if (!size) {
    return report(make_error(size.error().code,
                             fmt::format("--size {}: {}", a.size, size.error().message)));
  }
  if (a.fps < 1 || a.fps > kMaxFps) {
    return report(make_error(Errc::kInvalidArgument,
                             fmt::format("--fps {}: the frame rate must be a whole number from 1 "
                                         "to {}, e.g. --fps 30", a.fps, kMaxFps)));
  }
  auto framing = render::parse_framing(a.framing);
  if (!framing) {
    return report(make_error(framing.error().code,
                             fmt::format("--framing {}: {}", a.framing, framing.error().message)));
  }
  // The config's rule for the key first: a device or a fifo is not an image file.
  {
    config::Config probe;
    if (auto v = config::set_value(probe, "render.background", a.background); !v) {
      return report(make_error(v.error().code, fmt::format("--background: {}", v.error().message)));
    }
  }
  auto background = render::parse_background(a.background);
  if (!background) {
    return report(make_error(background.error().code,
                             fmt::format("--background: {}", background.error().message)));
  }
  // The profile before the avatar: a broken one is refused before any model loads.
  std::optional<pipeline::UserProfile> profile;
  if (!a.profile.empty()) {
    auto p = pipeline::load_profile(a.profile);
    if (!p) {
      return report(make_error(p.error().code,
                               fmt::format("--profile: {}", p.error().message)));
    }
    profile = std::move(*p);
  }
  pipeline::Settings settings;
  settings.background_override = std::move(*background);
  settings.output = {size->width, size->height, a.fps, PixelFormat::kI420};
  settings.framing = *framing;
  settings.avatar = a.avatar;
  settings.avatar_dir = avatar::default_avatar_dir();
  auto pipe = pipeline::Pipeline::create(settings);
  if (!pipe) return report(pipe.error());
  if (profile) (*pipe)->use_profile(std::move(*profile));
  // A profile from the recording, as `guisectl calibrate` makes one from the camera: the
  // neutral face (from its first calm seconds), or the guided capture from its first frame.
  if (!a.save_profile.empty()) {
    if (auto r = pipeline::check_profile_target(a.save_profile); !r) {
      return report(make_error(r.error().code, fmt::format("--save-profile: {}", r.error().message)));
    }
    if (a.capture_expressions) {
      if (auto r = (*pipe)->start_expression_capture(a.expressions); !r) return report(r.error());
    } else {
      (*pipe)->recalibrate(true);
    }
  } else if (a.capture_expressions) {
    return report(make_error(Errc::kInvalidArgument,
                             "--capture-expressions needs --save-profile FILE: where the "
                             "captured profile goes"));
  }
  std::optional<pipeline::UserProfile> made;
  std::string capture_failure;
  auto source = io::open_source("replay:" + a.input, {});
  if (!source) return report(source.error());
  auto sink = io::open_y4m_sink(io::Spec{"y4m", a.out, {}}, settings.output);
  if (!sink) return report(sink.error());

  std::uint64_t n = 0;
  const bool progress = !a.quiet && isatty(STDERR_FILENO);
  for (;;) {
    auto frame = (*source)->read(std::chrono::milliseconds(60'000));
    if (!frame) {
      if (frame.error().code == Errc::kEndOfStream) break;
      if (frame.error().code == Errc::kCorrupt) {
        spdlog::warn("{}", frame.error().message);
        continue;
      }
      return report(frame.error());
    }
    auto out = (*pipe)->process(*frame);
    if (!out) return report(out.error());
    for (const pipeline::CaptureEvent& e : (*pipe)->take_capture_events()) {
      if (e.kind == pipeline::CaptureEvent::Kind::kFailed) capture_failure = e.message;
      const bool told = e.kind == pipeline::CaptureEvent::Kind::kAccepted ||
                        e.kind == pipeline::CaptureEvent::Kind::kRefused;
      if (told && !a.quiet) {
        std::fprintf(stderr, "%sguisectl replay: frame %llu: %s %s: %s\n", progress ? "\r" : "",
                     static_cast<unsigned long long>(n), e.step.c_str(), to_string(e.kind),
                     e.message.c_str());
      }
    }
    if (auto p = (*pipe)->take_captured_profile(); p && !made) made = std::move(p);
    if (auto w = (*sink)->write(*out); !w) return report(w.error());
    ++n;
    if (progress && n % 30 == 0) {
      std::fprintf(stderr, "\rguisectl replay: %llu frames", static_cast<unsigned long long>(n));
    }
  }
  // Publishes OUT (a file is written to a temporary one in its folder until complete).
  if (auto c = (*sink)->close(); !c) return report(c.error());
  sink->reset();
  if (!a.quiet) {
    std::fprintf(stderr, "%sguisectl replay: %llu frames -> %s\n", progress ? "\r" : "",
                 static_cast<unsigned long long>(n), a.out.c_str());
  }
  if (!a.save_profile.empty()) {
    if (!made) {
      return report(make_error(
          Errc::kCorrupt,
          capture_failure.empty()
              ? fmt::format("--save-profile {}: the recording ended before the capture "
                            "completed; nothing was saved", a.save_profile)
              : fmt::format("--save-profile {}: {}", a.save_profile, capture_failure)));
    }
    if (auto r = pipeline::save_profile(*made, a.save_profile); !r) return report(r.error());
    if (!a.quiet) {
      std::fprintf(stderr, "guisectl replay: profile (neutral%s) -> %s\n",
                   [&] {
                     std::string x;
                     for (const auto& e : made->expressions) x += ", " + e.name;
                     return x;
                   }().c_str(),
                   a.save_profile.c_str());
    }
  }
  return 0;
}

void add_replay(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<ReplayArgs>();
  auto* cmd = app.add_subcommand("replay", std::string(offline_help("replay")));
  cmd->add_option("input", args->input, "video file, y4m file or image folder")->required();
  cmd->add_option("-a,--avatar", args->avatar, "built-in avatar name, package folder or image")
      ->capture_default_str();
  cmd->add_option("-o,--out", args->out,
                  "output .y4m file, a fifo, a device such as /dev/null, or - for standard "
                  "output")
      ->required();
  cmd->add_option("--size", args->size,
                  "output WIDTHxHEIGHT, even, width 16..7680, height 16..4320")
      ->capture_default_str();
  cmd->add_option("--framing", args->framing, "portrait | letterbox | keep")->capture_default_str();
  cmd->add_option("--background", args->background,
                  "auto (the avatar's own: photos blur, built-ins keep) | keep | blur | #rrggbb | an image "
                  "path: behind the person")
      ->capture_default_str();
  cmd->add_option("--fps", args->fps, "frame rate written in the y4m header, 1..240")
      ->capture_default_str();
  cmd->add_option("--profile", args->profile,
                  "a user profile (such as ~/.local/share/guise/profile.json): its neutral face "
                  "from the first frame on instead of one captured from the recording");
  cmd->add_option("--save-profile", args->save_profile,
                  "capture a profile from the recording and save it here: its neutral face "
                  "(from the first calm seconds) or, with --capture-expressions, the guided "
                  "capture from its first frame");
  auto* x = cmd->add_option("--capture-expressions", args->expressions,
                            "with --save-profile: the guided capture of the neutral face and "
                            "each NAME (default: the avatar's keyframes), timed on the "
                            "recording's frames as on a camera's")
                ->expected(0, 16)
                ->type_name("[NAME...]");
  (void)x;
  cmd->add_flag("-q,--quiet", args->quiet, "no progress output");
  cmd->callback([args, cmd, &exit_code] {
    args->capture_expressions = cmd->count("--capture-expressions") > 0;
    exit_code = run_replay(*args);
  });
}

}  // namespace

GUISE_COMMAND(add_replay);

}  // namespace guise::cli
