// guisectl (the control client): hands the offline commands to guisectl-offline.
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "command.hpp"
#include "offline.hpp"

namespace guise::cli {
namespace {

/// guisectl-offline next to this program (the build tree), else PREFIX/libexec/guise/ beside
/// a PREFIX/bin/guisectl (an install wherever it was moved: the Debian package puts a tree
/// configured for /usr/local under /usr), else the configured one (GUISE_OFFLINE_TOOL,
/// ${libexecdir}/guise/guisectl-offline).
std::string offline_tool() {
  char self[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n > 0) {
    std::string dir(self, static_cast<std::size_t>(n));
    dir.erase(dir.rfind('/') + 1);
    if (std::string here = dir + "guisectl-offline"; access(here.c_str(), X_OK) == 0) return here;
    constexpr std::string_view kBin = "/bin/";
    if (dir.size() >= kBin.size() && dir.compare(dir.size() - kBin.size(), kBin.size(), kBin) == 0) {
      std::string beside = dir.substr(0, dir.size() - kBin.size()) + "/libexec/guise/guisectl-offline";
      if (access(beside.c_str(), X_OK) == 0) return beside;
    }
  }
  return GUISE_OFFLINE_TOOL;
}

/// The subcommand named on the command line: the first argument that is not an option (nor
/// the value of --log-level).
std::string_view subcommand(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "--log-level") {
      ++i;
      continue;
    }
    if (!a.empty() && a[0] != '-') return a;
  }
  return {};
}

/// Lists the offline commands in `guisectl --help`; they are never parsed here.
void add_offline_placeholders(CLI::App& app, int&) {
  for (const auto& c : kOfflineCommands) app.add_subcommand(std::string(c.name), std::string(c.help));
}

}  // namespace

int run_offline_if_asked(int argc, char** argv) {
  const std::string_view cmd = subcommand(argc, argv);
  bool offline = false;
  for (const auto& c : kOfflineCommands) offline = offline || c.name == cmd;
  if (!offline) return -1;
  const std::string tool = offline_tool();
  execv(tool.c_str(), argv);
  std::fprintf(stderr,
               "guisectl: cannot run %s for `guisectl %.*s`: %s; the offline tools (replay, track, "
               "annotate) come with guise: reinstall it, or build the guisectl-offline target\n",
               tool.c_str(), static_cast<int>(cmd.size()), cmd.data(), std::strerror(errno));
  return 69;  // EX_UNAVAILABLE
}

GUISE_COMMAND(add_offline_placeholders);

}  // namespace guise::cli
