#include "runtime/settings.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "avatar/load.hpp"
#include "render/background.hpp"

namespace guise::runtime {

Result<pipeline::Settings> pipeline_settings(const config::Config& c) {
  pipeline::Settings settings;
  settings.output = {c.output.width, c.output.height, c.output.fps, c.output.format};
  settings.framing = c.render.framing;
  auto background = render::parse_background(c.render.background);
  if (!background) {
    return make_error(background.error().code,
                      fmt::format("render.background: {}", background.error().message));
  }
  // A colour also fills the letterbox bars; keep and an image leave them black.
  if (background->mode == avatar::BackgroundMode::kColour) settings.background = background->colour;
  settings.background_override = std::move(*background);
  settings.avatar = c.avatar.name;
  settings.avatar_dir = c.avatar.directory.empty() ? avatar::default_avatar_dir()
                                                   : std::filesystem::path(c.avatar.directory);
  settings.backend = c.render.backend;
  settings.mouth = c.render.mouth;
  settings.alpha = static_cast<float>(c.transfer.alpha);
  settings.pose_damping = static_cast<float>(c.transfer.pose_damping);
  settings.smoothing_hz = static_cast<float>(c.tracking.smoothing);
  settings.smoothing_beta = static_cast<float>(c.tracking.smoothing_beta);
  settings.switch_area_ratio = static_cast<float>(c.tracking.switch_area_ratio);
  settings.switch_checks = c.tracking.switch_checks;
  settings.texture_weight = static_cast<float>(c.render.texture_weight);
  return settings;
}

std::vector<std::string> changed_restart_keys(const config::Config& a, const config::Config& b) {
  std::vector<std::string> keys;
  const auto note = [&](const char* key, bool changed) {
    if (changed) keys.emplace_back(key);
  };
  note("camera.source", a.camera.source != b.camera.source);
  note("camera.width", a.camera.width != b.camera.width);
  note("camera.height", a.camera.height != b.camera.height);
  note("camera.fps", a.camera.fps != b.camera.fps);
  note("camera.format", a.camera.format != b.camera.format);
  note("camera.stall_timeout", a.camera.stall_timeout != b.camera.stall_timeout);
  note("camera.reopen_interval", a.camera.reopen_interval != b.camera.reopen_interval);
  note("output.sinks", a.output.sinks != b.output.sinks);
  note("output.width", a.output.width != b.output.width);
  note("output.height", a.output.height != b.output.height);
  note("output.fps", a.output.fps != b.output.fps);
  note("output.format", a.output.format != b.output.format);
  note("avatar.directory", a.avatar.directory != b.avatar.directory);
  note("render.backend", a.render.backend != b.render.backend);
  note("render.framing", a.render.framing != b.render.framing);
  note("tracking.switch_area_ratio", a.tracking.switch_area_ratio != b.tracking.switch_area_ratio);
  note("tracking.switch_checks", a.tracking.switch_checks != b.tracking.switch_checks);
  note("daemon.socket", a.daemon.socket != b.daemon.socket);
  return keys;
}

config::Config merge_reload(const config::Config& live, const config::Config& before,
                            const config::Config& after) {
  config::Config next = live;
  const auto take = [](auto& field, const auto& was, const auto& now) {
    if (now != was) field = now;
  };
  take(next.daemon.log_level, before.daemon.log_level, after.daemon.log_level);
  take(next.tracking.smoothing, before.tracking.smoothing, after.tracking.smoothing);
  take(next.tracking.smoothing_beta, before.tracking.smoothing_beta, after.tracking.smoothing_beta);
  take(next.transfer.alpha, before.transfer.alpha, after.transfer.alpha);
  take(next.transfer.pose_damping, before.transfer.pose_damping, after.transfer.pose_damping);
  take(next.render.mouth, before.render.mouth, after.render.mouth);
  take(next.render.texture_weight, before.render.texture_weight, after.render.texture_weight);
  return next;
}

namespace {
// Live settings: key -> how `get` shows the config field of the same name. `set` goes
// through config::set_value(), the schema's rule for that key, so there is no second setter.
struct LiveKey {
  const char* key;
  std::string (*get)(const config::Config&);
};
const LiveKey kLiveKeys[] = {
    {"alpha", [](const config::Config& c) { return fmt::format("{}", c.transfer.alpha); }},
    {"log_level", [](const config::Config& c) { return c.daemon.log_level; }},
    {"mouth", [](const config::Config& c) { return std::string(to_string(c.render.mouth)); }},
    {"background", [](const config::Config& c) { return c.render.background; }},
    {"pose_damping", [](const config::Config& c) { return fmt::format("{}", c.transfer.pose_damping); }},
    {"smoothing", [](const config::Config& c) { return fmt::format("{}", c.tracking.smoothing); }},
    {"smoothing_beta", [](const config::Config& c) { return fmt::format("{}", c.tracking.smoothing_beta); }},
    {"texture_weight", [](const config::Config& c) { return fmt::format("{}", c.render.texture_weight); }},
};
}  // namespace

const std::vector<std::string>& live_setting_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> v;
    for (const auto& k : kLiveKeys) v.emplace_back(k.key);
    return v;
  }();
  return keys;
}

Result<std::string> get_live_setting(const config::Config& c, const std::string& key) {
  for (const auto& k : kLiveKeys) {
    if (key == k.key) return k.get(c);
  }
  return make_error(Errc::kNotFound, fmt::format("no live setting '{}'; live settings: {}", key,
                                                 fmt::join(live_setting_keys(), ", ")));
}

}  // namespace guise::runtime
