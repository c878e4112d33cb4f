// guised: the guise daemon. Options, config, the engine from lib/, signals, sd_notify.
#include <pthread.h>
#include <signal.h>
#include <systemd/sd-daemon.h>

#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "avatar/load.hpp"
#include "config/config.hpp"
#include "config/value.hpp"
#include "core/log.hpp"
#include "core/opencv_threads.hpp"
#include "ipc/activation.hpp"
#include "ipc/server.hpp"
#include "runtime/control.hpp"
#include "runtime/endpoints.hpp"
#include "runtime/engine.hpp"
#include "runtime/stats_file.hpp"

namespace {

using guise::Errc;
using guise::Error;
namespace config = guise::config;

int fail(const Error& e) {
  spdlog::error("{}", e.message);
  return guise::exit_code_for(e.code);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"guised - the guise anonymising virtual camera daemon.\n"
               "Reads the camera, tracks the face, animates the avatar and writes it to a "
               "v4l2loopback device and a PipeWire camera node (or a y4m file). Camera "
               "pixels never reach the output."};
  std::optional<std::string> config_path, avatar, size, format, log_level, stats_path, socket,
      profile;
  std::optional<int> fps;
  std::string source;
  std::vector<std::string> sinks;
  std::string frames_text = "0";
  app.add_option("-c,--config", config_path, "config file (default: ~/.config/guise/guise.toml, "
                                             "then /etc/xdg/guise/guise.toml)");
  app.add_option("-s,--source", source, "v4l2:/dev/videoN | v4l2:CARD | libcamera:ID | "
                                        "replay:PATH[?loop=1&realtime=1]");
  app.add_option("-o,--sink", sinks, "v4l2:/dev/videoN | v4l2:guise | y4m:PATH | pipewire | "
                                     "pipewire:NAME | preview | auto (repeatable)");
  app.add_option("-a,--avatar", avatar, "built-in avatar name, avatar package folder or image");
  app.add_option("-n,--frames", frames_text, "stop cleanly after N output frames (0: run until "
                                             "stopped)")
      ->type_name("N");
  app.add_option("--size", size, "output size WxH, even, width 16..7680, height 16..4320, e.g. "
                                 "1280x720");
  app.add_option("--fps", fps, "output frame rate")->check(CLI::Range(1, 120));
  app.add_option("--format", format, "output pixel format: yuyv | i420");
  app.add_option("--log-level", log_level, "trace | debug | info | warn | error");
  app.add_option("--stats", stats_path, "write counters as JSON to this file at exit");
  app.add_option("--socket", socket, "control socket (default: $XDG_RUNTIME_DIR/guise/control.sock)");
  app.add_option("--profile", profile, "your profile, the neutral face `guisectl calibrate` "
                                       "saves (default: $XDG_DATA_HOME/guise/profile.json; \"\": "
                                       "none)");
  app.set_version_flag("--version", std::string("guised ") + GUISE_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 64;
  }
  guise::use_opencv_threads_from_environment();
  // Logging is on before anything is checked, so that every refusal below is printed; the
  // level asked for applies once it is known to be a level.
  guise::setup_logging("info");
  if (log_level) {
    config::Config probe;
    if (auto v = config::set_value(probe, "daemon.log_level", *log_level); !v) {
      return fail(guise::make_error(Errc::kInvalidArgument,
                                    fmt::format("--log-level {}: use trace, debug, info, warn, "
                                                "error, critical or off", *log_level)));
    }
    spdlog::set_level(spdlog::level::from_str(*log_level));
  }
  std::uint64_t frames = 0;
  if (auto n = guise::config::parse_integer(frames_text); !n || *n < 0) {
    return fail(guise::make_error(
        Errc::kInvalidArgument,
        fmt::format("--frames {}: {}", frames_text,
                    n ? "the count cannot be negative: give 0 (run until stopped) or more"
                      : n.error().message)));
  } else {
    frames = static_cast<std::uint64_t>(*n);
  }
  if (stats_path) {
    if (auto r = guise::runtime::check_stats_path(*stats_path); !r) return fail(r.error());
  }
  if (socket && !socket->empty() && std::filesystem::path(*socket).is_relative()) {
    // Relative to where guised was started, as for any other path on the command line.
    std::error_code ec;
    const auto absolute = std::filesystem::absolute(*socket, ec);
    if (ec) {
      return fail(guise::make_error(Errc::kInvalidArgument,
                                    fmt::format("--socket {}: cannot resolve the relative path "
                                                "({}); give an absolute one", *socket,
                                                ec.message())));
    }
    *socket = absolute.lexically_normal().string();
  }

  // Taken before anything else runs, so the descriptors and LISTEN_* never leak further.
  auto inherited = guise::ipc::take_activation_socket();
  if (!inherited) return fail(inherited.error());

  std::filesystem::path loaded_from;
  std::optional<std::filesystem::path> explicit_config;
  if (config_path) explicit_config = *config_path;
  auto loaded = config::load_config(explicit_config, &loaded_from);
  if (!loaded) return fail(loaded.error());
  config::Config cfg = std::move(*loaded);
  config::Config file_cfg = cfg;  // as the file says: a reload compares the next file with it
  spdlog::info("config: {}", loaded_from.empty() ? "built-in defaults" : loaded_from.string());

  // Command-line overrides, validated like the file.
  if (avatar) cfg.avatar.name = *avatar;
  if (fps) cfg.output.fps = *fps;
  if (log_level) cfg.daemon.log_level = *log_level;
  if (size) {
    auto parsed = config::parse_size(*size);
    if (!parsed) {
      return fail(guise::make_error(parsed.error().code,
                                    fmt::format("--size {}: {}", *size, parsed.error().message)));
    }
    cfg.output.width = parsed->width;
    cfg.output.height = parsed->height;
  }
  if (format) {
    // The config's own table and message: yuyv or i420.
    if (auto r = config::set_value(cfg, "output.format", *format); !r) {
      return fail(guise::make_error(r.error().code, fmt::format("--format: {}", r.error().message)));
    }
  }
  if (auto v = config::validate(cfg); !v) return fail(v.error());
  spdlog::set_level(spdlog::level::from_str(cfg.daemon.log_level));
  if (auto r = guise::runtime::resolve_endpoints(cfg, source, sinks); !r) return fail(r.error());

  // Signals are taken synchronously by this thread; the engine's threads never see them.
  sigset_t signals;
  sigemptyset(&signals);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&signals, s);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  // The control socket first: a second daemon must refuse before touching any device.
  const std::filesystem::path socket_path =
      socket ? std::filesystem::path(*socket)
             : cfg.daemon.socket.empty() ? guise::ipc::default_socket_path()
                                         : std::filesystem::path(cfg.daemon.socket);
  guise::ipc::AsyncHandler handler;  // set once the engine exists
  std::mutex handler_mutex;
  auto serve = [&](const guise::ipc::Request& r, const guise::ipc::Responder& later)
      -> std::optional<guise::Result<nlohmann::json>> {
    std::lock_guard lock(handler_mutex);
    if (!handler) return guise::Result<nlohmann::json>(guise::make_error(Errc::kBusy, "guised is starting"));
    return handler(r, later);
  };
  // A socket systemd passed wins over --socket and [daemon] socket: the socket unit is what
  // clients were pointed at, and binding another path would leave them queued unanswered.
  auto server = *inherited
                    ? guise::ipc::Server::adopt(std::move(**inherited), serve, GUISE_VERSION)
                    : guise::ipc::Server::create(socket_path, serve, GUISE_VERSION);
  if (!server) return fail(server.error());
  if ((*server)->adopted() && (socket || !cfg.daemon.socket.empty()) &&
      socket_path != (*server)->path()) {
    spdlog::warn("control: {} {} is ignored: serving {}, the socket systemd passed "
                 "(LISTEN_FDS), instead; change ListenStream= in guised.socket to move it",
                 socket ? "--socket" : "[daemon] socket =", socket_path.string(),
                 (*server)->path().string());
  }

  // Served from here on, while the engine opens the camera and loads models: a client that
  // connects now (with socket activation, the one guised was started for) gets its greeting
  // and "busy: guised is starting" instead of waiting out its timeout.
  std::thread control([&] { (*server)->run(); });
  auto stop_control = [&] {
    (*server)->stop();
    control.join();
  };
  guise::runtime::Engine::Options options{cfg, source, sinks, frames};
  options.profile = profile ? std::filesystem::path(*profile) : guise::pipeline::default_profile_path();
  auto engine = guise::runtime::Engine::create(std::move(options));
  if (!engine) {
    stop_control();
    return fail(engine.error());
  }

  // Reload, from SIGHUP or the `reload` command: a bad file keeps the running config.
  std::mutex reload_mutex;
  auto reload = [&]() -> guise::Result<std::string> {
    std::lock_guard lock(reload_mutex);
    std::filesystem::path from;
    auto reloaded = config::load_config(explicit_config, &from);
    if (!reloaded) return reloaded.error();
    // What changed in the file changes; what the user set live (and the command line's
    // overrides) stays for everything else.
    (*engine)->apply_reload(file_cfg, *reloaded);
    file_cfg = std::move(*reloaded);
    const std::string where = from.empty() ? "built-in defaults" : from.string();
    spdlog::info("reloaded {}", where);
    (*server)->post_event("config-reloaded", {{"config", where}});
    return where;
  };
  const std::filesystem::path avatar_dir = cfg.avatar.directory.empty()
                                               ? guise::avatar::default_avatar_dir()
                                               : std::filesystem::path(cfg.avatar.directory);
  (*engine)->set_event_sink([&](std::string_view event, const nlohmann::json& data) {
    (*server)->post_event(event, data);
  });
  {
    auto made = guise::runtime::make_control_handler(**engine, avatar_dir, reload);
    if (!made) return fail(made.error());  // the build's command tables disagree
    std::lock_guard lock(handler_mutex);
    handler = std::move(*made);
  }
  spdlog::info("control: {}{}", (*server)->path().empty() ? "(unnamed socket)" : (*server)->path().string(),
               (*server)->adopted() ? " (passed by systemd socket activation)" : "");
  (*engine)->start();

  bool notified_ready = false;
  const timespec tick{0, 100'000'000};
  while (!(*engine)->finished()) {
    siginfo_t info{};
    const int sig = sigtimedwait(&signals, &info, &tick);
    if (!notified_ready && (*engine)->ready()) {
      sd_notifyf(0, "READY=1\nSTATUS=%s", (*engine)->status_line().c_str());
      notified_ready = true;
    }
    if (sig == SIGTERM || sig == SIGINT) {
      spdlog::info("stopping ({})", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      sd_notify(0, "STOPPING=1");
      break;
    }
    if (sig == SIGHUP) {
      sd_notify(0, "RELOADING=1");
      if (auto r = reload(); !r) {
        spdlog::error("reload failed, keeping the running config: {}", r.error().message);
      }
      sd_notify(0, "READY=1");
    }
  }
  (*engine)->request_stop();
  (*engine)->join();
  stop_control();
  {
    std::lock_guard lock(handler_mutex);
    handler = nullptr;
  }
  const auto stats = (*engine)->stats_json();
  spdlog::info("stopped: {}", (*engine)->status_line());
  int rc = 0;
  if (stats_path) {
    if (auto r = guise::runtime::write_stats(*stats_path, stats); !r) rc = fail(r.error());
  }
  // Closes the sinks: a y4m file is published (renamed) here; a lost output fails the run.
  if (auto r = (*engine)->close_sinks(); !r && rc == 0) rc = guise::exit_code_for(r.error().code);
  engine->reset();
  return rc;
}
