#pragma once

#include <functional>
#include <string>

#include "runtime/engine.hpp"
#include "ipc/server.hpp"

namespace guise::runtime {

/// \brief Maps protocol commands (lib/ipc/protocol.cpp's table) onto the engine: one
/// handler per command the server does not answer itself, in a table of its own that
/// check_control_table() holds against the protocol's (an error when they differ).
/// \p reload re-reads the config file and applies it; it returns the file used.
///
/// Quick commands are answered on the server's thread. Slow ones are answered later, so
/// that thread keeps serving every client: `avatar.import` on a thread of its own (one
/// import at a time, progress events to the client); `avatar.use`, `set`, `preview` and
/// `reload` in arrival order on another. Destroying the last copy of the handler waits for
/// the running jobs: destroy it before \p engine.
Result<ipc::AsyncHandler> make_control_handler(Engine& engine, std::filesystem::path avatar_dir,
                                               std::function<Result<std::string>()> reload);

/// \brief Whether the daemon's handlers cover exactly the protocol's commands that the
/// server does not answer itself (`subscribe`, `commands`), each once.
Result<void> check_control_table();

/// \brief True for an avatar name that stays inside the avatar folder: letters, digits,
/// '.', '_' and '-', not starting with '.'; so "../../etc/passwd" is refused.
bool is_safe_avatar_name(const std::string& name);

}  // namespace guise::runtime
