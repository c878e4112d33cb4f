#include "config/value.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <optional>
#include <system_error>

namespace guise::config {
namespace {

const std::string kSizeRule = "an even width from " + std::to_string(kMinOutputSize) + " to " +
                              std::to_string(kMaxOutputWidth) + " and an even height from " +
                              std::to_string(kMinOutputSize) + " to " +
                              std::to_string(kMaxOutputHeight) +
                              " (YUYV and I420 store colour for pixel pairs), e.g. 1280x720";

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string quoted(std::string_view s) { return "'" + std::string(s) + "'"; }

/// The problem with the text around a number, if any: empty, or spaces at either end.
std::optional<std::string> framing_issue(std::string_view text, std::string_view example) {
  if (text.empty()) return "is empty: write a number, e.g. " + std::string(example);
  if (is_space(text.front()) || is_space(text.back())) {
    return quoted(text) + " is not a number: it has spaces around it; write the number alone, "
                          "e.g. " + std::string(example);
  }
  return std::nullopt;
}

}  // namespace

Result<double> parse_number(std::string_view text) {
  if (auto issue = framing_issue(text, "0.5")) return make_error(Errc::kInvalidArgument, *issue);
  double v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v, std::chars_format::general);
  // Overflow shows as result_out_of_range, or (with some libraries) as an infinity from
  // digits: both are the same mistake, told apart from a literal nan or inf.
  const bool literal = text.find_first_of("nNiI") != std::string_view::npos;
  if (ptr == end && (ec == std::errc::result_out_of_range ||
                     (ec == std::errc() && !std::isfinite(v) && !literal))) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is outside the range of a number (about -1.8e308 to "
                                     "1.8e308, and no closer to 0 than 2.2e-308)");
  }
  if (ec != std::errc() || ptr != end) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is not a number: write a decimal number such as 0.5, "
                                     "-2 or 1e-3 (no '+', no hex, no units)");
  }
  if (!std::isfinite(v)) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is not a finite number: nan and inf are not values; write "
                                     "a decimal number such as 0.5");
  }
  return v;
}

Result<std::int64_t> parse_integer(std::string_view text) {
  if (auto issue = framing_issue(text, "30")) return make_error(Errc::kInvalidArgument, *issue);
  const std::string_view digits = text.front() == '-' ? text.substr(1) : text;
  if (!all_digits(digits)) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is not a whole number: write decimal digits only, e.g. 30");
  }
  std::int64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v, 10);
  if (ec == std::errc::result_out_of_range) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is too large: whole numbers go from -9223372036854775808 "
                                     "to 9223372036854775807");
  }
  if (ec != std::errc() || ptr != end) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is not a whole number: write decimal digits only, e.g. 30");
  }
  return v;
}

Result<void> check_output_size(int width, int height) {
  auto check = [](std::string_view what, int v, int max) -> std::optional<std::string> {
    if (v < kMinOutputSize || v > max) {
      return std::string(what) + " " + std::to_string(v) + " is out of range";
    }
    if (v % 2 != 0) return std::string(what) + " " + std::to_string(v) + " is odd";
    return std::nullopt;
  };
  auto issue = check("width", width, kMaxOutputWidth);
  if (!issue) issue = check("height", height, kMaxOutputHeight);
  if (issue) return make_error(Errc::kInvalidArgument, *issue + ": write " + kSizeRule);
  return {};
}

Result<Size> parse_size(std::string_view text) {
  const auto x = text.find('x');
  const std::string_view w = x == std::string_view::npos ? text : text.substr(0, x);
  const std::string_view h = x == std::string_view::npos ? std::string_view() : text.substr(x + 1);
  if (!all_digits(w) || !all_digits(h)) {
    return make_error(Errc::kInvalidArgument,
                      quoted(text) + " is not a size: write WIDTHxHEIGHT, " + kSizeRule);
  }
  // All digits: the only way parse_integer() fails is a number too large for 64 bits.
  auto too_large = [&](std::string_view what, std::string_view digits) {
    return make_error(Errc::kInvalidArgument, std::string(what) + " " + std::string(digits) +
                                                  " is out of range: write " + kSizeRule);
  };
  const auto wi = parse_integer(w);
  if (!wi || *wi > kMaxOutputWidth) return too_large("width", w);
  const auto hi = parse_integer(h);
  if (!hi || *hi > kMaxOutputHeight) return too_large("height", h);
  const Size size{static_cast<int>(*wi), static_cast<int>(*hi)};
  if (auto ok = check_output_size(size.width, size.height); !ok) return ok.error();
  return size;
}

std::string file_type_text(unsigned mode) {
  if (S_ISREG(mode)) return "a regular file";
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISFIFO(mode)) return "a fifo";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

}  // namespace guise::config
