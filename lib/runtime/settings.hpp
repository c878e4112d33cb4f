#pragma once

#include <string>
#include <vector>

#include "config/config.hpp"
#include "core/result.hpp"
#include "pipeline/pipeline.hpp"

namespace guise::runtime {

/// \brief The pipeline's settings for a validated config: output format, framing, the
/// background (decoded here: an image file is read once), avatar, renderer, transfer and
/// tracking. An error names the config key.
Result<pipeline::Settings> pipeline_settings(const config::Config& c);

/// \brief The keys that take effect only at a restart and differ between \p a and \p b, in
/// the config's order (a reload names them in one warning).
std::vector<std::string> changed_restart_keys(const config::Config& a, const config::Config& b);

/// \brief The live config after a reload: each live key that the file changed (its value
/// differs between \p before, the file as loaded last time, and \p after) takes the file's
/// value; every other key keeps its value in \p live (what `set`, `avatar use` or a
/// command-line option chose). avatar.name and render.background are left to the caller,
/// which must load or decode them first (they can fail).
config::Config merge_reload(const config::Config& live, const config::Config& before,
                            const config::Config& after);

/// \brief The settings `guisectl get` and `set` change while guised runs (docs/ipc.md),
/// in the order `guisectl get` lists them.
const std::vector<std::string>& live_setting_keys();
/// \brief A live setting's value as `get` shows it; kNotFound for a key that is not live,
/// naming the live ones.
Result<std::string> get_live_setting(const config::Config& c, const std::string& key);

}  // namespace guise::runtime
