#include "avatar/load.hpp"

#include <cstdlib>

#include <fmt/format.h>

namespace guise::avatar {

std::filesystem::path default_avatar_dir() {
  if (const char* x = std::getenv("XDG_DATA_HOME"); x && *x) {
    return std::filesystem::path(x) / "guise/avatars";
  }
  const char* home = std::getenv("HOME");
  return std::filesystem::path(home ? home : "/") / ".local/share/guise/avatars";
}

Result<Avatar> load_avatar(std::string_view ref, const std::filesystem::path& user_dir) {
  for (const auto& name : builtin_avatar_names()) {
    if (ref == name) return make_builtin_avatar(name);
  }
  std::error_code ec;
  const std::filesystem::path as_path(ref);
  if (std::filesystem::exists(as_path, ec) ||
      (!user_dir.empty() && std::filesystem::exists(user_dir / as_path, ec))) {
    return make_error(Errc::kUnsupported,
                      fmt::format("avatar '{}': avatar packages and images are not supported by "
                                  "this version yet; use a built-in avatar: mask, cartoon, robot",
                                  ref));
  }
  return make_error(Errc::kNotFound,
                    fmt::format("avatar '{}' not found: not a built-in avatar (mask, cartoon, "
                                "robot) and not in {}", ref, user_dir.string()));
}

}  // namespace guise::avatar
