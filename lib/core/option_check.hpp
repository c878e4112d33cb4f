#pragma once
// The checks behind every *Options::validate(): each names the struct, the field, its
// value and the range it must lie in, so a wrong option reads like
//   "tracker options: min_ncc is 1.5; it must be from 0 to 1".
// The comparisons are written so that NaN fails every range.

#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include <fmt/format.h>

#include "core/result.hpp"

namespace guise {

/// \brief Collects the first problem found in an options struct.
///
///   return OptionCheck("detector options")
///       .in_range("min_face_fraction", min_face_fraction, 0.01, 1)
///       .at_least("hog_window_px", hog_window_px, 16)
///       .result();
class OptionCheck {
 public:
  explicit OptionCheck(std::string_view what) : what_(what) {}

  /// \brief \p value lies in [lo, hi].
  template <typename T>
  OptionCheck& in_range(std::string_view name, T value, double lo, double hi) {
    const auto v = static_cast<double>(value);
    if (!(v >= lo && v <= hi)) fail(name, value, fmt::format("it must be from {} to {}", lo, hi));
    return *this;
  }
  /// \brief \p value lies in (lo, hi].
  template <typename T>
  OptionCheck& above_up_to(std::string_view name, T value, double lo, double hi) {
    const auto v = static_cast<double>(value);
    if (!(v > lo && v <= hi)) {
      fail(name, value, fmt::format("it must be greater than {} and at most {}", lo, hi));
    }
    return *this;
  }
  /// \brief \p value >= lo.
  template <typename T>
  OptionCheck& at_least(std::string_view name, T value, double lo) {
    if (!(static_cast<double>(value) >= lo)) fail(name, value, fmt::format("it must be at least {}", lo));
    return *this;
  }
  /// \brief \p value > lo.
  template <typename T>
  OptionCheck& above(std::string_view name, T value, double lo) {
    if (!(static_cast<double>(value) > lo)) fail(name, value, fmt::format("it must be greater than {}", lo));
    return *this;
  }
  /// \brief A condition the value ranges above cannot say; \p problem is the whole text.
  OptionCheck& require(bool ok, std::string_view problem) {
    if (!ok && !error_) error_ = make_error(Errc::kInvalidArgument, fmt::format("{}: {}", what_, problem));
    return *this;
  }
  /// \brief The result of a nested struct's validate(), its message kept as it is.
  OptionCheck& nested(const Result<void>& r) {
    if (!r && !error_) error_ = r.error();
    return *this;
  }

  Result<void> result() const {
    if (error_) return *error_;
    return {};
  }

 private:
  template <typename T>
  void fail(std::string_view name, T value, const std::string& rule) {
    if (error_) return;
    error_ = make_error(Errc::kInvalidArgument, fmt::format("{}: {} is {}; {}", what_, name, value, rule));
  }

  std::string what_;
  std::optional<Error> error_;
};

}  // namespace guise
