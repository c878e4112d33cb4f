#pragma once

#include <filesystem>
#include <string_view>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::avatar {

/// \brief Resolves an avatar reference: a built-in name, or a name in \p user_dir.
///
/// Errors say which names exist. Never changes anything on disk.
Result<Avatar> load_avatar(std::string_view ref, const std::filesystem::path& user_dir);

/// \brief The default user avatar folder: $XDG_DATA_HOME/guise/avatars
/// (~/.local/share/guise/avatars).
std::filesystem::path default_avatar_dir();

}  // namespace guise::avatar
