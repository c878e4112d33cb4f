#pragma once

#include <cstdint>
#include <optional>
#include <variant>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.hpp"

namespace guise::ipc {

/// \brief Protocol version carried in the greeting; bump on incompatible changes.
inline constexpr int kProtocolVersion = 1;
/// \brief Longest request line accepted (bytes, newline excluded).
inline constexpr std::size_t kMaxRequestBytes = 64 * 1024;

/// \brief The fixed error codes of replies (docs/ipc.md).
enum class Code {
  kBadRequest,     ///< not JSON, not an object, wrong field types
  kUnknownCommand,
  kBadArguments,   ///< wrong number or type of arguments
  kTooLarge,       ///< request over kMaxRequestBytes
  kNotFound,
  kInvalidValue,
  kUnsupported,
  kBusy,
  kFailed,         ///< the daemon tried and failed (I/O, device)
  kPermission,
};

const char* to_string(Code code);
/// \brief The one place internal errors become protocol codes.
Code code_for(Errc errc);

/// \brief A parsed request: `{"id": N, "cmd": "name", "args": [..]}` ("id" and "args" optional).
struct Request {
  std::optional<std::int64_t> id;
  std::string cmd;
  std::vector<std::string> args;
};

/// \brief A protocol-level error with its code.
struct ProtocolError {
  Code code;
  std::string message;
};

/// \brief Parses one request line. Never throws; any input gives a Request or an error.
std::variant<Request, ProtocolError> parse_request(std::string_view line);

/// \brief One entry of the sorted command table: name, argument counts, one-line help,
/// and who answers it: the server itself (`server`: subscribe, commands) or the handler
/// it was given (guised's table of handlers, lib/runtime/control.cpp, which checks it covers
/// every other entry).
struct CommandSpec {
  std::string_view name;
  std::size_t min_args;
  std::size_t max_args;
  std::string_view usage;
  std::string_view help;
  bool server = false;
};

/// \brief Every command, sorted by name (binary-searched by find_command).
const std::vector<CommandSpec>& command_table();
const CommandSpec* find_command(std::string_view name);

/// \brief Checks a parsed request against the table.
std::optional<ProtocolError> check_request(const Request& request);

/// \brief Serialised reply and event lines (each ends with '\n').
std::string greeting_line(std::string_view daemon_version);
std::string result_line(const std::optional<std::int64_t>& id, const nlohmann::json& result);
std::string error_line(const std::optional<std::int64_t>& id, Code code, std::string_view message);
std::string event_line(std::string_view event, const nlohmann::json& data);

}  // namespace guise::ipc
