#pragma once

#include <vector>

#include <CLI/CLI.hpp>

namespace guise::cli {

/// \brief Adds one subcommand to \p app. Its callback stores the process exit status in
/// \p exit_code: 0 ok, 1 daemon error, 2 usage, 3 cannot connect; other failures use
/// guise::exit_code_for().
using RegisterFn = void (*)(CLI::App& app, int& exit_code);

/// \brief Called from static initialisers (GUISE_COMMAND) in each tools/guisectl/*.cpp.
bool register_command(RegisterFn fn);
const std::vector<RegisterFn>& registered_commands();

/// \brief guisectl only: when the command line names an offline command (offline.hpp), runs
/// guisectl-offline with the same arguments; \return its failure to start (never returns on
/// success), or -1 for any other command.
int run_offline_if_asked(int argc, char** argv);

}  // namespace guise::cli

/// Registers a subcommand defined in this file; one line per command file.
#define GUISE_COMMAND(fn) \
  [[maybe_unused]] static const bool guise_command_registered_##fn = ::guise::cli::register_command(&fn)
