#pragma once

#include <string_view>

#include <spdlog/spdlog.h>

namespace guise {

/// \brief Sets up logging to stderr: plain "level: message" lines on a terminal, and
/// sd-daemon priority prefixes ("<3>message") when stderr is connected to journald
/// (JOURNAL_STREAM is set), so journalctl shows the right levels.
/// \p level is one of trace, debug, info, warn, error, critical, off.
void setup_logging(std::string_view level = "info");

}  // namespace guise
