#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.hpp"
#include "io/fd.hpp"

namespace guise::ipc {

/// \brief A reply: the result, or the daemon's error code and message.
struct Reply {
  bool ok = false;
  nlohmann::json result;
  std::string error_code;
  std::string error_message;
};

/// \brief A blocking client of the control socket (guisectl, tests).
class Client {
 public:
  /// \brief Connects and reads the greeting. kNotFound/kIo when no daemon listens there.
  static Result<Client> connect(const std::filesystem::path& socket_path,
                                std::chrono::milliseconds timeout = std::chrono::seconds(5));

  /// \brief Receives the data of the `progress` events of a request (docs/ipc.md).
  using ProgressFn = std::function<void(const nlohmann::json& data)>;

  /// \brief Sends one request and waits for its reply (events arriving meanwhile are kept).
  /// The request's own `progress` events go to \p on_progress (if set), not to
  /// next_event(); each one also restarts the \p timeout: a slow command that reports
  /// progress is waited for, a daemon that says nothing is not.
  Result<Reply> call(const std::string& cmd, const std::vector<std::string>& args = {},
                     std::chrono::milliseconds timeout = std::chrono::seconds(10),
                     const ProgressFn& on_progress = nullptr);
  /// \brief Sends raw bytes (tests of malformed input).
  Result<void> send_raw(std::string_view bytes);
  /// \brief The next line from the daemon (a reply or an event), parsed.
  Result<nlohmann::json> read_json(std::chrono::milliseconds timeout);
  /// \brief The next event (after `subscribe`).
  Result<nlohmann::json> next_event(std::chrono::milliseconds timeout);

  const nlohmann::json& greeting() const { return greeting_; }

 private:
  Result<std::string> read_line(std::chrono::milliseconds timeout);
  io::UniqueFd fd_;
  std::string buffer_;
  nlohmann::json greeting_;
  std::vector<nlohmann::json> events_;
  std::int64_t next_id_ = 1;
};

}  // namespace guise::ipc
