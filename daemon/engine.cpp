#include "engine.hpp"

#include <systemd/sd-daemon.h>
#include <time.h>

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <fmt/ranges.h>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "avatar/load.hpp"
#include "io/open.hpp"
#include "io/spec.hpp"
#include "io/y4m_sink.hpp"
#include "track/detector.hpp"

namespace guise::daemon {

using namespace std::chrono_literals;

namespace {

constexpr auto kCaptureTimeout = 100ms;   // how often capture wakes to check stop / stalls
constexpr auto kProcessTimeout = 50ms;
constexpr int kRestartAfterStalls = 3;    // a stall this many stall_timeouts long reopens
constexpr TimestampNs kNsPerSec = 1'000'000'000;

void sleep_until_ns(TimestampNs t) {
  timespec ts{static_cast<time_t>(t / kNsPerSec), static_cast<long>(t % kNsPerSec)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

std::optional<PixelFormat> capture_format(const std::string& name) {
  if (name == "auto") return std::nullopt;
  return parse_pixel_format(name);
}

}  // namespace

Engine::Engine(Options options) : options_(std::move(options)) {}

Engine::~Engine() {
  request_stop();
  join();
}

Result<std::unique_ptr<Engine>> Engine::create(Options options) {
  std::unique_ptr<Engine> e(new Engine(std::move(options)));
  const config::Config& c = e->options_.config;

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
  auto pipeline = pipeline::Pipeline::create(settings);
  if (!pipeline) return pipeline.error();
  e->pipeline_ = std::move(*pipeline);
  e->avatar_name_ = e->pipeline_->avatar_name();
  e->renderer_ = e->pipeline_->renderer_description();
  e->pipeline_->set_deferred_detection(true);
  spdlog::info("renderer: {}", e->renderer_);

  io::CaptureRequest request{c.camera.width, c.camera.height, c.camera.fps,
                             capture_format(c.camera.format)};
  io::ReplayOptions replay;
  replay.realtime = true;  // in the daemon a recording stands in for a camera
  // A camera given by path that is not plugged in yet is waited for, and that is said
  // once, here; any other failure to open it ends the start.
  auto source = io::open_source_or_wait(e->options_.source, request, replay, &e->waiting_for_);
  if (!source) return source.error();
  e->source_ = std::move(*source);
  spdlog::info("source: {}", e->source_->info().description);
  if (!e->waiting_for_.empty()) {
    spdlog::warn("camera: {} (checked every {:.1f} s); the output shows the neutral avatar "
                 "meanwhile",
                 e->waiting_for_, c.camera.reopen_interval);
  }

  std::vector<std::string> y4m_targets;
  for (const auto& spec : e->options_.sinks) {
    if (auto s = io::parse_spec(spec, "sink"); s && s->kind == "y4m") y4m_targets.push_back(s->target);
  }
  if (auto r = io::check_y4m_targets(y4m_targets); !r) return r.error();
  for (const auto& spec : e->options_.sinks) {
    auto sink = io::open_sink(spec, settings.output);
    if (!sink) return sink.error();
    spdlog::info("sink: {} ({}x{} {} at {} fps)", (*sink)->description(), settings.output.width,
                 settings.output.height, to_string(settings.output.pixel_format),
                 settings.output.fps);
    e->sinks_.push_back({std::move(*sink)});
  }
  e->live_ = std::make_shared<const config::Config>(c);
  return e;
}

Result<void> Engine::close_sinks() {
  join();
  std::lock_guard lock(sinks_mutex_);
  Result<void> first;
  for (SinkSlot& s : sinks_) {
    if (auto r = s.sink->close(); !r) {
      spdlog::error("{}", r.error().message);
      if (first) first = r;
    }
  }
  return first;
}

void Engine::start() {
  started_ns_.store(monotonic_now_ns());
  // The first thing any sink sees is the neutral avatar, before any camera frame.
  if (auto first = pipeline_->neutral()) output_slot_.put(std::move(*first));
  capture_ = std::thread([this] { capture_loop(); });
  process_ = std::thread([this] { process_loop(); });
  output_ = std::thread([this] { output_loop(); });
  detect_ = std::thread([this] { detect_loop(); });
}

void Engine::join() {
  stop_.store(true);
  if (source_) source_->interrupt();
  camera_slot_.wake();
  detect_jobs_.wake();
  for (auto* t : {&capture_, &process_, &output_, &detect_}) {
    if (t->joinable()) t->join();
  }
}

void Engine::set_camera_ok(bool ok, const std::string& why) {
  if (camera_ok_.exchange(ok) == ok) return;
  if (ok) {
    spdlog::info("camera: receiving frames");
    emit("camera-found", {{"source", options_.source}});
  } else {
    counters_.stalls.fetch_add(1);
    spdlog::warn("camera: {}; showing the neutral avatar", why);
    emit("camera-lost", {{"source", options_.source}, {"reason", why}});
  }
}

void Engine::capture_loop() {
  const auto stall_ns = static_cast<TimestampNs>(options_.config.camera.stall_timeout * kNsPerSec);
  const auto reopen_ns =
      static_cast<TimestampNs>(options_.config.camera.reopen_interval * kNsPerSec);
  TimestampNs last_frame = monotonic_now_ns();
  bool lost = false;
  TimestampNs next_reopen = 0;
  std::string last_reopen_error = waiting_for_;  // create() said that one already
  bool restart = false;
  while (!stop_.load()) {
    if (lost) {
      const TimestampNs now = monotonic_now_ns();
      if (now < next_reopen) {
        sleep_until_ns(std::min(next_reopen, now + kNsPerSec / 10));
        continue;
      }
      // Nobody may hold a frame of the old device while it is reopened (its pool may go).
      camera_slot_.clear_and_wait_idle([this] { return stop_.load(); });
      const io::SourceInfo before = source_->info();
      if (auto r = restart ? source_->restart() : source_->reopen(); r) {
        lost = false;
        restart = false;
        last_reopen_error.clear();
        last_frame = monotonic_now_ns();
        const io::SourceInfo now_info = source_->info();
        spdlog::info("camera: reopened {}", now_info.description);
        if (now_info.width != before.width || now_info.height != before.height) {
          // The tracker starts again at the new size; the sinks never see a change.
          spdlog::info("camera: now {}x{} (was {}x{}); the output stays {}x{}", now_info.width,
                       now_info.height, before.width, before.height,
                       options_.config.output.width, options_.config.output.height);
        }
      } else {
        // Said once per distinct reason, so the log shows why the camera stays away.
        if (r.error().message != last_reopen_error) {
          spdlog::warn("camera: reopen failed: {}; retrying every {:.1f} s", r.error().message,
                       options_.config.camera.reopen_interval);
          last_reopen_error = r.error().message;
        }
        next_reopen = monotonic_now_ns() + reopen_ns;
      }
      continue;
    }
    auto frame = source_->read(kCaptureTimeout);
    if (frame) {
      last_frame = monotonic_now_ns();
      counters_.frames_in.fetch_add(1);
      set_camera_ok(true, "");
      if (camera_slot_.put(std::move(*frame))) counters_.dropped_in.fetch_add(1);
      continue;
    }
    const Error& err = frame.error();
    switch (err.code) {
      case Errc::kTimeout:
        if (monotonic_now_ns() - last_frame > stall_ns) {
          set_camera_ok(false, fmt::format("no frame for {:.1f} s (stalled)",
                                           options_.config.camera.stall_timeout));
        }
        // Stalled for long: let go of the device and open it again (the producer may have
        // switched resolution, which it cannot do while we hold the device).
        if (monotonic_now_ns() - last_frame > kRestartAfterStalls * stall_ns) {
          spdlog::info("camera: stalled for {:.1f} s; reopening it",
                       kRestartAfterStalls * options_.config.camera.stall_timeout);
          lost = true;
          restart = true;
          next_reopen = monotonic_now_ns();
        }
        break;
      case Errc::kCorrupt:
        counters_.corrupt_frames.fetch_add(1);
        spdlog::debug("camera: skipped a bad frame: {}", err.message);
        break;
      case Errc::kBusy:
        counters_.dropped_in.fetch_add(1);
        break;
      case Errc::kEndOfStream:
        spdlog::info("{}", err.message);
        set_camera_ok(false, "the recording ended");
        finished_.store(true);
        stop_.store(true);
        return;
      default:  // kDeviceLost and anything unexpected: keep the output going, retry
        set_camera_ok(false, err.message);
        lost = true;
        next_reopen = monotonic_now_ns() + reopen_ns;
        break;
    }
  }
}

void Engine::process_loop() {
  bool showing_neutral = true;
  while (!stop_.load()) {
    {
      std::optional<avatar::Avatar> next;
      {
        std::lock_guard lock(pending_mutex_);
        next.swap(pending_avatar_);
      }
      if (next) {
        const std::string wanted = next->name;
        if (auto used = pipeline_->use_avatar(std::move(*next)); !used) {
          // The pipeline kept the avatar it had: say so, and show its name again.
          spdlog::error("avatar: cannot switch to {}: {}; keeping {}", wanted,
                        used.error().message, pipeline_->avatar_name());
          switch_requested_ns_.store(0);
          std::lock_guard lock(pending_mutex_);
          if (!pending_avatar_) avatar_name_ = pipeline_->avatar_name();
        } else {
          switch_sequence_.store(pipeline_->next_sequence());
          spdlog::info("avatar: now {}", pipeline_->avatar_name());
          if (auto f = pipeline_->rerender()) output_slot_.put(std::move(*f));
        }
      }
    }
    if (recalibrate_.exchange(false)) {
      pipeline_->recalibrate();
      spdlog::info("calibrate: capturing the neutral face from the next calm frames");
    }
    if (settings_dirty_.exchange(false)) {
      const std::shared_ptr<const config::Config> live = live_config();
      const config::Config& c = *live;
      pipeline_->set_mouth(c.render.mouth);
      std::optional<render::Background> background;
      {
        std::lock_guard lock(pending_mutex_);
        background.swap(pending_background_);
      }
      if (background) pipeline_->set_background(*background);
      if (auto r = pipeline_->set_transfer(static_cast<float>(c.transfer.alpha),
                                           static_cast<float>(c.transfer.pose_damping)); !r) {
        spdlog::error("settings: {}", r.error().message);
      }
      if (auto r = pipeline_->set_smoothing(static_cast<float>(c.tracking.smoothing),
                                            static_cast<float>(c.tracking.smoothing_beta)); !r) {
        spdlog::error("settings: {}", r.error().message);
      }
      if (auto r = pipeline_->set_texture_weight(static_cast<float>(c.render.texture_weight)); !r) {
        spdlog::error("settings: {}", r.error().message);
      }
    }
    // What the detection thread found: with no face, tracking starts from the user's box
    // (the tracker picks it among them); while tracking, a switch check (a clearly larger
    // face seen on consecutive checks takes over; none seen counts too).
    if (auto found = detect_results_.take(std::chrono::milliseconds(0))) {
      const std::int64_t switches = pipeline_->face_switches();
      pipeline_->acquire(std::span<const cv::Rect>(found->boxes), detect_image_, found->t);
      if (pipeline_->face_switches() != switches) {
        counters_.face_switches.fetch_add(1);
        spdlog::info("tracking: a clearly larger face took over (tracking.switch_area_ratio "
                     "{}); the avatar eases over to it",
                     options_.config.tracking.switch_area_ratio);
      }
      detect_in_flight_.store(false);
    }
    auto camera = camera_slot_.take(kProcessTimeout);
    if (camera && camera_ok_.load() && !paused_.load()) {
      auto out = pipeline_->process(*camera);
      last_latency_ns_.store(monotonic_now_ns() - camera->timestamp());
      camera.reset();
      camera_slot_.done();
      const auto& face = pipeline_->face();
      note_tracking(face.ok, face.reason);
      if ((pipeline_->needs_detection() || pipeline_->wants_switch_check()) &&
          !detect_in_flight_.load()) {
        pipeline_->tracking_image().copyTo(detect_image_);  // reuses the buffer
        detect_in_flight_.store(true);
        detect_jobs_.put({pipeline_->tracking_time()});
      }
      if (out) {
        counters_.frames_processed.fetch_add(1);
        output_slot_.put(std::move(*out));
        showing_neutral = false;
      } else {
        spdlog::debug("render: {}", out.error().message);
      }
      continue;
    }
    if (camera) {
      camera.reset();
      camera_slot_.done();
    }
    if ((!camera_ok_.load() || paused_.load()) && !showing_neutral) {
      if (auto n = pipeline_->neutral()) {
        output_slot_.put(std::move(*n));
        showing_neutral = true;
      }
    }
  }
}

void Engine::detect_loop() {
  track::Detector detector;  // one per thread: dlib's detector is not thread-safe
  while (!stop_.load()) {
    auto job = detect_jobs_.take(std::chrono::milliseconds(200));
    if (!job) continue;
    DetectResult result{detector.detect(detect_image_), job->t};
    detect_results_.put(std::move(result));
  }
}

void Engine::note_tracking(bool ok, const std::string& reason) {
  if (tracking_ok_.exchange(ok) == ok) return;
  {
    std::lock_guard lock(pending_mutex_);
    tracking_reason_ = ok ? "" : reason;
  }
  if (ok) {
    spdlog::info("tracking: face found");
    emit("tracking-regained", nlohmann::json::object());
  } else {
    spdlog::info("tracking: lost ({}); the avatar eases to its neutral pose", reason);
    emit("tracking-lost", {{"reason", reason}});
  }
}

void Engine::output_loop() {
  const TimestampNs period = kNsPerSec / options_.config.output.fps;
  std::uint64_t watchdog_usec = 0;
  const bool watchdog = sd_watchdog_enabled(0, &watchdog_usec) > 0;
  TimestampNs next_watchdog = 0;
  TimestampNs next = monotonic_now_ns();
  std::uint64_t last_sequence = ~0ULL;
  while (!stop_.load()) {
    sleep_until_ns(next);
    std::optional<RenderedFrame> frame = output_slot_.peek();
    if (frame) {
      if (frame->sequence() == last_sequence) counters_.repeated.fetch_add(1);
      last_sequence = frame->sequence();
      const TimestampNs requested = switch_requested_ns_.load();
      const bool switch_done = requested != 0 && switch_sequence_.load() != 0 &&
                               frame->sequence() >= switch_sequence_.load();
      {
        std::lock_guard sinks_lock(sinks_mutex_);
        for (SinkSlot& s : sinks_) {
          if (s.ended) continue;
          if (auto r = s.sink->write(*frame); !r) {
            if (r.error().code == Errc::kEndOfStream) {  // the preview window was closed
              spdlog::info("{}; the other sinks go on", r.error().message);
              s.ended = true;
              continue;
            }
            counters_.sink_errors.fetch_add(1);
            if (!s.failed) spdlog::error("{}", r.error().message);
            s.failed = true;
          } else {
            ++s.written;
            if (s.failed) {
              spdlog::info("{}: writing again", s.sink->description());
              s.failed = false;
            }
          }
        }
        update_sink_rates(monotonic_now_ns());
      }
      const TimestampNs now = monotonic_now_ns();
      if (switch_done && switch_requested_ns_.exchange(0) != 0) {
        const double ms = static_cast<double>(now - requested) / 1e6;
        last_switch_ms_.store(ms);
        switch_sequence_.store(0);
        std::string name;
        {
          std::lock_guard lock(pending_mutex_);
          name = avatar_name_;
        }
        emit("avatar-changed", {{"avatar", name}, {"switch_ms", ms}});
      }
      if (first_out_ns_.load() == 0) first_out_ns_.store(now);
      last_out_ns_.store(now);
      const std::uint64_t n = counters_.frames_out.fetch_add(1) + 1;
      if (n == 1) ready_.store(true);
      if (options_.frame_limit && n >= options_.frame_limit) {
        finished_.store(true);
        stop_.store(true);
        break;
      }
    }
    const TimestampNs now = monotonic_now_ns();
    if (watchdog && now >= next_watchdog) {
      sd_notify(0, "WATCHDOG=1");
      sd_notifyf(0, "STATUS=%s", status_line().c_str());
      next_watchdog = now + static_cast<TimestampNs>(watchdog_usec) * 1000 / 2;
    }
    next += period;
    if (now > next + period) {  // far behind (suspend, overload): skip, don't burst
      counters_.late_ticks.fetch_add(static_cast<std::uint64_t>((now - next) / period));
      next = now + period;
    }
  }
  if (source_) source_->interrupt();
  camera_slot_.wake();
}

std::shared_ptr<const config::Config> Engine::live_config() const {
  std::lock_guard lock(pending_mutex_);
  return live_;
}

const track::Aligner& Engine::aligner() const { return pipeline_->aligner(); }

namespace {
/// The keys that take effect only at a restart and differ between \p a and \p b.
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
}  // namespace

void Engine::apply_reload(const config::Config& before, const config::Config& after) {
  // Only what the file changed: the rest keeps what the user chose while running.
  if (after.avatar.name != before.avatar.name) {
    if (auto r = use_avatar(after.avatar.name); !r) {
      spdlog::error("reload: avatar.name: {}; keeping {}", r.error().message,
                    live_config()->avatar.name);
    }
  }
  std::optional<render::Background> background;
  if (after.render.background != before.render.background) {
    auto b = render::parse_background(after.render.background);  // decoded off the frame path
    if (b) {
      background = std::move(*b);
    } else {
      spdlog::error("reload: render.background: {}; keeping {}", b.error().message,
                    live_config()->render.background);
    }
  }
  if (after.daemon.log_level != before.daemon.log_level) {
    spdlog::set_level(spdlog::level::from_str(after.daemon.log_level));
  }
  {
    std::lock_guard writer(settings_mutex_);
    std::lock_guard lock(pending_mutex_);
    auto next = std::make_shared<config::Config>(*live_);
    if (background) {
      next->render.background = after.render.background;
      pending_background_ = std::move(background);
    }
    if (after.daemon.log_level != before.daemon.log_level) {
      next->daemon.log_level = after.daemon.log_level;
    }
    if (after.tracking.smoothing != before.tracking.smoothing) {
      next->tracking.smoothing = after.tracking.smoothing;
    }
    if (after.tracking.smoothing_beta != before.tracking.smoothing_beta) {
      next->tracking.smoothing_beta = after.tracking.smoothing_beta;
    }
    if (after.transfer.alpha != before.transfer.alpha) next->transfer.alpha = after.transfer.alpha;
    if (after.transfer.pose_damping != before.transfer.pose_damping) {
      next->transfer.pose_damping = after.transfer.pose_damping;
    }
    if (after.render.mouth != before.render.mouth) next->render.mouth = after.render.mouth;
    if (after.render.texture_weight != before.render.texture_weight) {
      next->render.texture_weight = after.render.texture_weight;
    }
    live_ = std::move(next);
  }
  settings_dirty_.store(true);  // the processing thread applies them between two frames
  if (const auto keys = changed_restart_keys(before, after); !keys.empty()) {
    spdlog::warn("reload: {} changed; {} effect at the next restart", fmt::join(keys, ", "),
                 keys.size() == 1 ? "it takes" : "they take");
  }
}

Result<void> Engine::set_preview(bool on) {
  std::lock_guard serial(preview_mutex_);
  const auto is_preview = [](const SinkSlot& s) {
    return s.sink->description().rfind("preview", 0) == 0;
  };
  // The sinks' lock is held only to take a sink out or put one in: opening a window (slow,
  // or stuck on an X server that does not answer) and closing one happen outside it, so
  // the output thread never waits for them.
  std::unique_ptr<io::Sink> old;
  {
    std::lock_guard lock(sinks_mutex_);
    auto it = std::find_if(sinks_.begin(), sinks_.end(), is_preview);
    if (it != sinks_.end()) {
      if (on && !it->ended) return {};  // already open
      old = std::move(it->sink);        // off, or a window the user closed: reopened below
      sinks_.erase(it);
    }
  }
  if (old) {
    old.reset();
    if (!on) spdlog::info("preview: closed");
  }
  if (!on) return {};
  const auto& o = options_.config.output;
  auto sink = io::open_sink("preview", {o.width, o.height, o.fps, o.format});
  if (!sink) return sink.error();
  {
    std::lock_guard lock(sinks_mutex_);
    sinks_.push_back({std::move(*sink)});
  }
  spdlog::info("preview: open");
  return {};
}

Result<void> Engine::use_avatar(const std::string& ref) {
  auto loaded = pipeline_->load(ref);  // reads only immutable settings: safe off-thread
  if (!loaded) return loaded.error();
  {
    std::lock_guard writer(settings_mutex_);
    std::lock_guard lock(pending_mutex_);
    avatar_name_ = loaded->name;
    auto next = std::make_shared<config::Config>(*live_);
    next->avatar.name = ref;
    live_ = std::move(next);
    // Reset before the processing thread can take the avatar and set switch_sequence_:
    // after it, the switch would never be reported.
    switch_sequence_.store(0);
    switch_requested_ns_.store(monotonic_now_ns());
    pending_avatar_ = std::move(*loaded);
  }
  camera_slot_.wake();  // the processing thread switches now, not at its next timeout
  return {};
}

void Engine::set_paused(bool paused) {
  if (paused_.exchange(paused) == paused) return;
  spdlog::info(paused ? "paused: holding the neutral avatar" : "resumed: following the camera");
  emit(paused ? "paused" : "resumed", nlohmann::json::object());
  camera_slot_.wake();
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
const LiveKey* find_live_key(const std::string& key) {
  for (const auto& k : kLiveKeys) {
    if (key == k.key) return &k;
  }
  return nullptr;
}
}  // namespace

const std::vector<std::string>& Engine::live_setting_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> v;
    for (const auto& k : kLiveKeys) v.emplace_back(k.key);
    return v;
  }();
  return keys;
}

Result<std::string> Engine::get_setting(const std::string& key) const {
  const LiveKey* k = find_live_key(key);
  if (!k) {
    return make_error(Errc::kNotFound, fmt::format("no live setting '{}'; live settings: {}", key,
                                                   fmt::join(live_setting_keys(), ", ")));
  }
  return k->get(*live_config());
}

Result<void> Engine::set_setting(const std::string& key, const std::string& value) {
  const LiveKey* k = find_live_key(key);
  if (!k) {
    return make_error(Errc::kNotFound, fmt::format("no live setting '{}'; live settings: {}", key,
                                                   fmt::join(live_setting_keys(), ", ")));
  }
  // One validation per setting: the config schema's, as for the file and reload. The value
  // alone is checked first, so a bad one is refused before an image is decoded.
  {
    config::Config probe;
    if (auto v = config::set_value(probe, key, value); !v) return v.error();
  }
  std::optional<render::Background> background;
  if (key == "background") {  // decode an image here, on the caller's thread, not per frame
    auto b = render::parse_background(value);
    if (!b) return b.error();
    background = std::move(*b);
  }
  // set_value() may look at a file (a background path): done outside pending_mutex_, which
  // the output thread takes; settings_mutex_ keeps a concurrent reload from being lost.
  std::lock_guard writer(settings_mutex_);
  auto candidate = std::make_shared<config::Config>(*live_config());
  if (auto v = config::set_value(*candidate, key, value); !v) return v.error();
  {
    std::lock_guard lock(pending_mutex_);
    live_ = std::move(candidate);  // readers keep the snapshot they hold
    if (background) pending_background_ = std::move(background);
  }
  if (key == "log_level") spdlog::set_level(spdlog::level::from_str(value));
  settings_dirty_.store(true);
  spdlog::info("set {} = {}", key, value);
  return {};
}

void Engine::update_sink_rates(TimestampNs now) {
  for (SinkSlot& s : sinks_) {
    const TimestampNs span = now - s.window_start;
    if (s.window_start != 0 && span < kNsPerSec) continue;  // status() only once a second
    const std::uint64_t count = s.sink->status().delivered.value_or(s.written);
    if (s.window_start == 0) {
      s.window_start = now;
      s.window_count = count;
      continue;
    }
    s.fps = static_cast<double>(count - s.window_count) * kNsPerSec / static_cast<double>(span);
    s.window_start = now;
    s.window_count = count;
  }
}

nlohmann::json Engine::status_json() const {
  nlohmann::json j = stats_json();
  j["paused"] = paused_.load();
  j["camera"] = camera_ok_.load() ? "ok" : "waiting";
  j["source"] = options_.source;
  j["sinks"] = options_.sinks;
  {
    // Each sink: its state, its readers (when it can tell) and the rate it delivers at.
    nlohmann::json outputs = nlohmann::json::array();
    std::lock_guard lock(sinks_mutex_);
    for (const SinkSlot& s : sinks_) {
      const io::SinkStatus st = s.sink->status();
      nlohmann::json o = {{"sink", s.sink->description()},
                          {"state", s.ended    ? "ended"
                                    : s.failed ? "failing"
                                    : st.state.empty() ? "writing"
                                                       : st.state},
                          {"fps", s.fps},
                          {"frames", st.delivered.value_or(s.written)}};
      if (st.consumers >= 0) o["consumers"] = st.consumers;
      if (st.delivered) o["dropped"] = st.dropped;
      if (!st.format.empty()) o["format"] = st.format;
      outputs.push_back(std::move(o));
    }
    j["outputs"] = std::move(outputs);
  }
  j["renderer"] = renderer_;
  j["tracking"] = tracking_ok_.load() ? "ok" : "no face";
  j["last_switch_ms"] = last_switch_ms_.load();
  {
    std::lock_guard lock(pending_mutex_);
    j["avatar"] = avatar_name_;
    if (!tracking_ok_.load()) j["tracking_reason"] = tracking_reason_;
  }
  return j;
}

std::string Engine::status_line() const {
  const double up = static_cast<double>(monotonic_now_ns() - started_ns_.load()) / kNsPerSec;
  std::string name;
  {
    std::lock_guard lock(pending_mutex_);
    name = avatar_name_;
  }
  return fmt::format("{} | camera {} | out {} frames ({} repeated) | in {} ({} dropped) | up {:.0f} s",
                     name, paused_.load() ? "paused" : camera_ok_.load() ? "ok" : "waiting",
                     counters_.frames_out.load(), counters_.repeated.load(),
                     counters_.frames_in.load(), counters_.dropped_in.load(), up);
}

nlohmann::json Engine::stats_json() const {
  const TimestampNs first = first_out_ns_.load(), last = last_out_ns_.load();
  const std::uint64_t out = counters_.frames_out.load();
  const double span = static_cast<double>(last - first) / kNsPerSec;
  return {
      {"frames_in", counters_.frames_in.load()},
      {"dropped_in", counters_.dropped_in.load()},
      {"frames_processed", counters_.frames_processed.load()},
      {"frames_out", out},
      {"repeated", counters_.repeated.load()},
      {"late_ticks", counters_.late_ticks.load()},
      {"sink_errors", counters_.sink_errors.load()},
      {"corrupt_frames", counters_.corrupt_frames.load()},
      {"stalls", counters_.stalls.load()},
      {"face_switches", counters_.face_switches.load()},
      {"output_fps", out > 1 && span > 0 ? static_cast<double>(out - 1) / span : 0.0},
      {"configured_fps", options_.config.output.fps},
      {"latency_ms", static_cast<double>(last_latency_ns_.load()) / 1e6},
      {"uptime_s", static_cast<double>(monotonic_now_ns() - started_ns_.load()) / kNsPerSec},
  };
}

}  // namespace guise::daemon
