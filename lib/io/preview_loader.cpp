// open_preview_sink(): loads the preview module (lib/preview) the first time a preview is
// asked for, so that guised links no GLFW and no desktop GL; a headless guised never loads it.
#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "io/devices.hpp"
#include "preview/preview_sink.hpp"

namespace guise::io {

namespace {

constexpr const char* kModule = "guise-preview.so";

/// Where the module may be, in order: GUISE_PREVIEW_MODULE (a test's choice);
/// PREFIX/lib/guise/modules beside this program's PREFIX/bin (the build tree has the same
/// layout, BUILD/daemon/guised and BUILD/lib/guise/modules; the Debian package puts a tree
/// configured for /usr/local under /usr); the configured prefix's (GUISE_PREVIEW_MODULE_DIR).
std::vector<std::string> module_candidates() {
  std::vector<std::string> paths;
  if (const char* env = std::getenv("GUISE_PREVIEW_MODULE"); env && *env) paths.emplace_back(env);
  char self[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n > 0) {
    std::string dir(self, static_cast<std::size_t>(n));
    dir.erase(dir.rfind('/'));               // PREFIX/bin
    if (auto up = dir.rfind('/'); up != std::string::npos) {
      paths.push_back(dir.substr(0, up) + "/lib/guise/modules/" + kModule);
    }
  }
  paths.push_back(std::string(GUISE_PREVIEW_MODULE_DIR) + "/" + kModule);
  return paths;
}

struct Loaded {
  PreviewOpenFn open = nullptr;
  std::string error;  ///< why it could not be loaded
};

/// Loaded once and never unloaded: the sinks it makes run its code until the process ends.
const Loaded& module() {
  static const Loaded loaded = [] {
    Loaded l;
    std::string tried;
    for (const std::string& path : module_candidates()) {
      if (access(path.c_str(), R_OK) != 0) {
        tried += (tried.empty() ? "" : ", ") + path;
        continue;
      }
      void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        l.error = fmt::format("cannot load the preview module {}: {}", path, dlerror());
        return l;
      }
      l.open = reinterpret_cast<PreviewOpenFn>(dlsym(handle, kPreviewEntry));
      if (!l.open) l.error = fmt::format("{} has no {}(): {}", path, kPreviewEntry, dlerror());
      return l;
    }
    l.error = fmt::format("the preview module {} is not installed (looked in {}); reinstall "
                          "guise, or build the guise_preview target",
                          kModule, tried);
    return l;
  }();
  return loaded;
}

}  // namespace

Result<std::unique_ptr<Sink>> open_preview_sink(const Spec&, const OutputFormat& format) {
  const Loaded& m = module();
  if (!m.open) return make_error(Errc::kUnsupported, m.error);
  int code = 0;
  char error[512] = {};
  Sink* sink = m.open(&format, &code, error, sizeof error);
  if (!sink) return make_error(static_cast<Errc>(code), error);
  return std::unique_ptr<Sink>(sink);
}

}  // namespace guise::io
