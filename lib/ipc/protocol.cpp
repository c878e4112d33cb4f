#include "ipc/protocol.hpp"

#include <algorithm>
#include <cstdint>

#include <fmt/format.h>

namespace guise::ipc {

const char* to_string(Code code) {
  switch (code) {
    case Code::kBadRequest: return "bad-request";
    case Code::kUnknownCommand: return "unknown-command";
    case Code::kBadArguments: return "bad-arguments";
    case Code::kTooLarge: return "too-large";
    case Code::kNotFound: return "not-found";
    case Code::kInvalidValue: return "invalid-value";
    case Code::kUnsupported: return "unsupported";
    case Code::kBusy: return "busy";
    case Code::kFailed: return "failed";
    case Code::kPermission: return "permission";
  }
  return "failed";
}

Code code_for(Errc errc) {
  switch (errc) {
    case Errc::kInvalidArgument: return Code::kInvalidValue;
    case Errc::kNotFound: return Code::kNotFound;
    case Errc::kBusy: return Code::kBusy;
    case Errc::kUnsupported: return Code::kUnsupported;
    case Errc::kCorrupt: return Code::kInvalidValue;
    default: return Code::kFailed;
  }
}

std::variant<Request, ProtocolError> parse_request(std::string_view line) {
  if (line.size() > kMaxRequestBytes) {
    return ProtocolError{Code::kTooLarge, fmt::format("request of {} bytes is over the {} byte limit",
                                                      line.size(), kMaxRequestBytes)};
  }
  // parse(..., allow_exceptions=false) gives a discarded value for any malformed input.
  const nlohmann::json j = nlohmann::json::parse(line.begin(), line.end(), nullptr, false);
  if (j.is_discarded()) {
    return ProtocolError{Code::kBadRequest,
                         "not JSON: send one JSON object per line, e.g. {\"id\":1,\"cmd\":\"status\"}"};
  }
  if (!j.is_object()) return ProtocolError{Code::kBadRequest, "a request must be a JSON object"};
  Request r;
  for (const auto& [key, value] : j.items()) {
    if (key == "id") {
      if (!value.is_number_integer()) {
        return ProtocolError{Code::kBadRequest,
                             fmt::format("\"id\" must be an integer from {} to {}", INT64_MIN,
                                         INT64_MAX)};
      }
      // nlohmann keeps integers above INT64_MAX as unsigned: reading them as int64 would
      // echo 2^64-1 as -1, so a client could not match its reply.
      if (value.is_number_unsigned() &&
          value.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) {
        return ProtocolError{Code::kBadRequest,
                             fmt::format("\"id\" {} is too large: ids are integers from {} to {}",
                                         value.get<std::uint64_t>(), INT64_MIN, INT64_MAX)};
      }
      r.id = value.get<std::int64_t>();
    } else if (key == "cmd") {
      if (!value.is_string()) return ProtocolError{Code::kBadRequest, "\"cmd\" must be a string"};
      r.cmd = value.get<std::string>();
    } else if (key == "args") {
      if (!value.is_array()) return ProtocolError{Code::kBadRequest, "\"args\" must be an array of strings"};
      for (const auto& a : value) {
        if (!a.is_string()) return ProtocolError{Code::kBadRequest, "\"args\" must be an array of strings"};
        r.args.push_back(a.get<std::string>());
      }
    } else {
      return ProtocolError{Code::kBadRequest, fmt::format("unknown request field \"{}\"; fields: id, "
                                                          "cmd, args", key)};
    }
  }
  if (r.cmd.empty()) return ProtocolError{Code::kBadRequest, "missing \"cmd\""};
  return r;
}

const std::vector<CommandSpec>& command_table() {
  // Sorted by name; checked by a test.
  static const std::vector<CommandSpec> table = {
      {"avatar.import", 1, 2, "avatar.import PATH [NAME]", "import an image or package as a user avatar"},
      {"avatar.list", 0, 0, "avatar.list", "list built-in and user avatars"},
      {"avatar.remove", 1, 1, "avatar.remove NAME", "delete a user avatar"},
      {"avatar.use", 1, 1, "avatar.use NAME", "switch to an avatar between two frames"},
      {"calibrate", 0, 17, "calibrate [--reset | --expressions [NAME...]]",
       "capture the user's neutral face again and save it in the profile (--reset: remove the "
       "profile; --expressions: the guided capture of the neutral and each expression, "
       "answered when it ends, with progress events meanwhile)"},
      {"commands", 0, 0, "commands", "list the commands", true},
      {"get", 1, 1, "get KEY", "read a live setting"},
      {"pause", 0, 0, "pause", "hold the neutral avatar (the camera is not used)"},
      {"ping", 0, 0, "ping", "check the daemon answers"},
      {"preview", 1, 1, "preview on|off", "show or hide the preview window"},
      {"reload", 0, 0, "reload", "re-read the config file"},
      {"resume", 0, 0, "resume", "follow the camera again"},
      {"set", 2, 2, "set KEY VALUE", "change a live setting"},
      {"status", 0, 0, "status", "rates, tracking state, latency, counters"},
      {"subscribe", 0, 0, "subscribe", "stream events on this connection", true},
  };
  return table;
}

const CommandSpec* find_command(std::string_view name) {
  const auto& t = command_table();
  auto it = std::lower_bound(t.begin(), t.end(), name,
                             [](const CommandSpec& c, std::string_view n) { return c.name < n; });
  return it != t.end() && it->name == name ? &*it : nullptr;
}

std::optional<ProtocolError> check_request(const Request& r) {
  const CommandSpec* c = find_command(r.cmd);
  if (!c) {
    return ProtocolError{Code::kUnknownCommand,
                         fmt::format("unknown command \"{}\"; send \"commands\" for the list", r.cmd)};
  }
  if (r.args.size() < c->min_args || r.args.size() > c->max_args) {
    return ProtocolError{Code::kBadArguments, fmt::format("{} takes {}..{} arguments, got {}; usage: {}",
                                                          c->name, c->min_args, c->max_args,
                                                          r.args.size(), c->usage)};
  }
  return std::nullopt;
}

namespace {
std::string line(const nlohmann::json& j) {
  // Replace invalid UTF-8 (from garbage input echoed in messages) instead of throwing.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}
nlohmann::json id_json(const std::optional<std::int64_t>& id) {
  return id ? nlohmann::json(*id) : nlohmann::json(nullptr);
}
}  // namespace

std::string greeting_line(std::string_view daemon_version) {
  return line({{"guise", std::string(daemon_version)}, {"protocol", kProtocolVersion}});
}

std::string result_line(const std::optional<std::int64_t>& id, const nlohmann::json& result) {
  return line({{"id", id_json(id)}, {"ok", true}, {"result", result}});
}

std::string error_line(const std::optional<std::int64_t>& id, Code code, std::string_view message) {
  return line({{"id", id_json(id)},
               {"ok", false},
               {"error", {{"code", to_string(code)}, {"message", std::string(message)}}}});
}

std::string event_line(std::string_view event, const nlohmann::json& data) {
  return line({{"event", std::string(event)}, {"data", data}});
}

}  // namespace guise::ipc
