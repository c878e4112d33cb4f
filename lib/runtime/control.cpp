#include "runtime/control.hpp"

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "avatar/avatar.hpp"
#include "avatar/import.hpp"
#include "avatar/package.hpp"

namespace guise::runtime {

namespace fs = std::filesystem;

bool is_safe_avatar_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  });
}

namespace {

Error unsafe_name(const std::string& name) {
  return make_error(Errc::kInvalidArgument,
                    fmt::format("'{}' is not an avatar name (letters, digits, '.', '_', '-'; no "
                                "paths): names cannot leave the avatar folder", name));
}

bool is_builtin(const std::string& name) {
  const auto& b = avatar::builtin_avatar_names();
  return std::find(b.begin(), b.end(), name) != b.end();
}

std::vector<std::string> user_avatars(const fs::path& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_directory() && is_safe_avatar_name(e.path().filename().string())) {
      names.push_back(e.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

/// One thread that runs posted jobs in order. The destructor lets the running job finish
/// and drops the queued ones (their Responders then answer `failed`).
class Worker {
 public:
  explicit Worker(const char* name) : name_(name), thread_([this] { run(); }) {}
  ~Worker() {
    std::unique_lock lock(mutex_);
    stop_ = true;
    jobs_.clear();
    if (running_) spdlog::info("control: waiting for the running {} to finish", name_);
    cv_.notify_all();
    lock.unlock();
    thread_.join();
  }
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  /// \brief Queues \p job unless \p max_waiting jobs already wait or run; false then.
  bool post(std::function<void()> job, std::size_t max_waiting) {
    std::lock_guard lock(mutex_);
    if (stop_ || jobs_.size() + (running_ ? 1 : 0) >= max_waiting) return false;
    jobs_.push_back(std::move(job));
    cv_.notify_all();
    return true;
  }

 private:
  void run() {
    std::unique_lock lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      if (stop_) return;
      std::function<void()> job = std::move(jobs_.front());
      jobs_.pop_front();
      running_ = true;
      lock.unlock();
      job();
      job = nullptr;  // its Responder answers (if it did not) before the next job starts
      lock.lock();
      running_ = false;
    }
  }

  const char* name_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  bool running_ = false;
  bool stop_ = false;
  std::thread thread_;  // last: starts after the members it uses exist
};

/// What the handler's copies share. Slow commands run on the two workers, never on the
/// control socket's thread, which must keep answering every client (`status` at once).
struct ControlState {
  ControlState(Engine& e, fs::path dir, std::function<Result<std::string>()> r)
      : engine(e), avatar_dir(std::move(dir)), reload(std::move(r)) {}
  Engine& engine;
  fs::path avatar_dir;
  std::function<Result<std::string>()> reload;
  // Destroyed first (declared last): their jobs use the members above.
  Worker commands{"command"};    ///< avatar.use, set, preview, reload: in arrival order
  Worker imports{"avatar import"};  ///< one import at a time (a photo can take seconds)
};

constexpr std::size_t kMaxWaitingCommands = 16;

/// Runs \p fn on \p worker and answers through \p later; kBusy when the worker is full.
std::optional<Result<nlohmann::json>> later_on(Worker& worker, std::size_t max_waiting,
                                               const ipc::Responder& later,
                                               std::function<Result<nlohmann::json>()> fn,
                                               const char* busy_message) {
  if (!worker.post([later, fn = std::move(fn)] { later.reply(fn()); }, max_waiting)) {
    return Result<nlohmann::json>(make_error(Errc::kBusy, busy_message));
  }
  return std::nullopt;
}

}  // namespace

namespace {

using Reply = std::optional<Result<nlohmann::json>>;

/// What a command's handler gets: the request, its responder for a later answer, and the
/// state the handler's copies share.
struct Call {
  const ipc::Request& r;
  const ipc::Responder& later;
  ControlState* s;
  const std::vector<std::string>& a;
  /// Runs \p fn on the command worker (arrival order) and answers later.
  Reply slow(std::function<Result<nlohmann::json>()> fn) const {
    return later_on(s->commands, kMaxWaitingCommands, later, std::move(fn),
                    "too many commands waiting (avatar use, set, preview, reload); try again");
  }
};

Reply pause_or_resume(const Call& c) {
  c.s->engine.set_paused(c.r.cmd == "pause");
  return nlohmann::json{{"paused", c.s->engine.paused()}};
}

Reply avatar_list(const Call& c) {
  return nlohmann::json{{"builtin", avatar::builtin_avatar_names()},
                        {"user", user_avatars(c.s->avatar_dir)},
                        {"current", c.s->engine.status_json()["avatar"]},
                        {"directory", c.s->avatar_dir.string()}};
}

Reply avatar_use(const Call& c) {
  if (!is_safe_avatar_name(c.a[0])) return unsafe_name(c.a[0]);
  return c.slow([s = c.s, name = c.a[0]]() -> Result<nlohmann::json> {
    if (auto u = s->engine.use_avatar(name); !u) return u.error();  // loads a package
    return nlohmann::json{{"avatar", name}};
  });
}

Reply avatar_remove(const Call& c) {
  const std::string& name = c.a[0];
  if (!is_safe_avatar_name(name)) return unsafe_name(name);
  if (is_builtin(name)) {
    return make_error(Errc::kInvalidArgument, fmt::format("'{}' is built in and cannot be removed", name));
  }
  if (c.s->engine.status_json()["avatar"] == name) {
    return make_error(Errc::kBusy, fmt::format("'{}' is in use; switch to another avatar first", name));
  }
  const fs::path p = c.s->avatar_dir / name;
  std::error_code ec;
  if (!fs::is_directory(p, ec)) {
    return make_error(Errc::kNotFound,
                      fmt::format("no user avatar '{}' in {}", name, c.s->avatar_dir.string()));
  }
  // Rename first, then delete: the avatar disappears atomically even if deletion fails.
  const fs::path trash = c.s->avatar_dir / fmt::format(".removing-{}", name);
  fs::rename(p, trash, ec);
  if (ec) return make_error(Errc::kIo, fmt::format("{}: {}", p.string(), ec.message()));
  fs::remove_all(trash, ec);
  return nlohmann::json{{"removed", name}};
}

// Annotating a photo takes seconds (a huge one, tens): it runs on its own thread with the
// engine's aligner (loaded once at start), and the client hears its progress. What is
// wrong with the request itself is answered at once. A failure changes nothing on disk; a
// client that leaves does not cancel it.
Reply avatar_import(const Call& c) {
  const fs::path image(c.a[0]);
  avatar::ImportOptions opts;
  opts.name = c.a.size() > 1 ? c.a[1] : image.stem().string();
  if (!is_safe_avatar_name(opts.name)) return unsafe_name(opts.name);
  if (is_builtin(opts.name)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("'{}' is a built-in avatar's name; choose another with --name", opts.name));
  }
  std::error_code ec;
  if (!fs::exists(image, ec)) {
    return make_error(Errc::kNotFound,
                      fmt::format("{}: no such file{}; give the path of a PNG, JPEG or PPM "
                                  "photo", image.string(),
                                  image.is_relative() ? " (a relative path is taken from "
                                                        "guised's folder)" : ""));
  }
  auto job = [s = c.s, image, opts, later = c.later]() -> Result<nlohmann::json> {
    later.progress({{"stage", "annotating"},
                    {"message", fmt::format("finding and annotating the face in {}", image.string())}});
    auto imported = avatar::import_avatar(image, opts, s->engine.aligner());
    if (!imported) return imported.error();
    later.progress({{"stage", "saving"},
                    {"message", fmt::format("saving the avatar '{}' in {}", opts.name,
                                            s->avatar_dir.string())}});
    auto saved = avatar::save_package(*imported, s->avatar_dir, opts.name);
    if (!saved) return saved.error();
    return nlohmann::json{{"imported", opts.name}, {"package", saved->string()}};
  };
  return later_on(c.s->imports, 1, c.later, std::move(job),
                  "another avatar import is running; guised imports one photo at a time: "
                  "try again when it has finished");
}

Reply calibrate(const Call& c) {
  if (!c.a.empty() && c.a[0] == "--expressions") {
    // Answered when the capture ends; progress events carry each prompt meanwhile.
    const ipc::Responder later = c.later;
    Engine::CaptureClient client{[later](const nlohmann::json& d) { later.progress(d); },
                                 [later](const Result<nlohmann::json>& r) { later.reply(r); },
                                 [later] { return later.client_gone(); }};
    std::vector<std::string> names(c.a.begin() + 1, c.a.end());
    if (auto r = c.s->engine.capture_expressions(std::move(names), std::move(client)); !r) {
      return r.error();
    }
    return std::nullopt;
  }
  if (!c.a.empty() && c.a[0] == "--reset") {
    if (auto r = c.s->engine.reset_profile(); !r) return r.error();
    return nlohmann::json{{"reset", true},
                          {"hint", "the profile is removed; the neutral face is captured afresh "
                                   "from the next calm frames (guisectl calibrate saves a new one)"}};
  }
  if (!c.a.empty()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("calibrate: unknown argument '{}'; usage: calibrate [--reset | "
                                  "--expressions [NAME...]]",
                                  c.a[0]));
  }
  c.s->engine.recalibrate();
  return nlohmann::json{{"calibrating", true},
                        {"hint", "look at the camera with a relaxed, neutral face for 3 seconds"}};
}

Reply get(const Call& c) {
  auto v = c.s->engine.get_setting(c.a[0]);
  if (!v) return v.error();
  return nlohmann::json{{"key", c.a[0]}, {"value", *v}};
}

Reply set(const Call& c) {  // `set background` decodes an image
  return c.slow([s = c.s, key = c.a[0], value = c.a[1]]() -> Result<nlohmann::json> {
    if (auto r = s->engine.set_setting(key, value); !r) return r.error();
    return nlohmann::json{{"key", key}, {"value", value}};
  });
}

Reply preview(const Call& c) {
  if (c.a[0] != "on" && c.a[0] != "off") {
    return make_error(Errc::kInvalidArgument, "preview takes on or off");
  }
  return c.slow([s = c.s, state = c.a[0]]() -> Result<nlohmann::json> {  // opens a window
    if (auto p = s->engine.set_preview(state == "on"); !p) return p.error();
    return nlohmann::json{{"preview", state}};
  });
}

Reply reload(const Call& c) {  // may load an avatar and decode a background image
  return c.slow([s = c.s]() -> Result<nlohmann::json> {
    auto from = s->reload();
    if (!from) return from.error();
    return nlohmann::json{{"config", *from}};
  });
}

/// The daemon's half of the command table: one handler per command of
/// ipc::command_table() that the server does not answer itself, sorted by name.
struct Handler {
  std::string_view name;
  Reply (*fn)(const Call&);
};
constexpr Handler kHandlers[] = {
    {"avatar.import", avatar_import},
    {"avatar.list", avatar_list},
    {"avatar.remove", avatar_remove},
    {"avatar.use", avatar_use},
    {"calibrate", calibrate},
    {"get", get},
    {"pause", pause_or_resume},
    {"ping", [](const Call&) -> Reply { return nlohmann::json{{"pong", true}}; }},
    {"preview", preview},
    {"reload", reload},
    {"resume", pause_or_resume},
    {"set", set},
    {"status", [](const Call& c) -> Reply { return c.s->engine.status_json(); }},
};

const Handler* find_handler(std::string_view name) {
  const auto* end = std::end(kHandlers);
  const auto* it = std::lower_bound(std::begin(kHandlers), end, name,
                                    [](const Handler& h, std::string_view n) { return h.name < n; });
  return it != end && it->name == name ? it : nullptr;
}

}  // namespace

Result<void> check_control_table() {
  for (std::size_t i = 1; i < std::size(kHandlers); ++i) {
    if (!(kHandlers[i - 1].name < kHandlers[i].name)) {
      return make_error(Errc::kInternal, fmt::format("control: handler table not sorted at '{}'",
                                                     kHandlers[i].name));
    }
  }
  for (const auto& spec : ipc::command_table()) {
    const bool handled = find_handler(spec.name) != nullptr;
    if (handled == spec.server) {
      return make_error(Errc::kInternal,
                        fmt::format("control: command '{}' {}", spec.name,
                                    spec.server ? "is the server's and has a daemon handler too"
                                                : "has no handler in the daemon"));
    }
  }
  for (const auto& h : kHandlers) {
    if (ipc::find_command(h.name) == nullptr) {
      return make_error(Errc::kInternal,
                        fmt::format("control: handler '{}' is not in the protocol's table", h.name));
    }
  }
  return {};
}

Result<ipc::AsyncHandler> make_control_handler(Engine& engine, fs::path avatar_dir,
                                               std::function<Result<std::string>()> reload) {
  if (auto ok = check_control_table(); !ok) return ok.error();
  auto state = std::make_shared<ControlState>(engine, std::move(avatar_dir), std::move(reload));
  return ipc::AsyncHandler([state](const ipc::Request& r, const ipc::Responder& later) -> Reply {
    // Jobs must not own the state: it joins their threads.
    const Call call{r, later, state.get(), r.args};
    if (const Handler* h = find_handler(r.cmd)) return h->fn(call);
    return make_error(Errc::kInternal, fmt::format("command {} has no handler", r.cmd));
  });
}

}  // namespace guise::runtime
