#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "core/result.hpp"

namespace guise::runtime {

/// \brief Checked before anything starts, so that an unwritable `--stats` fails at once
/// rather than after a whole session: a folder is refused; a device or fifo (/dev/stdout)
/// must be writable; otherwise PATH.partial must be creatable in its folder.
Result<void> check_stats_path(const std::string& path);

/// \brief Writes \p stats as JSON: a regular file as PATH.partial renamed onto PATH (never
/// half-written), a device or fifo in place (never replaced by a rename).
Result<void> write_stats(const std::string& path, const nlohmann::json& stats);

}  // namespace guise::runtime
