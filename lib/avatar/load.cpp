#include "avatar/load.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include <fmt/format.h>

#include "avatar/import.hpp"
#include "avatar/package.hpp"

namespace guise::avatar {
namespace {

namespace fs = std::filesystem;

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".ppm" || ext == ".pgm" ||
         ext == ".bmp";
}

Result<Avatar> load_path(const fs::path& p) {
  std::error_code ec;
  if (fs::is_directory(p, ec)) return load_package(p);
  if (is_image_file(p)) {
    // The photo first: a bad one is refused at once, not after the model has loaded.
    auto bgr = read_photo(p);
    if (!bgr) return bgr.error();
    auto aligner = track::Aligner::load();
    if (!aligner) return aligner.error();
    return import_photo(*bgr, p, {}, **aligner);
  }
  return make_error(Errc::kUnsupported,
                    fmt::format("avatar '{}': not an avatar package folder nor a PNG/JPEG image",
                                p.string()));
}

}  // namespace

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
  // A package name in the user folder first, then a path (package folder or image).
  if (!user_dir.empty() && valid_package_name(ref) && fs::is_directory(user_dir / std::string(ref), ec)) {
    return load_package(user_dir / std::string(ref));
  }
  const fs::path as_path(ref);
  if (fs::exists(as_path, ec)) return load_path(as_path);
  return make_error(Errc::kNotFound,
                    fmt::format("avatar '{}' not found: not a built-in avatar (mask, cartoon, "
                                "robot), not a package in {} and not a file; list them with "
                                "`guisectl avatar list`", ref, user_dir.string()));
}

}  // namespace guise::avatar
