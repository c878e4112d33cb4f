#include "control.hpp"

#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "avatar/avatar.hpp"
#include "avatar/import.hpp"
#include "avatar/package.hpp"
#include "track/aligner.hpp"

namespace guise::daemon {

namespace fs = std::filesystem;

bool is_safe_avatar_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  });
}

namespace {

/// Refused rather than ignored: a client must not believe expressions were recorded.
constexpr std::string_view kNoExpressionCapture =
    "calibrate --expressions is not available yet: this version captures only the neutral "
    "face (run calibrate without it); recording the avatar's keyframe expressions is "
    "planned";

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

}  // namespace

ipc::Handler make_control_handler(Engine& engine, fs::path avatar_dir,
                                  std::function<Result<std::string>()> reload) {
  return [&engine, avatar_dir = std::move(avatar_dir), reload = std::move(reload)](
             const ipc::Request& r) -> Result<nlohmann::json> {
    const auto& a = r.args;
    if (r.cmd == "ping") return nlohmann::json{{"pong", true}};
    if (r.cmd == "status") return engine.status_json();
    if (r.cmd == "pause" || r.cmd == "resume") {
      engine.set_paused(r.cmd == "pause");
      return nlohmann::json{{"paused", engine.paused()}};
    }
    if (r.cmd == "avatar.list") {
      return nlohmann::json{{"builtin", avatar::builtin_avatar_names()},
                            {"user", user_avatars(avatar_dir)},
                            {"current", engine.status_json()["avatar"]},
                            {"directory", avatar_dir.string()}};
    }
    if (r.cmd == "avatar.use") {
      if (!is_safe_avatar_name(a[0])) return unsafe_name(a[0]);
      if (auto u = engine.use_avatar(a[0]); !u) return u.error();
      return nlohmann::json{{"avatar", a[0]}};
    }
    if (r.cmd == "avatar.remove") {
      if (!is_safe_avatar_name(a[0])) return unsafe_name(a[0]);
      if (is_builtin(a[0])) {
        return make_error(Errc::kInvalidArgument, fmt::format("'{}' is built in and cannot be removed", a[0]));
      }
      if (engine.status_json()["avatar"] == a[0]) {
        return make_error(Errc::kBusy, fmt::format("'{}' is in use; switch to another avatar first", a[0]));
      }
      const fs::path p = avatar_dir / a[0];
      std::error_code ec;
      if (!fs::is_directory(p, ec)) {
        return make_error(Errc::kNotFound, fmt::format("no user avatar '{}' in {}", a[0], avatar_dir.string()));
      }
      // Rename first, then delete: the avatar disappears atomically even if deletion fails.
      const fs::path trash = avatar_dir / fmt::format(".removing-{}", a[0]);
      fs::rename(p, trash, ec);
      if (ec) return make_error(Errc::kIo, fmt::format("{}: {}", p.string(), ec.message()));
      fs::remove_all(trash, ec);
      return nlohmann::json{{"removed", a[0]}};
    }
    if (r.cmd == "avatar.import") {
      // Runs on the control thread: the frame path is not disturbed while the photo is
      // annotated (seconds for a large photo), and a failure changes nothing on disk.
      const fs::path image(a[0]);
      avatar::ImportOptions opts;
      opts.name = a.size() > 1 ? a[1] : image.stem().string();
      if (!is_safe_avatar_name(opts.name)) return unsafe_name(opts.name);
      if (is_builtin(opts.name)) {
        return make_error(Errc::kInvalidArgument,
                          fmt::format("'{}' is a built-in avatar's name; choose another with --name", opts.name));
      }
      auto aligner = track::Aligner::load();
      if (!aligner) return aligner.error();
      auto imported = avatar::import_avatar(image, opts, **aligner);
      if (!imported) return imported.error();
      auto saved = avatar::save_package(*imported, avatar_dir, opts.name);
      if (!saved) return saved.error();
      return nlohmann::json{{"imported", opts.name}, {"package", saved->string()}};
    }
    if (r.cmd == "calibrate") {
      if (!a.empty() && a[0] == "--expressions") {
        return make_error(Errc::kUnsupported, std::string(kNoExpressionCapture));
      }
      if (!a.empty()) {
        return make_error(Errc::kInvalidArgument,
                          fmt::format("calibrate: unknown argument '{}'; usage: calibrate", a[0]));
      }
      engine.recalibrate();
      return nlohmann::json{{"calibrating", true},
                            {"hint", "look at the camera with a relaxed, neutral face for 3 seconds"}};
    }
    if (r.cmd == "get") {
      auto v = engine.get_setting(a[0]);
      if (!v) return v.error();
      return nlohmann::json{{"key", a[0]}, {"value", *v}};
    }
    if (r.cmd == "set") {
      if (auto s = engine.set_setting(a[0], a[1]); !s) return s.error();
      return nlohmann::json{{"key", a[0]}, {"value", a[1]}};
    }
    if (r.cmd == "preview") {
      if (a[0] != "on" && a[0] != "off") {
        return make_error(Errc::kInvalidArgument, "preview takes on or off");
      }
      if (auto p = engine.set_preview(a[0] == "on"); !p) return p.error();
      return nlohmann::json{{"preview", a[0]}};
    }
    if (r.cmd == "reload") {
      auto from = reload();
      if (!from) return from.error();
      return nlohmann::json{{"config", *from}};
    }
    return make_error(Errc::kInternal, fmt::format("command {} has no handler", r.cmd));
  };
}

}  // namespace guise::daemon
