#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace guise::config {

/// \brief Output sizes guise writes: both even (YUYV and I420 store colour for pixel
/// pairs), at least 16, at most 8K UHD.
inline constexpr int kMinOutputSize = 16;
inline constexpr int kMaxOutputWidth = 7680;
inline constexpr int kMaxOutputHeight = 4320;

/// \brief A width and a height in pixels.
struct Size {
  int width = 0;
  int height = 0;
  bool operator==(const Size&) const = default;
};

/// \brief Parses an output size written `WIDTHxHEIGHT` (`1280x720`): decimal digits only, a
/// lower-case `x`, no spaces or signs, and within the output limits above.
///
/// The one parser of output sizes (guised --size, guisectl replay --size). Errors are
/// kInvalidArgument and say what is allowed, without naming the option: callers prefix it.
Result<Size> parse_size(std::string_view text);

/// \brief Checks an output size against the limits above (what parse_size() enforces).
Result<void> check_output_size(int width, int height);

/// \brief Parses a finite decimal number, strictly: the whole text must be the number, with
/// no leading or trailing space, no '+', no hex; `nan`, `inf` and values that overflow a
/// double (`1e999`) are refused. The one parser of numbers given as text (live settings).
Result<double> parse_number(std::string_view text);

/// \brief Parses a decimal whole number, as strictly as parse_number() (no space, no '+',
/// no octal or hex prefix, no wrap-around on overflow).
Result<std::int64_t> parse_integer(std::string_view text);

/// \brief What kind of file \p mode (st_mode) is, for messages: "a regular file",
/// "a folder", "a fifo", "a character device", "a block device", "a socket".
std::string file_type_text(unsigned mode);

}  // namespace guise::config
