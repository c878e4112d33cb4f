#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace guise {

/// \brief Error categories; one place (core/error.cpp) maps them to exit codes.
enum class Errc {
  kInvalidArgument,  ///< bad user input: option, config value, file content
  kNotFound,         ///< a file or device that does not exist
  kBusy,             ///< a device or socket held by someone else
  kUnsupported,      ///< a device or format we cannot use
  kIo,               ///< read/write failed
  kCorrupt,          ///< a file that exists but cannot be decoded
  kEndOfStream,      ///< a finite source has no more frames
  kDeviceLost,       ///< a device disappeared (ENODEV)
  kTimeout,          ///< nothing arrived in time (a stalled camera)
  kInternal,         ///< a bug
};

/// \brief An error value: what went wrong, where, and what to do.
struct Error {
  Errc code = Errc::kInternal;
  std::string message;
};

/// \brief Exit status for a command-line program that failed with \p code.
int exit_code_for(Errc code);
const char* to_string(Errc code);

/// \brief A value or an Error. Errors are values at module and thread boundaries.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT(implicit)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(implicit)

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const { assert(!ok()); return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

/// \brief Result for operations that return nothing on success.
template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : err_(std::move(error)), ok_(false) {}  // NOLINT(implicit)
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { assert(!ok_); return err_; }

 private:
  Error err_;
  bool ok_ = true;
};

inline Error make_error(Errc code, std::string message) { return Error{code, std::move(message)}; }

}  // namespace guise
