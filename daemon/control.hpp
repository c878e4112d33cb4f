#pragma once

#include <functional>
#include <string>

#include "engine.hpp"
#include "ipc/server.hpp"

namespace guise::daemon {

/// \brief Maps protocol commands (lib/ipc/protocol.cpp's table) onto the engine.
/// \p reload re-reads the config file and applies it; it returns the file used.
ipc::Handler make_control_handler(Engine& engine, std::filesystem::path avatar_dir,
                                  std::function<Result<std::string>()> reload);

/// \brief True for an avatar name that stays inside the avatar folder: letters, digits,
/// '.', '_' and '-', not starting with '.'; so "../../etc/passwd" is refused.
bool is_safe_avatar_name(const std::string& name);

}  // namespace guise::daemon
