#include "config/config.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <system_error>
#include <type_traits>
#include <utility>

// Debian's toml++ is a shared library built with exceptions (only the toml::ex ABI is
// exported), so TOML_EXCEPTIONS=0 cannot be used with it: parse_error is caught right at the
// one call of toml::parse below and nothing else in toml++ that we call throws.
#include <toml++/toml.h>

#include "config/suggest.hpp"
#include "config/value.hpp"

namespace guise::config {
namespace {

/// A problem with one value: the message without position or key; empty = fine.
using Issue = std::optional<std::string>;

constexpr std::size_t kMaxReportedIssues = 10;
/// sockaddr_un::sun_path holds 108 bytes including the terminating NUL.
constexpr std::size_t kMaxSocketPath = 107;

const Config& defaults() {
  static const Config kDefaults;
  return kDefaults;
}

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default: out += c;
    }
  }
  return out + "\"";
}

/// Shortest text that reads back as \p v ("30", "0.001", "1e-05").
std::string number_text(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::to_string(v);
}

std::string join(const std::vector<std::string_view>& words, std::string_view sep) {
  std::string out;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (i > 0) out += sep;
    out += words[i];
  }
  return out;
}

/// "a string \"30\"", "an integer 5": what the user wrote, for "got ..." messages.
std::string describe(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string " + toml_string(*n.value<std::string>());
    case toml::node_type::integer: return "an integer " + std::to_string(*n.value<int64_t>());
    case toml::node_type::floating_point: return "a number " + number_text(*n.value<double>());
    case toml::node_type::boolean: return *n.value<bool>() ? "true" : "false";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

/// What a key's value is, so that set_value() can turn text into the right TOML node.
enum class Kind { kNumber, kInteger, kString, kOther };

/// One key of the schema. assign() checks the TOML type, converts, range-checks and stores;
/// check() range-checks the value already in a Config (for validate()). Both run the same
/// rule, so the file, command-line overrides and live settings are validated alike.
struct Field {
  std::string_view table;
  std::string_view key;
  std::function<Issue(const toml::node&, Config&)> assign;
  std::function<Issue(const Config&)> check;
  Kind kind = Kind::kOther;
  std::vector<std::string_view> choices = {};  ///< an enum key's values (config_choices())

  std::string full_key() const { return std::string(table) + "." + std::string(key); }
};

struct NumberRule {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_exclusive = false;
};

std::string range_text(const NumberRule& r) {
  const bool has_min = std::isfinite(r.min);
  const bool has_max = std::isfinite(r.max);
  if (has_min && has_max && !r.min_exclusive) {
    return "a number from " + number_text(r.min) + " to " + number_text(r.max);
  }
  if (has_min && has_max) {
    return "a number greater than " + number_text(r.min) + " and at most " + number_text(r.max);
  }
  if (has_min) {
    return std::string("a number ") + (r.min_exclusive ? "greater than " : "of at least ") +
           number_text(r.min);
  }
  if (has_max) return "a number of at most " + number_text(r.max);
  return "a number";
}

Issue check_number(double v, const NumberRule& r, std::string_view key, double def) {
  const bool low = r.min_exclusive ? !(v > r.min) : !(v >= r.min);
  if (std::isnan(v) || std::isinf(v) || low || v > r.max) {
    return number_text(v) + " is out of range: expected " + range_text(r) + ", e.g. " +
           std::string(key) + " = " + number_text(def);
  }
  return std::nullopt;
}

/// Hint for a number written in quotes: `"30"` -> "write it without quotes".
std::string unquote_hint(const toml::node& n, std::string_view key, std::string_view example) {
  if (auto s = n.value<std::string>()) {
    double parsed = 0;
    auto [end, ec] = std::from_chars(s->data(), s->data() + s->size(), parsed);
    if (ec == std::errc() && end == s->data() + s->size()) {
      return "write it without quotes: " + std::string(key) + " = " + *s;
    }
  }
  return "write e.g. " + std::string(key) + " = " + std::string(example);
}

/// Accessor of one field for both `Config&` and `const Config&`.
template <typename Section, typename T>
auto member(Section Config::*section, T Section::*field) {
  return [=](auto& c) -> auto& { return (c.*section).*field; };
}

template <typename Ref>
Field number_field(std::string_view table, std::string_view key, Ref ref, NumberRule rule) {
  const double def = ref(defaults());
  Field f{table, key, {}, {}, Kind::kNumber};
  f.check = [=](const Config& c) { return check_number(ref(c), rule, key, def); };
  f.assign = [=](const toml::node& n, Config& c) -> Issue {
    if (!n.is_number()) {
      return "expected " + range_text(rule) + ", got " + describe(n) + "; " +
             unquote_hint(n, key, number_text(def));
    }
    const double v = n.is_integer() ? static_cast<double>(*n.value<int64_t>()) : *n.value<double>();
    if (auto issue = check_number(v, rule, key, def)) return issue;
    ref(c) = v;
    return std::nullopt;
  };
  return f;
}

struct IntRule {
  int64_t min = 0;
  int64_t max = 0;
  bool even = false;
  std::string_view even_reason;
};

Issue check_int(int64_t v, const IntRule& r, std::string_view key, int def) {
  if (v < r.min || v > r.max) {
    return std::to_string(v) + " is out of range: expected a whole number from " +
           std::to_string(r.min) + " to " + std::to_string(r.max) + ", e.g. " + std::string(key) +
           " = " + std::to_string(def);
  }
  if (r.even && v % 2 != 0) {
    return std::to_string(v) + " is odd: " + std::string(r.even_reason) + "; write e.g. " +
           std::string(key) + " = " + std::to_string(v + 1);
  }
  return std::nullopt;
}

template <typename Ref>
Field int_field(std::string_view table, std::string_view key, Ref ref, IntRule rule) {
  const int def = ref(defaults());
  Field f{table, key, {}, {}, Kind::kInteger};
  f.check = [=](const Config& c) { return check_int(ref(c), rule, key, def); };
  f.assign = [=](const toml::node& n, Config& c) -> Issue {
    if (!n.is_integer()) {
      std::string expected = "expected a whole number from " + std::to_string(rule.min) + " to " +
                             std::to_string(rule.max) + ", got " + describe(n) + "; ";
      return expected + unquote_hint(n, key, std::to_string(def));
    }
    const int64_t v = *n.value<int64_t>();
    if (auto issue = check_int(v, rule, key, def)) return issue;
    ref(c) = static_cast<int>(v);
    return std::nullopt;
  };
  return f;
}

/// A string value; \p check says what is wrong with a given string (nullopt = fine).
template <typename Ref>
Field string_field(std::string_view table, std::string_view key, Ref ref,
                   std::function<Issue(const std::string&)> check) {
  const std::string def = ref(defaults());
  Field f{table, key, {}, {}, Kind::kString};
  f.check = [=](const Config& c) { return check ? check(ref(c)) : std::nullopt; };
  f.assign = [=](const toml::node& n, Config& c) -> Issue {
    if (!n.is_string()) {
      return "expected a string, got " + describe(n) + "; put the value in double quotes, e.g. " +
             std::string(key) + " = " + toml_string(def);
    }
    std::string v = *n.value<std::string>();
    if (check) {
      if (auto issue = check(v)) return issue;
    }
    ref(c) = std::move(v);
    return std::nullopt;
  };
  return f;
}

std::function<Issue(const std::string&)> one_of(std::string_view key,
                                                std::vector<std::string_view> choices,
                                                std::string def) {
  return [=](const std::string& v) -> Issue {
    if (std::find(choices.begin(), choices.end(), v) != choices.end()) return std::nullopt;
    std::string msg = toml_string(v) + " is not one of " + join(choices, ", ");
    if (auto near = closest_match(v, choices)) {
      msg += "; did you mean " + toml_string(*near) + "?";
    } else {
      msg += "; write e.g. " + std::string(key) + " = " + toml_string(def);
    }
    return msg;
  };
}

template <typename Ref>
Field enum_field(std::string_view table, std::string_view key, Ref ref,
                 std::vector<std::string_view> choices) {
  const std::string def = ref(defaults());
  Field f = string_field(table, key, ref, one_of(key, choices, def));
  f.choices = std::move(choices);
  return f;
}

// "auto" (the source's or the sink's own choice), then the names of \p formats.
template <std::size_t N>
std::vector<std::string_view> format_names(const PixelFormat (&formats)[N], bool with_auto) {
  std::vector<std::string_view> names;
  if (with_auto) names.emplace_back("auto");
  for (PixelFormat f : formats) names.emplace_back(to_string(f));
  return names;
}

Issue check_sinks(const std::vector<std::string>& sinks) {
  for (std::size_t i = 0; i < sinks.size(); ++i) {
    if (sinks[i].empty()) {
      return "entry " + std::to_string(i + 1) +
             " is empty: each sink is a spec like \"v4l2:/dev/video10\", \"y4m:/tmp/out.y4m\" "
             "or \"preview\"; remove the empty entry";
    }
  }
  return std::nullopt;
}

Field sinks_field() {
  Field f{"output", "sinks", {}, {}};
  f.check = [](const Config& c) { return check_sinks(c.output.sinks); };
  f.assign = [](const toml::node& n, Config& c) -> Issue {
    const auto* array = n.as_array();
    if (array == nullptr) {
      std::string msg = "expected an array of sink specs, got " + describe(n) + "; write e.g. ";
      if (auto s = n.value<std::string>()) return msg + "sinks = [" + toml_string(*s) + "]";
      return msg + "sinks = [\"v4l2:/dev/video10\"]";
    }
    std::vector<std::string> sinks;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const auto s = array->get(i)->value<std::string>();
      if (!array->get(i)->is_string() || !s) {
        return "entry " + std::to_string(i + 1) + " is " + describe(*array->get(i)) +
               "; every sink is a string in double quotes, e.g. sinks = [\"v4l2:/dev/video10\"]";
      }
      sinks.push_back(*s);
    }
    if (auto issue = check_sinks(sinks)) return issue;
    c.output.sinks = std::move(sinks);
    return std::nullopt;
  };
  return f;
}

// An enum key whose values and names are \p table (core/render_modes.hpp).
template <typename Ref, typename E, std::size_t N>
Field mode_field(std::string_view table, std::string_view key, Ref ref, const ModeName<E> (&names)[N]) {
  std::vector<std::string_view> choices;
  for (const auto& m : names) choices.push_back(m.name);
  const std::string def(mode_name(names, ref(defaults())));
  const auto check = one_of(key, choices, def);
  Field f{table, key, {}, {}, Kind::kString, choices};
  f.check = [=](const Config& c) -> Issue {
    const std::string_view name = mode_name(names, ref(c));
    return name.empty() ? Issue("holds no valid value (" + std::to_string(static_cast<int>(ref(c))) +
                                "); use " + join(choices, ", "))
                        : std::nullopt;
  };
  f.assign = [=](const toml::node& n, Config& c) -> Issue {
    if (!n.is_string()) {
      return "expected a string, got " + describe(n) + "; put the value in double quotes, e.g. " +
             std::string(key) + " = " + toml_string(def);
    }
    const std::string v = *n.value<std::string>();
    if (auto issue = check(v)) return issue;
    ref(c) = *find_mode(names, v);  // checked above
    return std::nullopt;
  };
  return f;
}

// A pixel-format key whose values are \p formats, plus "auto" (unset: the device's own
// choice) where \p ref is an optional.
template <typename Ref, std::size_t N>
Field pixel_format_field(std::string_view table, Ref ref, const PixelFormat (&formats)[N]) {
  using Value = std::remove_cvref_t<decltype(ref(std::declval<Config&>()))>;
  constexpr bool kWithAuto = !std::is_same_v<Value, PixelFormat>;
  const std::vector<std::string_view> choices = format_names(formats, kWithAuto);
  const auto name_of = [](const Value& v) -> std::string {
    if constexpr (kWithAuto) {
      return v ? to_string(*v) : "auto";
    } else {
      return to_string(v);
    }
  };
  const std::string def = name_of(ref(defaults()));
  const auto check = one_of("format", choices, def);
  Field f{table, "format", {}, {}, Kind::kString, choices};
  f.check = [=](const Config& c) -> Issue { return check(name_of(ref(c))); };
  f.assign = [=](const toml::node& n, Config& c) -> Issue {
    if (!n.is_string()) {
      return "expected a string, got " + describe(n) +
             "; put the value in double quotes, e.g. format = " + toml_string(def);
    }
    const std::string v = *n.value<std::string>();
    if (auto issue = check(v)) return issue;
    if constexpr (kWithAuto) {
      ref(c) = v == "auto" ? std::nullopt : std::optional(*parse_pixel_format(v));  // checked above
    } else {
      ref(c) = *parse_pixel_format(v);  // checked above
    }
    return std::nullopt;
  };
  return f;
}

bool is_hex_colour(std::string_view s) {
  return s.size() == 7 && s[0] == '#' &&
         std::all_of(s.begin() + 1, s.end(), [](char c) { return std::isxdigit(
                                                              static_cast<unsigned char>(c)); });
}

Issue check_background(const std::string& v) {
  if (v.empty()) {
    return std::string("is empty: write \"auto\" (the avatar's own choice), \"keep\" (the avatar "
                       "image's own background), \"blur\" (it blurred behind the person), a "
                       "colour like \"#00b140\" or the path of an image");
  }
  if (v[0] == '#' && !is_hex_colour(v)) {
    return toml_string(v) + " is not a colour: write six hex digits after '#', e.g. " +
           "background = \"#00b140\"";
  }
  // An image path. A missing file is reported when the image is decoded (a file may appear
  // before guised starts); one that exists must be a regular file: reading a device such
  // as /dev/zero or a fifo would never end.
  struct stat st {};
  if (v != "auto" && v != "keep" && v != "blur" && v[0] != '#' && ::stat(v.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    return toml_string(v) + " is " + file_type_text(st.st_mode) +
           ", not a regular image file: give the path of a PNG or JPEG image, a colour like "
           "\"#00b140\", or \"keep\"";
  }
  return std::nullopt;
}

Issue check_avatar_directory(const std::string& v) {
  // Empty means the default folder; a folder that does not exist yet is created on import.
  struct stat st {};
  if (!v.empty() && ::stat(v.c_str(), &st) == 0 && !S_ISDIR(st.st_mode)) {
    return toml_string(v) + " is " + file_type_text(st.st_mode) +
           ", not a folder: give the folder that holds the avatar packages, or leave it empty "
           "for $XDG_DATA_HOME/guise/avatars";
  }
  return std::nullopt;
}

Issue check_avatar_name(const std::string& v) {
  if (v.empty()) {
    return std::string("is empty: write a built-in avatar's name, an avatar package folder or an "
                       "image path, e.g. name = \"mask\"");
  }
  return std::nullopt;
}

Issue check_socket(const std::string& v) {
  if (v.empty()) return std::nullopt;
  if (v[0] != '/') {
    return toml_string(v) + " is not an absolute path: write e.g. socket = \"/run/user/1000/guise/"
                       "control.sock\", or leave it empty for $XDG_RUNTIME_DIR/guise/control.sock";
  }
  if (v.size() > kMaxSocketPath) {
    return "is " + std::to_string(v.size()) + " bytes long; a Unix socket path holds at most " +
           std::to_string(kMaxSocketPath) + ": choose a shorter path";
  }
  return std::nullopt;
}

const std::vector<Field>& schema() {
  static const std::vector<Field> kFields = [] {
    const IntRule kCaptureSize{16, 7680, false, {}};
    constexpr std::string_view kEven =
        "YUYV and I420 store colour for pixel pairs, so output sizes must be even";
    const IntRule kOutputWidth{kMinOutputSize, kMaxOutputWidth, true, kEven};
    const IntRule kOutputHeight{kMinOutputSize, kMaxOutputHeight, true, kEven};
    // The landmark filter's limits (pipeline::Pipeline checks the same): beyond 1000 Hz the
    // One-Euro filter no longer smooths anything at camera rates.
    const NumberRule kSmoothing{0, 1000, true};
    const NumberRule kSmoothingBeta{0, 1000, false};
    const IntRule kFps{1, 120, false, {}};
    const NumberRule kFpsRange{1, 120, false};
    const NumberRule kUnit{0, 1, false};
    const auto camera = [](auto field) { return member(&Config::camera, field); };
    const auto output = [](auto field) { return member(&Config::output, field); };
    const auto render = [](auto field) { return member(&Config::render, field); };
    using C = Config;
    std::vector<Field> f;
    f.push_back(string_field("camera", "source", camera(&C::Camera::source), {}));
    f.push_back(int_field("camera", "width", camera(&C::Camera::width), kCaptureSize));
    f.push_back(int_field("camera", "height", camera(&C::Camera::height), kCaptureSize));
    f.push_back(number_field("camera", "fps", camera(&C::Camera::fps), kFpsRange));
    f.push_back(pixel_format_field("camera", camera(&C::Camera::format), kCaptureFormats));
    f.push_back(number_field("camera", "stall_timeout", camera(&C::Camera::stall_timeout),
                             NumberRule{0, 60, true}));
    f.push_back(number_field("camera", "reopen_interval", camera(&C::Camera::reopen_interval),
                             NumberRule{0, 3600, true}));

    f.push_back(sinks_field());
    f.push_back(int_field("output", "width", output(&C::Output::width), kOutputWidth));
    f.push_back(int_field("output", "height", output(&C::Output::height), kOutputHeight));
    f.push_back(int_field("output", "fps", output(&C::Output::fps), kFps));
    f.push_back(pixel_format_field("output", output(&C::Output::format), kOutputFormats));

    f.push_back(string_field("avatar", "name", member(&C::avatar, &C::Avatar::name),
                             check_avatar_name));
    f.push_back(string_field("avatar", "directory", member(&C::avatar, &C::Avatar::directory),
                             check_avatar_directory));

    f.push_back(mode_field("render", "backend", render(&C::Render::backend), kRenderBackends));
    f.push_back(mode_field("render", "framing", render(&C::Render::framing), kFramings));
    f.push_back(mode_field("render", "mouth", render(&C::Render::mouth), kMouthModes));
    f.push_back(string_field("render", "background", render(&C::Render::background),
                             check_background));
    f.push_back(number_field("render", "texture_weight", render(&C::Render::texture_weight),
                             kUnit));

    f.push_back(number_field("tracking", "smoothing",
                             member(&C::tracking, &C::Tracking::smoothing), kSmoothing));
    f.push_back(number_field("tracking", "smoothing_beta",
                             member(&C::tracking, &C::Tracking::smoothing_beta), kSmoothingBeta));
    // Switching (docs/tracking.md): only to a larger face, seen on 1-20 checks 0.5 s apart.
    f.push_back(number_field("tracking", "switch_area_ratio",
                             member(&C::tracking, &C::Tracking::switch_area_ratio),
                             NumberRule{1, 100, false}));
    f.push_back(int_field("tracking", "switch_checks",
                          member(&C::tracking, &C::Tracking::switch_checks), IntRule{1, 20, false, {}}));

    f.push_back(number_field("transfer", "alpha", member(&C::transfer, &C::Transfer::alpha),
                             kUnit));
    f.push_back(number_field("transfer", "pose_damping",
                             member(&C::transfer, &C::Transfer::pose_damping), kUnit));

    f.push_back(enum_field("daemon", "log_level", member(&C::daemon, &C::Daemon::log_level),
                           {"trace", "debug", "info", "warn", "error", "critical", "off"}));
    f.push_back(string_field("daemon", "socket", member(&C::daemon, &C::Daemon::socket),
                             check_socket));
    return f;
  }();
  return kFields;
}

std::vector<std::string_view> table_names() {
  std::vector<std::string_view> names;
  for (const Field& f : schema()) {
    if (std::find(names.begin(), names.end(), f.table) == names.end()) names.push_back(f.table);
  }
  return names;
}

std::vector<std::string_view> keys_of(std::string_view table) {
  std::vector<std::string_view> keys;
  for (const Field& f : schema()) {
    if (f.table == table) keys.push_back(f.key);
  }
  return keys;
}

const Field* find_field(std::string_view table, std::string_view key) {
  for (const Field& f : schema()) {
    if (f.table == table && f.key == key) return &f;
  }
  return nullptr;
}

/// The tables (other than \p except) that have a key named \p key.
std::vector<std::string_view> tables_with_key(std::string_view key, std::string_view except) {
  std::vector<std::string_view> tables;
  for (const Field& f : schema()) {
    if (f.key == key && f.table != except) tables.push_back(f.table);
  }
  return tables;
}

struct Located {
  uint32_t line = 0;
  uint32_t column = 0;
  std::string text;
};

std::string position(const toml::source_region& where, std::string_view origin) {
  std::string file = where.path && !where.path->empty() ? *where.path : std::string(origin);
  if (where.begin.line == 0) return file;
  return file + ":" + std::to_string(where.begin.line) + ":" + std::to_string(where.begin.column);
}

Located locate(const toml::source_region& where, std::string_view origin, std::string text) {
  return {where.begin.line, where.begin.column, position(where, origin) + ": " + std::move(text)};
}

std::string unknown_table_message(std::string_view name, const toml::node& value) {
  const auto tables = table_names();
  if (!value.is_table()) {
    // A top-level `fps = 30`: the key is probably meant for a table.
    const auto owners = tables_with_key(name, {});
    if (!owners.empty()) {
      std::vector<std::string> places;
      for (auto t : owners) places.push_back("[" + std::string(t) + "]");
      std::vector<std::string_view> views(places.begin(), places.end());
      return "key " + std::string(name) + " is outside any table; move it under " +
             join(views, " or ") + " (or write " + std::string(owners[0]) + "." +
             std::string(name) + " = ...)";
    }
    return "unknown key " + std::string(name) + " outside any table; keys go below a table " +
           "header, and the tables are " + join(tables, ", ");
  }
  std::string msg = "unknown table [" + std::string(name) + "]";
  if (auto near = closest_match(name, tables)) {
    msg += "; did you mean [" + *near + "]?";
  } else {
    msg += "; the tables are " + join(tables, ", ");
  }
  return msg;
}

std::string unknown_key_message(std::string_view table, std::string_view key) {
  const auto keys = keys_of(table);
  std::string msg = "unknown key " + std::string(table) + "." + std::string(key);
  if (auto near = closest_match(key, keys)) {
    return msg + "; did you mean " + std::string(table) + "." + *near + "?";
  }
  if (auto owners = tables_with_key(key, table); !owners.empty()) {
    return msg + "; " + std::string(key) + " belongs in [" + std::string(owners[0]) +
           "]: move it there";
  }
  return msg + "; the keys of [" + std::string(table) + "] are " + join(keys, ", ");
}

Error issues_error(std::vector<Located> issues) {
  std::stable_sort(issues.begin(), issues.end(), [](const Located& a, const Located& b) {
    return a.line != b.line ? a.line < b.line : a.column < b.column;
  });
  std::string msg;
  for (std::size_t i = 0; i < issues.size() && i < kMaxReportedIssues; ++i) {
    if (i > 0) msg += "\n";
    msg += issues[i].text;
  }
  if (issues.size() > kMaxReportedIssues) {
    msg += "\n(and " + std::to_string(issues.size() - kMaxReportedIssues) + " more problems)";
  }
  return make_error(Errc::kInvalidArgument, std::move(msg));
}

/// Closes a descriptor at the end of a scope.
struct FdCloser {
  int fd;
  ~FdCloser() { ::close(fd); }
};

Error not_regular(const std::filesystem::path& path, mode_t mode) {
  if (S_ISDIR(mode)) {
    return make_error(Errc::kIo, path.string() + " is a folder, not a TOML file: point at the "
                                                 "file itself, e.g. " +
                                     (path / "guise.toml").string());
  }
  return make_error(Errc::kIo, path.string() + " is " + file_type_text(mode) +
                                   ", not a regular file: the config must be a plain TOML file "
                                   "(reading a fifo or a device could block guised forever)");
}

Result<std::string> read_file(const std::filesystem::path& path) {
  // stat() first, for the message; then open without blocking (opening a fifo blocks until
  // a writer comes) and check the descriptor itself, which cannot be swapped under us.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) return not_regular(path, st.st_mode);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    const int err = errno;
    return make_error(err == ENOENT ? Errc::kNotFound : Errc::kIo,
                      "cannot open config file " + path.string() + ": " + std::strerror(err) +
                          "; check that it exists and that you may read it");
  }
  FdCloser closer{fd};
  if (::fstat(fd, &st) != 0) {
    return make_error(Errc::kIo, "cannot read config file " + path.string() + ": " +
                                     std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) return not_regular(path, st.st_mode);
  std::string text;
  char buf[8192];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n > 0) {
      text.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0) {
      break;
    } else if (errno != EINTR) {
      return make_error(Errc::kIo, "cannot read config file " + path.string() + ": " +
                                       std::strerror(errno));
    }
  }
  return text;
}

Result<Config> apply_file(const Config& base, const std::filesystem::path& path) {
  auto text = read_file(path);
  if (!text) return text.error();
  return apply_config(base, *text, path.string());
}

std::filesystem::path env_dir(const char* name) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return {};
  std::filesystem::path p(v);
  // The XDG base-directory spec: relative paths are invalid and must be ignored.
  return p.is_absolute() ? p : std::filesystem::path();
}

Result<Config> apply_config_impl(const Config& base, std::string_view text,
                                 std::string_view origin) {
  toml::table doc;
  try {
    doc = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    return make_error(Errc::kInvalidArgument,
                      position(e.source(), origin) + ": TOML syntax error: " +
                          std::string(e.description()) +
                          "; fix the file there (tables are written [name], values as key = "
                          "value, strings in double quotes)");
  }

  Config config = base;
  std::vector<Located> issues;
  for (auto&& [name, value] : doc) {
    const auto keys = keys_of(name.str());
    if (keys.empty()) {
      issues.push_back(locate(name.source(), origin, unknown_table_message(name.str(), value)));
      continue;
    }
    const auto* table = value.as_table();
    if (table == nullptr) {
      issues.push_back(locate(value.source(), origin,
                              std::string(name.str()) + ": expected a table, got " +
                                  describe(value) + "; write [" + std::string(name.str()) +
                                  "] on a line of its own with its keys below it"));
      continue;
    }
    for (auto&& [key, node] : *table) {
      const Field* field = find_field(name.str(), key.str());
      if (field == nullptr) {
        issues.push_back(locate(key.source(), origin, unknown_key_message(name.str(), key.str())));
        continue;
      }
      if (auto issue = field->assign(node, config)) {
        issues.push_back(locate(node.source(), origin, field->full_key() + ": " + *issue));
      }
    }
  }
  if (!issues.empty()) return issues_error(std::move(issues));
  return config;
}

/// Runs \p fn, turning any exception (bad_alloc, a toml++ or filesystem error we did not
/// foresee) into an error value: none may leave the module.
template <typename Fn>
auto guarded(std::string_view what, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const std::exception& e) {
    return make_error(Errc::kInternal, std::string(what) + ": " + e.what());
  }
}

}  // namespace

Result<Config> apply_config(const Config& base, std::string_view text, std::string_view origin) {
  return guarded("reading config " + std::string(origin),
                 [&] { return apply_config_impl(base, text, origin); });
}

Result<Config> parse_config(std::string_view text, std::string_view origin) {
  return apply_config(defaults(), text, origin);
}

Result<void> validate(const Config& config) {
  std::vector<Located> issues;
  for (const Field& f : schema()) {
    if (auto issue = f.check(config)) issues.push_back({0, 0, f.full_key() + ": " + *issue});
  }
  if (!issues.empty()) return issues_error(std::move(issues));
  return {};
}

namespace {

Result<void> set_value_impl(Config& config, std::string_view key, std::string_view text) {
  const Field* field = nullptr;
  if (const auto dot = key.find('.'); dot != std::string_view::npos) {
    field = find_field(key.substr(0, dot), key.substr(dot + 1));
  } else {
    for (const Field& f : schema()) {
      if (f.key != key) continue;
      if (field != nullptr) {
        return make_error(Errc::kInvalidArgument,
                          std::string(key) + " is a key of more than one table: write "
                                             "TABLE." + std::string(key));
      }
      field = &f;
    }
  }
  if (field == nullptr) {
    const auto keys = config_keys();
    return make_error(Errc::kNotFound,
                      "no config key " + std::string(key) + "; the keys are " +
                          join(std::vector<std::string_view>(keys.begin(), keys.end()), ", "));
  }
  auto invalid = [&](const std::string& issue) {
    return make_error(Errc::kInvalidArgument, std::string(key) + ": " + issue);
  };
  Issue issue;
  switch (field->kind) {
    case Kind::kNumber: {
      auto v = parse_number(text);
      if (!v) return invalid(v.error().message);
      issue = field->assign(toml::value<double>(*v), config);
      break;
    }
    case Kind::kInteger: {
      auto v = parse_integer(text);
      if (!v) return invalid(v.error().message);
      issue = field->assign(toml::value<int64_t>(*v), config);
      break;
    }
    case Kind::kString:
      issue = field->assign(toml::value<std::string>(std::string(text)), config);
      break;
    case Kind::kOther:
      return invalid("cannot be set from one value; change it in the config file");
  }
  if (issue) return invalid(*issue);
  return {};
}

}  // namespace

Result<void> set_value(Config& config, std::string_view key, std::string_view text) {
  return guarded("setting " + std::string(key), [&] { return set_value_impl(config, key, text); });
}

std::vector<std::string> config_keys() {
  std::vector<std::string> keys;
  for (const Field& f : schema()) keys.push_back(f.full_key());
  return keys;
}

std::vector<std::string> config_choices(std::string_view key) {
  for (const Field& f : schema()) {
    if (f.full_key() == key) return {f.choices.begin(), f.choices.end()};
  }
  return {};
}

std::vector<std::filesystem::path> config_search_path() {
  std::vector<std::filesystem::path> path;
  if (auto xdg = env_dir("XDG_CONFIG_HOME"); !xdg.empty()) {
    path.push_back(xdg / "guise" / "guise.toml");
  } else if (auto home = env_dir("HOME"); !home.empty()) {
    path.push_back(home / ".config" / "guise" / "guise.toml");
  }
  // The system-wide files: $XDG_CONFIG_DIRS (default /etc/xdg), each dir's guise/guise.toml.
  const auto add = [&path](const std::filesystem::path& file) {
    if (std::find(path.begin(), path.end(), file) == path.end()) path.push_back(file);
  };
  if (const char* dirs = std::getenv("XDG_CONFIG_DIRS"); dirs != nullptr) {
    std::string_view rest(dirs);
    while (!rest.empty()) {
      const auto colon = rest.find(':');
      const std::filesystem::path dir(rest.substr(0, colon));
      // Relative entries are invalid (the XDG base-directory spec) and ignored.
      if (dir.is_absolute()) add(dir / "guise" / "guise.toml");
      rest = colon == std::string_view::npos ? std::string_view() : rest.substr(colon + 1);
    }
  }
#ifdef GUISE_SYSCONFDIR
  // An install under /usr/local puts the packaged guise.toml in /usr/local/etc/xdg/guise.
  if (std::filesystem::path(GUISE_SYSCONFDIR) != "/etc") {
    add(std::filesystem::path(GUISE_SYSCONFDIR) / "xdg" / "guise" / "guise.toml");
  }
#endif
  // The Debian package's conffile, read even when a session's XDG_CONFIG_DIRS leaves it out.
  add("/etc/xdg/guise/guise.toml");
  return path;
}

Result<std::vector<std::filesystem::path>> config_dropins(const std::filesystem::path& file) {
  std::filesystem::path dir = file;
  dir += ".d";
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  const auto status = std::filesystem::status(dir, ec);
  if (ec || !std::filesystem::exists(status)) {
    if (!ec || ec == std::errc::no_such_file_or_directory || ec == std::errc::not_a_directory) {
      return files;
    }
    return make_error(Errc::kIo, "cannot look at drop-in folder " + dir.string() + ": " +
                                     ec.message() + "; check its permissions");
  }
  if (!std::filesystem::is_directory(status)) {
    return make_error(Errc::kIo, dir.string() + " is not a folder: drop-ins go in a folder of "
                                                "that name, one *.toml file each");
  }
  std::filesystem::directory_iterator it(dir, ec);
  if (ec) {
    return make_error(Errc::kIo, "cannot list drop-in folder " + dir.string() + ": " +
                                     ec.message() + "; check its permissions");
  }
  // Explicit increment(ec): the range-for form throws filesystem_error.
  for (; it != std::filesystem::directory_iterator(); it.increment(ec)) {
    const auto& p = it->path();
    if (p.extension() != ".toml") continue;
    std::error_code file_ec;
    if (it->is_regular_file(file_ec)) {
      files.push_back(p);
      continue;
    }
    // Sub-folders (and links to nothing) are not drop-ins; a fifo, a device or a socket
    // named like one is a mistake to report, not a file to skip silently or to read.
    struct stat st {};
    if (::stat(p.c_str(), &st) == 0 && !S_ISDIR(st.st_mode)) {
      return make_error(Errc::kIo, p.string() + " is " + file_type_text(st.st_mode) +
                                       ", not a regular file: a drop-in must be a plain TOML "
                                       "file; remove it or rename it not to end in .toml");
    }
  }
  if (ec) {
    return make_error(Errc::kIo, "cannot list drop-in folder " + dir.string() + ": " +
                                     ec.message() + "; check its permissions");
  }
  std::sort(files.begin(), files.end(),
            [](const auto& a, const auto& b) { return a.filename() < b.filename(); });
  return files;
}

namespace {

Result<Config> load_config_impl(const std::optional<std::filesystem::path>& explicit_path,
                                std::filesystem::path* loaded_from,
                                std::vector<std::filesystem::path>* dropins_loaded) {
  if (loaded_from) loaded_from->clear();
  if (dropins_loaded) dropins_loaded->clear();

  std::filesystem::path chosen;
  const auto search = config_search_path();
  if (explicit_path) {
    std::error_code ec;
    if (!std::filesystem::exists(*explicit_path, ec)) {
      if (ec && ec != std::errc::no_such_file_or_directory) {
        return make_error(Errc::kIo, "cannot access config file " + explicit_path->string() +
                                         ": " + ec.message() + "; check its permissions");
      }
      return make_error(Errc::kNotFound,
                        "config file " + explicit_path->string() +
                            " does not exist: check the path, or leave the option out to use " +
                            search.front().string() + " or the built-in defaults");
    }
    chosen = *explicit_path;
  } else {
    for (const auto& p : search) {
      std::error_code ec;
      if (std::filesystem::exists(p, ec)) {
        chosen = p;
        break;
      }
      // A file that is there but cannot be checked must not be skipped silently.
      if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory) {
        return make_error(Errc::kIo, "cannot access config file " + p.string() + ": " +
                                         ec.message() + "; check its permissions");
      }
    }
  }
  if (chosen.empty()) return defaults();

  auto config = apply_file(defaults(), chosen);
  if (!config) return config.error();
  auto dropins = config_dropins(chosen);
  if (!dropins) return dropins.error();
  for (const auto& d : *dropins) {
    config = apply_file(*config, d);
    if (!config) return config.error();
  }
  if (auto valid = validate(*config); !valid) {
    return make_error(Errc::kInvalidArgument,
                      chosen.string() + " (with its drop-ins): " + valid.error().message);
  }
  if (loaded_from) *loaded_from = chosen;
  if (dropins_loaded) *dropins_loaded = *dropins;
  return config;
}

}  // namespace

Result<Config> load_config(const std::optional<std::filesystem::path>& explicit_path,
                           std::filesystem::path* loaded_from,
                           std::vector<std::filesystem::path>* dropins_loaded) {
  return guarded("loading config",
                 [&] { return load_config_impl(explicit_path, loaded_from, dropins_loaded); });
}

}  // namespace guise::config
