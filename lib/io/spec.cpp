#include "io/spec.hpp"

#include <charconv>

#include <fmt/format.h>

namespace guise::io {

Result<Spec> parse_spec(std::string_view text, std::string_view what) {
  Spec spec;
  const auto colon = text.find(':');
  spec.kind = std::string(text.substr(0, colon));
  if (spec.kind.empty()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{} spec '{}' has no kind; write KIND:TARGET, e.g. "
                                  "v4l2:/dev/video0 or replay:clip.mp4", what, text));
  }
  if (colon == std::string_view::npos) return spec;
  std::string_view rest = text.substr(colon + 1);
  const auto q = rest.find('?');
  spec.target = std::string(rest.substr(0, q));
  if (q != std::string_view::npos) {
    std::string_view opts = rest.substr(q + 1);
    while (!opts.empty()) {
      const auto amp = opts.find('&');
      std::string_view kv = opts.substr(0, amp);
      const auto eq = kv.find('=');
      if (eq == 0 || kv.empty()) {
        return make_error(Errc::kInvalidArgument,
                          fmt::format("{} spec '{}': empty option name; write ?key=value&key=value",
                                      what, text));
      }
      spec.options[std::string(kv.substr(0, eq))] =
          eq == std::string_view::npos ? "1" : std::string(kv.substr(eq + 1));
      if (amp == std::string_view::npos) break;
      opts = opts.substr(amp + 1);
    }
  }
  return spec;
}

Result<bool> Spec::flag(std::string_view key, bool fallback) const {
  auto it = options.find(std::string(key));
  if (it == options.end()) return fallback;
  const std::string& v = it->second;
  if (v == "1" || v == "true" || v == "yes" || v == "on") return true;
  if (v == "0" || v == "false" || v == "no" || v == "off") return false;
  return make_error(Errc::kInvalidArgument,
                    fmt::format("'{}': option {}={} is not a boolean; use 1 or 0", str(), key, v));
}

Result<long> Spec::integer(std::string_view key, long fallback) const {
  auto it = options.find(std::string(key));
  if (it == options.end()) return fallback;
  long value = 0;
  const std::string& v = it->second;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), value);
  if (ec != std::errc() || p != v.data() + v.size()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("'{}': option {}={} is not an integer", str(), key, v));
  }
  return value;
}

std::string Spec::str() const {
  std::string s = kind;
  if (!target.empty()) s += ":" + target;
  char sep = '?';
  for (const auto& [k, v] : options) {
    s += sep + k + "=" + v;
    sep = '&';
  }
  return s;
}

}  // namespace guise::io
