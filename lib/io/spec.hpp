#pragma once

#include <map>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace guise::io {

/// \brief A parsed `KIND:TARGET?key=value&...` source or sink specification.
///
/// Sources: `v4l2:/dev/videoN`, `v4l2:CARD-NAME`, `libcamera:ID`, `replay:PATH`.
/// Sinks: `v4l2:/dev/videoN`, `y4m:PATH`, `pipewire`, `pipewire:NAME`, `preview`.
struct Spec {
  std::string kind;
  std::string target;
  std::map<std::string, std::string> options;

  /// \return the option as a bool ("1", "true", "yes", "on"); \p fallback if absent.
  Result<bool> flag(std::string_view key, bool fallback) const;
  /// \return the option as an integer; \p fallback if absent.
  Result<long> integer(std::string_view key, long fallback) const;
  std::string str() const;
};

/// \brief Parses \p text; \p what is "source" or "sink" for messages.
Result<Spec> parse_spec(std::string_view text, std::string_view what);

}  // namespace guise::io
