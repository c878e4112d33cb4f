#include "pipeline/profile.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/expressions.hpp"

namespace guise::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kFixHint =
    "; fix the file (docs/profile.md), or remove it with `guisectl calibrate --reset` and "
    "calibrate again";
struct Ctx {
  std::string origin;
  Error fail(const std::string& path, const std::string& what) const {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: {}: {}{}", origin, path.empty() ? "/" : path, what, kFixHint));
  }
};

Result<track::Shape3D> shape_at(const Ctx& c, const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != static_cast<std::size_t>(kNumPoints)) {
    return c.fail(path, fmt::format("expected {} [x, y, z] points (model millimetres)", kNumPoints));
  }
  track::Shape3D s;
  for (int i = 0; i < kNumPoints; ++i) {
    const json& p = v[i];
    bool ok = p.is_array() && p.size() == 3;
    for (std::size_t k = 0; ok && k < 3; ++k) {
      ok = p[k].is_number() && std::isfinite(p[k].get<double>()) && std::abs(p[k].get<double>()) < 1e4;
      if (ok) s(i, static_cast<int>(k)) = static_cast<float>(p[k].get<double>());
    }
    if (!ok) return c.fail(fmt::format("{}/{}", path, i), "expected [x, y, z], finite numbers of millimetres");
  }
  return s;
}

Result<std::string> date_at(const Ctx& c, const json& j, const std::string& path) {
  if (!j.contains("captured")) return std::string();
  if (!j["captured"].is_string()) return c.fail(path + "/captured", "expected a date string like \"2026-12-18T16:54:05Z\"");
  return j["captured"].get<std::string>();
}

json shape_json(const track::Shape3D& s) {
  json a = json::array();
  for (int i = 0; i < kNumPoints; ++i) {
    json p = json::array();
    // Millimetres to a micrometre: exact enough, and the text stays short.
    for (int k = 0; k < 3; ++k) p.push_back(std::round(s(i, k) * 1000.0) / 1000.0);
    a.push_back(p);
  }
  return a;
}

Error io_error(const fs::path& path, const std::string& what) {
  return make_error(Errc::kIo, fmt::format("{}: {}: {}", path.string(), what, std::strerror(errno)));
}

// Refuses a path that exists and is not a regular file (lstat: a link is refused too).
Result<bool> check_regular(const fs::path& path, const char* doing) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return false;
    return io_error(path, std::string("cannot ") + doing + " the profile");
  }
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISDIR(st.st_mode)   ? "a folder"
                       : S_ISLNK(st.st_mode) ? "a symbolic link"
                       : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                                                                    : "not a regular file";
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: is {}, not a profile file; guise will not {} it: move it "
                                  "away or name another file",
                                  path.string(), kind, doing));
  }
  return true;
}

}  // namespace

fs::path default_profile_path() {
  if (const char* x = std::getenv("XDG_DATA_HOME"); x && *x) return fs::path(x) / "guise/profile.json";
  const char* home = std::getenv("HOME");
  return fs::path(home ? home : "/") / ".local/share/guise/profile.json";
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

Result<UserProfile> parse_profile(const std::string& text, const std::string& origin) {
  const Ctx c{origin};
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    return make_error(Errc::kInvalidArgument, fmt::format("{}: not valid JSON: {}{}", origin, e.what(), kFixHint));
  }
  if (!j.is_object()) return c.fail("", "expected a JSON object");
  if (!j.contains("version")) return c.fail("/version", fmt::format("missing (expected {})", UserProfile::kVersion));
  if (!j["version"].is_number_integer() || j["version"].get<long long>() != UserProfile::kVersion) {
    return c.fail("/version", fmt::format("unsupported version {} (this guise reads version {})",
                                          j["version"].dump(), UserProfile::kVersion));
  }
  UserProfile p;
  if (!j.contains("neutral") || !j["neutral"].is_object()) {
    return c.fail("/neutral", "missing: expected {\"shape\": [...], \"eye_openness\": [r, l], \"gaze\": [...]}");
  }
  const json& n = j["neutral"];
  if (!n.contains("shape")) return c.fail("/neutral/shape", "missing");
  auto shape = shape_at(c, n["shape"], "/neutral/shape");
  if (!shape) return shape.error();
  p.neutral = *shape;
  if (n.contains("eye_openness")) {
    const json& o = n["eye_openness"];
    if (!o.is_array() || o.size() != 2) return c.fail("/neutral/eye_openness", "expected [right, left]");
    for (std::size_t e = 0; e < 2; ++e) {
      if (!o[e].is_number() || !(o[e].get<double>() > 0.0 && o[e].get<double>() <= 2.0)) {
        return c.fail(fmt::format("/neutral/eye_openness/{}", e), "expected a number in (0, 2]");
      }
      p.eye_openness[e] = static_cast<float>(o[e].get<double>());
    }
  }
  if (n.contains("gaze")) {
    const json& g = n["gaze"];
    if (!g.is_array() || g.size() != 2) return c.fail("/neutral/gaze", "expected [[x, y], [x, y]] (right eye, left eye)");
    for (std::size_t e = 0; e < 2; ++e) {
      const json& v = g[e];
      const bool ok = v.is_array() && v.size() == 2 && v[0].is_number() && v[1].is_number() &&
                      std::abs(v[0].get<double>()) <= 2.0 && std::abs(v[1].get<double>()) <= 2.0;
      if (!ok) return c.fail(fmt::format("/neutral/gaze/{}", e), "expected [x, y], each within [-2, 2]");
      p.gaze[e] = {static_cast<float>(v[0].get<double>()), static_cast<float>(v[1].get<double>())};
    }
  }
  auto when = date_at(c, j, "");
  if (!when) return when.error();
  p.captured = *when;
  if (j.contains("expressions")) {
    const json& x = j["expressions"];
    if (!x.is_object()) return c.fail("/expressions", "expected {\"NAME\": {\"shape\": [...]}, ...}");
    for (const auto& [name, v] : x.items()) {
      const std::string path = "/expressions/" + name;
      if (!valid_keyframe_name(name)) {
        return c.fail(path, fmt::format("an expression name is {}", kKeyframeNameRule));
      }
      if (!v.is_object() || !v.contains("shape")) return c.fail(path, "expected {\"shape\": [68 [x, y, z] points]}");
      auto s = shape_at(c, v["shape"], path + "/shape");
      if (!s) return s.error();
      auto d = date_at(c, v, path);
      if (!d) return d.error();
      p.expressions.push_back({name, *s, *d});
    }
  }
  return p;
}

std::string serialize_profile(const UserProfile& p) {
  json j;  // nlohmann's object keeps its keys sorted: the same profile, the same bytes
  j["version"] = UserProfile::kVersion;
  j["captured"] = p.captured;
  json n;
  n["shape"] = shape_json(p.neutral);
  n["eye_openness"] = {std::round(p.eye_openness[0] * 1e4) / 1e4, std::round(p.eye_openness[1] * 1e4) / 1e4};
  n["gaze"] = json::array();
  for (const auto& g : p.gaze) n["gaze"].push_back({std::round(g[0] * 1e4) / 1e4, std::round(g[1] * 1e4) / 1e4});
  j["neutral"] = n;
  json x = json::object();
  for (const auto& e : p.expressions) x[e.name] = {{"shape", shape_json(e.shape)}, {"captured", e.captured}};
  j["expressions"] = x;
  return j.dump(1) + "\n";
}

Result<UserProfile> load_profile(const fs::path& path) {
  auto regular = check_regular(path, "read");
  if (!regular) return regular.error();
  if (!*regular) return make_error(Errc::kNotFound, fmt::format("{}: no such profile file", path.string()));
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  if (!f) return io_error(path, "cannot read the profile");
  return parse_profile(ss.str(), path.string());
}

Result<void> save_profile(const UserProfile& profile, const fs::path& path) {
  auto regular = check_regular(path, "replace");
  if (!regular) return regular.error();
  std::error_code ec;
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  fs::create_directories(dir, ec);
  if (ec) {
    return make_error(Errc::kIo, fmt::format("{}: cannot create the folder: {}", dir.string(), ec.message()));
  }
  // A new file of our own (O_EXCL), so the rename replaces only the profile.
  const fs::path tmp = dir / fmt::format(".{}.{}.tmp", path.filename().string(), ::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return io_error(tmp, "cannot create the new profile");
  const std::string text = serialize_profile(profile);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  const bool written = done == text.size() && ::fsync(fd) == 0;
  const int saved_errno = errno;
  ::close(fd);
  if (!written) {
    ::unlink(tmp.c_str());
    errno = saved_errno;
    return io_error(tmp, "cannot write the new profile");
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const Error e = io_error(path, "cannot replace the profile");
    ::unlink(tmp.c_str());
    return e;
  }
  return {};
}

Result<void> check_profile_target(const fs::path& path) {
  auto regular = check_regular(path, "replace");
  if (!regular) return regular.error();
  return {};
}

Result<void> remove_profile(const fs::path& path) {
  auto regular = check_regular(path, "remove");
  if (!regular) return regular.error();
  if (*regular && ::unlink(path.c_str()) != 0) return io_error(path, "cannot remove the profile");
  return {};
}

}  // namespace guise::pipeline
