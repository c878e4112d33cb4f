// guisectl: the command-line client of guised and the offline tools (track, replay, ...).
// Each subcommand lives in its own file in this folder and registers itself. The same main()
// makes guisectl (GUISE_CONTROL_CLIENT: the control commands) and guisectl-offline (the
// offline tools, offline.hpp).
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "command.hpp"
#include "core/log.hpp"
#ifndef GUISE_CONTROL_CLIENT
#include "core/opencv_threads.hpp"
#endif

namespace guise::cli {

namespace {
std::vector<RegisterFn>& registry() {
  static std::vector<RegisterFn> fns;
  return fns;
}
}  // namespace

bool register_command(RegisterFn fn) {
  registry().push_back(fn);
  return true;
}
const std::vector<RegisterFn>& registered_commands() { return registry(); }

}  // namespace guise::cli

int main(int argc, char** argv) {
#ifdef GUISE_CONTROL_CLIENT
  // replay, track, annotate: their own program (offline.hpp), with the same arguments.
  if (const int rc = guise::cli::run_offline_if_asked(argc, argv); rc >= 0) return rc;
#else
  guise::use_opencv_threads_from_environment();
#endif
  CLI::App app{"guisectl - control the guise virtual camera and run its offline tools"};
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|critical|off")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  app.set_version_flag("--version", std::string("guisectl ") + GUISE_VERSION);
  int exit_code = 0;
  for (auto fn : guise::cli::registered_commands()) fn(app, exit_code);
  app.parse_complete_callback([&] { guise::setup_logging(log_level); });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "guisectl: error: %s\n", e.what());
    return 70;
  }
  return exit_code;
}
