// guisectl's daemon commands: each sends one request over the control socket.
// Exit codes: 0 ok, 1 the daemon answered with an error, 2 usage, 3 cannot connect.
#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>
#include <memory>

#include <fmt/format.h>

#include "command.hpp"
#include "ipc/client.hpp"
#include "ipc/server.hpp"

namespace guise::cli {
namespace {

constexpr int kExitDaemonError = 1;
constexpr int kExitUsage = 2;
constexpr int kExitCannotConnect = 3;

struct CommonArgs {
  std::string socket;
  bool json = false;
};

std::filesystem::path socket_path(const CommonArgs& c) {
  return c.socket.empty() ? ipc::default_socket_path() : std::filesystem::path(c.socket);
}

void print_human(const std::string& cmd, const nlohmann::json& r) {
  if (cmd == "status") {
    std::printf("avatar:     %s\n", r.value("avatar", "?").c_str());
    std::printf("camera:     %s%s\n", r.value("camera", "?").c_str(), r.value("paused", false) ? " (paused)" : "");
    std::printf("tracking:   %s\n", r.value("tracking", "?").c_str());
    std::printf("renderer:   %s\n", r.value("renderer", "?").c_str());
    if (r.contains("profile") && r["profile"].is_object()) {
      const auto& p = r["profile"];
      const std::string state = p.value("state", "?");
      std::string line = state;
      if (state == "in use") {
        line += fmt::format(" ({}, captured {}, {} expression{})", p.value("path", ""),
                            p.value("captured", "?"), p.value("expressions", 0),
                            p.value("expressions", 0) == 1 ? "" : "s");
      } else if (p.contains("problem")) {
        line += ": " + p.value("problem", "");
      } else if (p.contains("path")) {
        line += " (" + p.value("path", "") + ")";
      }
      std::printf("profile:    %s\n", line.c_str());
    }
    std::printf("output:     %.2f fps (configured %d), %llu frames, %llu repeated, %llu late\n",
                r.value("output_fps", 0.0), r.value("configured_fps", 0),
                static_cast<unsigned long long>(r.value("frames_out", 0ULL)),
                static_cast<unsigned long long>(r.value("repeated", 0ULL)),
                static_cast<unsigned long long>(r.value("late_ticks", 0ULL)));
    std::printf("input:      %llu frames, %llu dropped\n",
                static_cast<unsigned long long>(r.value("frames_in", 0ULL)),
                static_cast<unsigned long long>(r.value("dropped_in", 0ULL)));
    if (r.contains("outputs") && r["outputs"].is_array()) {
      for (const auto& o : r["outputs"]) {
        std::string line = fmt::format("sink:       {}: {}", o.value("sink", "?"),
                                       o.value("state", "?"));
        if (o.contains("consumers")) {
          const int n = o.value("consumers", 0);
          line += fmt::format(", {} consumer{}", n, n == 1 ? "" : "s");
        }
        if (o.contains("format")) line += ", " + o.value("format", "");
        line += fmt::format(", {:.1f} fps", o.value("fps", 0.0));
        if (o.contains("dropped")) line += fmt::format(", {} dropped", o.value("dropped", 0ULL));
        std::printf("%s\n", line.c_str());
      }
    }
    std::printf("latency:    %.1f ms\n", r.value("latency_ms", 0.0));
    std::printf("uptime:     %.0f s\n", r.value("uptime_s", 0.0));
    return;
  }
  if (cmd == "avatar.list") {
    const std::string current = r.value("current", "");
    for (const auto& n : r["builtin"]) {
      const std::string s = n.get<std::string>();
      std::printf("%s %s (built in)\n", s == current ? "*" : " ", s.c_str());
    }
    for (const auto& n : r["user"]) {
      const std::string s = n.get<std::string>();
      std::printf("%s %s\n", s == current ? "*" : " ", s.c_str());
    }
    return;
  }
  if (cmd == "get") {
    std::printf("%s\n", r.value("value", "").c_str());
    return;
  }
  if (cmd == "reload") {
    std::printf("reloaded %s\n", r.value("config", "").c_str());
  }
  if (cmd == "calibrate") {
    if (r.contains("saved")) {
      std::string names = "neutral";
      for (const auto& n : r.value("expressions", nlohmann::json::array())) names += ", " + n.get<std::string>();
      std::printf("profile saved: %s (%s)\n", r.value("profile", "").c_str(), names.c_str());
    } else if (r.contains("hint")) {
      std::printf("%s\n", r.value("hint", "").c_str());
    }
  }
}

/// How long a request may go without an answer or a progress event.
constexpr std::chrono::seconds kReplyTimeout{10};
/// An import annotates a photo in one go: a huge one takes tens of seconds between two
/// progress events.
constexpr std::chrono::minutes kImportTimeout{10};

/// The guided capture sends a prompt or a countdown each second while the camera delivers;
/// a camera that stalls sends nothing for a while.
constexpr std::chrono::seconds kCaptureTimeout{60};

using ProgressFn = std::function<void(const nlohmann::json&)>;

// Progress of a slow command (an import's stages) goes to stderr, so --json output stays
// one reply.
void print_progress(const nlohmann::json& p) {
  const std::string message = p.value("message", p.value("stage", ""));
  if (!message.empty()) std::fprintf(stderr, "guisectl: %s ...\n", message.c_str());
}

// The guided capture's prompts: a line when a step starts, then its countdown, the hold
// and what became of it.
void print_capture(const nlohmann::json& p) {
  const std::string stage = p.value("stage", ""), step = p.value("step", "");
  const int left = p.value("seconds_left", 0);
  if (stage == "prepare") {
    static std::string shown;  // the step and attempt whose prompt is on screen
    const std::string key = fmt::format("{}/{}", p.value("index", 0), p.value("attempt", 1));
    if (key != shown) {
      shown = key;
      std::fprintf(stderr, "[%d/%d] %s: %s%s\n", p.value("index", 0) + 1, p.value("steps", 0),
                   step.c_str(), p.value("message", "").c_str(),
                   p.value("attempt", 1) > 1 ? fmt::format(" (try {})", p.value("attempt", 1)).c_str() : "");
    }
    std::fprintf(stderr, "  in %d...\n", left);
  } else if (stage == "hold") {
    std::fprintf(stderr, "  hold it: %d s\n", left);
  } else if (stage == "accepted") {
    std::fprintf(stderr, "  ok: %s (%s)\n", step.c_str(), p.value("message", "").c_str());
  } else if (stage == "refused") {
    std::fprintf(stderr, "  refused: %s; once more\n", p.value("message", "").c_str());
  }
}

int run_request(const CommonArgs& c, const std::string& cmd, const std::vector<std::string>& args,
                std::chrono::milliseconds timeout = kReplyTimeout,
                const ProgressFn& progress = print_progress) {
  const auto path = socket_path(c);
  auto client = ipc::Client::connect(path);
  if (!client) {
    std::fprintf(stderr,
                 "guisectl: %s\nguisectl: is guised running? start it with `systemctl --user start "
                 "guised` (or run guised), or pass --socket PATH\n",
                 client.error().message.c_str());
    return kExitCannotConnect;
  }
  auto reply = client->call(cmd, args, timeout, progress);
  if (!reply) {
    std::fprintf(stderr, "guisectl: %s\n", reply.error().message.c_str());
    return kExitCannotConnect;
  }
  if (!reply->ok) {
    if (c.json) {
      std::cout << nlohmann::json{{"ok", false}, {"error", {{"code", reply->error_code}, {"message", reply->error_message}}}}.dump() << '\n';
    }
    std::fprintf(stderr, "guisectl: %s: %s\n", reply->error_code.c_str(), reply->error_message.c_str());
    return kExitDaemonError;
  }
  if (c.json) {
    std::cout << reply->result.dump(2) << '\n';
  } else {
    print_human(cmd, reply->result);
  }
  return 0;
}

int run_subscribe(const CommonArgs& c, long count) {
  auto client = ipc::Client::connect(socket_path(c));
  if (!client) {
    std::fprintf(stderr, "guisectl: %s\n", client.error().message.c_str());
    return kExitCannotConnect;
  }
  auto reply = client->call("subscribe");
  if (!reply || !reply->ok) {
    std::fprintf(stderr, "guisectl: subscribe failed\n");
    return kExitDaemonError;
  }
  std::fprintf(stderr, "guisectl: subscribed to %s\n", socket_path(c).c_str());
  for (long n = 0; count <= 0 || n < count; ++n) {
    auto e = client->next_event(std::chrono::hours(24 * 365));
    if (!e) {
      std::fprintf(stderr, "guisectl: %s\n", e.error().message.c_str());
      return e.error().code == Errc::kDeviceLost ? 0 : kExitCannotConnect;
    }
    if (c.json) {
      std::cout << e->dump() << std::endl;
    } else {
      std::cout << e->value("event", "?") << ' ' << (*e)["data"].dump() << std::endl;
    }
  }
  return 0;
}

void add_common(CLI::App* cmd, CommonArgs& c) {
  cmd->add_option("--socket", c.socket, "control socket (default $XDG_RUNTIME_DIR/guise/control.sock)");
  cmd->add_flag("--json", c.json, "print the daemon's reply as JSON");
}

/// A subcommand that sends \p request with the positional arguments named in \p positional.
void simple(CLI::App& parent, int& exit_code, const std::string& name, const std::string& help,
            const std::string& request, std::vector<std::string> positional) {
  auto* cmd = parent.add_subcommand(name, help);
  auto common = std::make_shared<CommonArgs>();
  auto values = std::make_shared<std::vector<std::string>>(positional.size());
  add_common(cmd, *common);
  for (std::size_t i = 0; i < positional.size(); ++i) {
    cmd->add_option(positional[i], (*values)[i], positional[i])->required();
  }
  cmd->callback([=, &exit_code] { exit_code = run_request(*common, request, *values); });
}

void add_control(CLI::App& app, int& exit_code) {
  simple(app, exit_code, "status", "show the daemon's state: rates, tracking, latency, counters", "status", {});
  simple(app, exit_code, "pause", "hold the neutral avatar (no camera pixels are used)", "pause", {});
  simple(app, exit_code, "resume", "follow the camera again", "resume", {});
  simple(app, exit_code, "reload", "re-read the config file", "reload", {});
  simple(app, exit_code, "get", "read a live setting (alpha, background, log_level, mouth, pose_damping, smoothing, smoothing_beta, texture_weight)", "get", {"KEY"});
  simple(app, exit_code, "set", "change a live setting", "set", {"KEY", "VALUE"});
  simple(app, exit_code, "preview", "show or hide the preview window: on | off", "preview", {"STATE"});

  auto* av = app.add_subcommand("avatar", "list, switch, import and remove avatars");
  av->require_subcommand(1);
  simple(*av, exit_code, "list", "list built-in and user avatars (* marks the current one)", "avatar.list", {});
  simple(*av, exit_code, "use", "switch to an avatar between two frames", "avatar.use", {"NAME"});
  simple(*av, exit_code, "remove", "delete a user avatar", "avatar.remove", {"NAME"});
  {
    auto* cmd = av->add_subcommand("import", "import an image as a user avatar");
    auto common = std::make_shared<CommonArgs>();
    auto path = std::make_shared<std::string>();
    auto name = std::make_shared<std::string>();
    add_common(cmd, *common);
    cmd->add_option("PATH", *path, "image or avatar package folder")->required();
    cmd->add_option("--name", *name, "name of the new avatar (default: the file name)");
    cmd->callback([=, &exit_code] {
      std::vector<std::string> args{std::filesystem::absolute(*path).string()};
      if (!name->empty()) args.push_back(*name);
      exit_code = run_request(*common, "avatar.import", args, kImportTimeout);
    });
  }
  {
    auto* cmd = app.add_subcommand(
        "calibrate", "capture your neutral face again (look at the camera, relaxed) and save it "
                     "in your profile, used from the first frame on at every start");
    auto common = std::make_shared<CommonArgs>();
    auto expressions = std::make_shared<std::vector<std::string>>();
    auto reset = std::make_shared<bool>(false);
    add_common(cmd, *common);
    cmd->add_flag("--reset", *reset,
                  "remove your profile ($XDG_DATA_HOME/guise/profile.json): the neutral face is "
                  "captured afresh at each start");
    auto* x = cmd->add_option("--expressions", *expressions,
                              "guided capture: your neutral face, then each expression NAME "
                              "(default: the avatar's keyframes, e.g. joy surprise anger), "
                              "about 3.5 s each with a prompt and a countdown; Ctrl-C stops "
                              "and keeps the old profile")
                  ->expected(0, 16)
                  ->type_name("[NAME...]");
    x->excludes(cmd->get_option("--reset"));
    cmd->callback([=, &exit_code] {
      if (cmd->count("--expressions") > 0) {
        std::vector<std::string> args{"--expressions"};
        args.insert(args.end(), expressions->begin(), expressions->end());
        exit_code = run_request(*common, "calibrate", args, kCaptureTimeout, print_capture);
        return;
      }
      if (*reset) {
        exit_code = run_request(*common, "calibrate", {"--reset"});
        return;
      }
      exit_code = run_request(*common, "calibrate", {});
    });
  }
  {
    auto* cmd = app.add_subcommand("subscribe", "print the daemon's events as they happen");
    auto common = std::make_shared<CommonArgs>();
    auto count = std::make_shared<long>(0);
    add_common(cmd, *common);
    cmd->add_option("-n,--count", *count, "stop after N events (0: until the daemon stops)");
    cmd->callback([=, &exit_code] { exit_code = run_subscribe(*common, *count); });
  }
}

}  // namespace

GUISE_COMMAND(add_control);

}  // namespace guise::cli
