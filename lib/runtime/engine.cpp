#include "runtime/engine.hpp"

#include <systemd/sd-daemon.h>

#include <algorithm>
#include <chrono>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "core/option_check.hpp"
#include "io/open.hpp"
#include "io/spec.hpp"
#include "io/y4m_sink.hpp"
#include "runtime/camera_watch.hpp"
#include "runtime/settings.hpp"
#include "track/detector.hpp"

namespace guise::runtime {

using namespace std::chrono_literals;

namespace {

constexpr auto kCaptureTimeout = 100ms;   // how often capture wakes to check stop / stalls
constexpr auto kProcessTimeout = 50ms;
constexpr int kRestartAfterStalls = 3;    // a stall this many stall_timeouts long reopens

// The capture thread's stall and reopen policy, from the config's camera settings.
CameraWatch::Options watch_options(const config::Config::Camera& cam) {
  return {static_cast<TimestampNs>(cam.stall_timeout * kNsPerSec),
          static_cast<TimestampNs>(cam.reopen_interval * kNsPerSec), kRestartAfterStalls};
}

}  // namespace

Engine::Engine(Options options) : options_(std::move(options)), clock_(*options_.clock) {}

Engine::~Engine() {
  request_stop();
  join();
}

Result<std::unique_ptr<Engine>> Engine::make(Options options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  if (auto ok = watch_options(options.config.camera).validate(); !ok) return ok.error();
  std::unique_ptr<Engine> e(new Engine(std::move(options)));
  auto settings = pipeline_settings(e->options_.config);
  if (!settings) return settings.error();
  auto pipeline = pipeline::Pipeline::create(*settings);
  if (!pipeline) return pipeline.error();
  e->pipeline_ = std::move(*pipeline);
  e->avatar_name_ = e->pipeline_->avatar_name();
  e->renderer_ = e->pipeline_->renderer_description();
  e->pipeline_->set_deferred_detection(true);
  spdlog::info("renderer: {}", e->renderer_);
  if (!e->options_.profile.empty()) e->load_profile_at_start();
  e->live_ = std::make_shared<const config::Config>(e->options_.config);
  return e;
}

void Engine::attach(Endpoints endpoints) {
  source_ = std::move(endpoints.source);
  waiting_for_ = std::move(endpoints.waiting_for);
  if (!waiting_for_.empty()) {
    spdlog::warn("camera: {} (checked every {:.1f} s); the output shows the neutral avatar "
                 "meanwhile",
                 waiting_for_, options_.config.camera.reopen_interval);
  }
  for (auto& sink : endpoints.sinks) sinks_.push_back({std::move(sink)});
}

Result<std::unique_ptr<Engine>> Engine::create(Options options) {
  // The pipeline first: a bad avatar or model is refused before any device is opened or
  // any output file created.
  auto made = make(std::move(options));
  if (!made) return made.error();
  std::unique_ptr<Engine> e = std::move(*made);
  const config::Config& c = e->options_.config;
  const io::OutputFormat output{c.output.width, c.output.height, c.output.fps, c.output.format};
  Endpoints endpoints;
  io::CaptureRequest request{c.camera.width, c.camera.height, c.camera.fps,
                             c.camera.format};
  io::ReplayOptions replay;
  replay.realtime = true;  // in the daemon a recording stands in for a camera
  // A camera given by path that is not plugged in yet is waited for, and that is said
  // once, here; any other failure to open it ends the start.
  auto source =
      io::open_source_or_wait(e->options_.source, request, replay, &endpoints.waiting_for);
  if (!source) return source.error();
  endpoints.source = std::move(*source);
  spdlog::info("source: {}", endpoints.source->info().description);

  std::vector<std::string> y4m_targets;
  for (const auto& spec : e->options_.sinks) {
    if (auto s = io::parse_spec(spec, "sink"); s && s->kind == "y4m") y4m_targets.push_back(s->target);
  }
  if (auto r = io::check_y4m_targets(y4m_targets); !r) return r.error();
  for (const auto& spec : e->options_.sinks) {
    auto sink = io::open_sink(spec, output);
    if (!sink) return sink.error();
    spdlog::info("sink: {} ({}x{} {} at {} fps)", (*sink)->description(), output.width,
                 output.height, to_string(output.pixel_format), output.fps);
    endpoints.sinks.push_back(std::move(*sink));
  }
  e->attach(std::move(endpoints));
  return e;
}

Result<std::unique_ptr<Engine>> Engine::create(Options options, Endpoints endpoints) {
  auto made = make(std::move(options));
  if (!made) return made.error();
  (*made)->attach(std::move(endpoints));
  return made;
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
  started_ns_.store(clock_.now());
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
  const config::Config::Camera& cam = options_.config.camera;
  CameraWatch watch(watch_options(cam), clock_.now());
  std::string last_reopen_error = waiting_for_;  // create() said that one already
  while (!stop_.load()) {
    const CameraWatch::Step step = watch.next(clock_.now());
    if (step == CameraWatch::Step::kWait) {
      clock_.sleep_until(std::min(watch.reopen_at(), clock_.now() + kNsPerSec / 10));
      continue;
    }
    if (step != CameraWatch::Step::kRead) {
      // Nobody may hold a frame of the old device while it is reopened (its pool may go).
      camera_slot_.clear_and_wait_idle([this] { return stop_.load(); });
      const io::SourceInfo before = source_->info();
      if (auto r = step == CameraWatch::Step::kRestart ? source_->restart() : source_->reopen();
          r) {
        watch.reopened(clock_.now());
        last_reopen_error.clear();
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
                       cam.reopen_interval);
          last_reopen_error = r.error().message;
        }
        watch.reopen_failed(clock_.now());
      }
      continue;
    }
    auto frame = source_->read(kCaptureTimeout);
    if (frame) {
      watch.frame(clock_.now());
      counters_.frames_in.fetch_add(1);
      set_camera_ok(true, "");
      if (camera_slot_.put(std::move(*frame))) counters_.dropped_in.fetch_add(1);
      continue;
    }
    const Error& err = frame.error();
    switch (err.code) {
      case Errc::kTimeout: {
        const CameraWatch::Timeout t = watch.timed_out(clock_.now());
        if (t.stalled) {
          set_camera_ok(false, fmt::format("no frame for {:.1f} s (stalled)", cam.stall_timeout));
        }
        // Stalled for long: let go of the device and open it again (the producer may have
        // switched resolution, which it cannot do while we hold the device).
        if (t.restart) {
          spdlog::info("camera: stalled for {:.1f} s; reopening it",
                       kRestartAfterStalls * cam.stall_timeout);
        }
        break;
      }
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
        watch.lost(clock_.now());
        break;
    }
  }
}

void Engine::process_loop() {
  bool showing_neutral = true;
  while (!stop_.load()) {
    // The frame first, then what was handed over meanwhile: a setting, an avatar or a
    // recalibration asked for before a camera frame arrived applies to that frame.
    auto camera = camera_slot_.take(kProcessTimeout);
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
    if (forget_profile_.exchange(false)) {
      pipeline_->forget_profile();
      spdlog::info("calibrate --reset: the profile is removed; capturing the neutral face "
                   "from the next calm frames");
    }
    {
      std::optional<PendingCapture> capture;
      {
        std::lock_guard lock(pending_mutex_);
        capture.swap(pending_capture_);
      }
      if (capture) {
        if (auto r = pipeline_->start_expression_capture(std::move(capture->names)); !r) {
          capture_active_.store(false);
          capture->client.done(r.error());
        } else {
          capture_client_ = std::move(capture->client);
          capture_failure_.clear();
          set_profile_state("capturing", nullptr, "");
          spdlog::info("calibrate --expressions: the guided capture starts");
        }
      }
    }
    if (capture_client_ && capture_client_->gone()) {
      // Ctrl-C in guisectl: nobody follows the prompts any more; the old profile stays.
      pipeline_->cancel_expression_capture();
      (void)pipeline_->take_capture_events();
      capture_client_.reset();
      capture_active_.store(false);
      set_caption("");
      show_pipeline_profile();
      spdlog::info("calibrate --expressions: cancelled (the client went); the profile is unchanged");
    }
    if (recalibrate_.exchange(false)) {
      const bool save = !options_.profile.empty();
      pipeline_->recalibrate(save);
      if (save) set_profile_state("capturing", nullptr, "");
      spdlog::info("calibrate: capturing the neutral face from the next calm frames{}",
                   save ? fmt::format("; it is saved in {}", options_.profile.string()) : "");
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
    if (camera && camera_ok_.load() && !paused_.load()) {
      auto out = pipeline_->process(*camera);
      last_latency_ns_.store(clock_.now() - camera->timestamp());
      camera.reset();
      camera_slot_.done();
      const auto& face = pipeline_->face();
      note_tracking(face.ok, face.reason);
      drive_capture(save_captured_profile());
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
  OutputTicks ticks(period, clock_.now());
  std::uint64_t last_sequence = ~0ULL;
  std::uint64_t caption_seen = 0;
  while (!stop_.load()) {
    clock_.sleep_until(ticks.next());
    std::optional<RenderedFrame> frame = output_slot_.peek();
    if (frame) {
      if (frame->sequence() == last_sequence) counters_.repeated.fetch_add(1);
      last_sequence = frame->sequence();
      const TimestampNs requested = switch_requested_ns_.load();
      const bool switch_done = requested != 0 && switch_sequence_.load() != 0 &&
                               frame->sequence() >= switch_sequence_.load();
      // A new caption (the guided capture's prompt), read before the sinks' lock.
      std::optional<std::string> caption;
      if (const std::uint64_t v = caption_version_.load(); v != caption_seen) {
        caption_seen = v;
        std::lock_guard lock(pending_mutex_);
        caption = caption_;
      }
      {
        std::lock_guard sinks_lock(sinks_mutex_);
        if (caption) {
          for (SinkSlot& s : sinks_) s.sink->set_caption(*caption);
        }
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
        update_sink_rates(clock_.now());
      }
      const TimestampNs now = clock_.now();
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
    const TimestampNs now = clock_.now();
    if (watchdog && now >= next_watchdog) {
      sd_notify(0, "WATCHDOG=1");
      sd_notifyf(0, "STATUS=%s", status_line().c_str());
      next_watchdog = now + static_cast<TimestampNs>(watchdog_usec) * 1000 / 2;
    }
    counters_.late_ticks.fetch_add(ticks.advance(now));  // far behind: skipped, no burst
  }
  if (source_) source_->interrupt();
  camera_slot_.wake();
}

std::shared_ptr<const config::Config> Engine::live_config() const {
  std::lock_guard lock(pending_mutex_);
  return live_;
}

const track::Aligner& Engine::aligner() const { return pipeline_->aligner(); }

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
    auto next = std::make_shared<config::Config>(merge_reload(*live_, before, after));
    if (background) {
      next->render.background = after.render.background;
      pending_background_ = std::move(background);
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
  std::shared_ptr<io::Sink> old;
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
    switch_requested_ns_.store(clock_.now());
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

Result<std::string> Engine::get_setting(const std::string& key) const {
  return get_live_setting(*live_config(), key);
}

Result<void> Engine::set_setting(const std::string& key, const std::string& value) {
  if (auto known = get_live_setting(config::Config{}, key); !known) return known.error();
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
    // Each sink: its state, its readers (when it can tell) and the rate it delivers at. The
    // sinks are asked outside sinks_mutex_, which the output thread writes under.
    struct Seen {
      std::shared_ptr<io::Sink> sink;
      const char* state;
      double fps;
      std::uint64_t written;
    };
    std::vector<Seen> seen;
    {
      std::lock_guard lock(sinks_mutex_);
      for (const SinkSlot& s : sinks_) {
        seen.push_back({s.sink, s.ended ? "ended" : s.failed ? "failing" : nullptr, s.fps,
                        s.written});
      }
    }
    nlohmann::json outputs = nlohmann::json::array();
    for (const Seen& s : seen) {
      const io::SinkStatus st = s.sink->status();
      nlohmann::json o = {{"sink", s.sink->description()},
                          {"state", s.state                ? std::string(s.state)
                                    : st.state.empty() ? std::string("writing")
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
    nlohmann::json profile = {{"state", profile_state_.state}};
    if (!options_.profile.empty()) profile["path"] = options_.profile.string();
    if (!profile_state_.captured.empty()) profile["captured"] = profile_state_.captured;
    if (profile_state_.state == "in use") profile["expressions"] = profile_state_.expressions;
    if (!profile_state_.problem.empty()) profile["problem"] = profile_state_.problem;
    j["profile"] = std::move(profile);
  }
  return j;
}

void Engine::show_pipeline_profile() {
  const auto& p = pipeline_->profile();
  set_profile_state(p ? "in use" : "none", p ? &*p : nullptr, "");
}

void Engine::set_profile_state(std::string state, const pipeline::UserProfile* p,
                               std::string problem) {
  std::lock_guard lock(pending_mutex_);
  profile_state_.state = std::move(state);
  if (p) {
    profile_state_.captured = p->captured;
    profile_state_.expressions = p->expressions.size();
  } else if (profile_state_.state != "capturing") {
    profile_state_.captured.clear();
    profile_state_.expressions = 0;
  }
  profile_state_.problem = std::move(problem);
}

void Engine::load_profile_at_start() {
  const std::string path = options_.profile.string();
  auto p = pipeline::load_profile(options_.profile);
  if (p) {
    spdlog::info("profile: {} (neutral face of {}, {} expression{})", path,
                 p->captured.empty() ? "an unknown date" : p->captured, p->expressions.size(),
                 p->expressions.size() == 1 ? "" : "s");
    set_profile_state("in use", &*p, "");
    pipeline_->use_profile(std::move(*p));
  } else if (p.error().code == Errc::kNotFound) {
    spdlog::info("profile: none yet ({}): the neutral face is captured from the first calm "
                 "frames; `guisectl calibrate` saves it", path);
    set_profile_state("none", nullptr, "");
  } else {
    // The old behaviour goes on: a fresh neutral from the first calm frames.
    spdlog::warn("profile: {}; not used: the neutral face is captured from the first calm "
                 "frames meanwhile", p.error().message);
    set_profile_state("refused", nullptr, p.error().message);
  }
}

std::optional<Result<void>> Engine::save_captured_profile() {
  auto p = pipeline_->take_captured_profile();
  if (!p) return std::nullopt;
  // Once per calibrate; the output thread goes on repeating the newest frame meanwhile.
  if (auto r = pipeline::save_profile(*p, options_.profile); !r) {
    spdlog::error("calibrate: the new profile is in use but not saved: {}", r.error().message);
    set_profile_state("unsaved", &*p, r.error().message);
    emit("calibrated", {{"saved", false}, {"problem", r.error().message}});
    return Result<void>(r.error());
  }
  spdlog::info("calibrate: the {} captured and saved in {}",
               p->expressions.empty() ? "neutral face is"
                                      : fmt::format("neutral face and {} expression{} are",
                                                    p->expressions.size(),
                                                    p->expressions.size() == 1 ? "" : "s"),
               options_.profile.string());
  set_profile_state("in use", &*p, "");
  emit("calibrated", {{"saved", true}, {"profile", options_.profile.string()}});
  return Result<void>();
}

void Engine::drive_capture(const std::optional<Result<void>>& saved) {
  if (!capture_client_) return;
  for (const pipeline::CaptureEvent& e : pipeline_->take_capture_events()) {
    nlohmann::json d = {{"stage", pipeline::to_string(e.kind)}, {"step", e.step},
                        {"index", e.index}, {"steps", e.steps}, {"attempt", e.attempt},
                        {"message", e.message}};
    if (e.kind == pipeline::CaptureEvent::Kind::kPrepare ||
        e.kind == pipeline::CaptureEvent::Kind::kHold) {
      d["seconds_left"] = e.seconds_left;
    }
    if (e.kind == pipeline::CaptureEvent::Kind::kFailed) capture_failure_ = e.message;
    using K = pipeline::CaptureEvent::Kind;
    const std::string head = fmt::format("[{}/{}] {}", e.index + 1, e.steps, e.step);
    switch (e.kind) {
      case K::kPrepare: set_caption(fmt::format("{}: {} - {}", head, e.message, e.seconds_left)); break;
      case K::kHold: set_caption(fmt::format("{}: hold it - {}", head, e.seconds_left)); break;
      case K::kRefused: set_caption(fmt::format("{}: once more - {}", head, e.message)); break;
      default: break;
    }
    if (e.kind == pipeline::CaptureEvent::Kind::kRefused) {
      spdlog::info("calibrate --expressions: {} refused: {}", e.step, e.message);
    }
    capture_client_->progress(d);
  }
  if (pipeline_->capturing_expressions()) return;
  Result<nlohmann::json> reply = nlohmann::json::object();
  if (saved && *saved) {
    nlohmann::json names = nlohmann::json::array();
    if (const auto& p = pipeline_->profile()) {
      for (const auto& x : p->expressions) names.push_back(x.name);
    }
    reply = nlohmann::json{{"saved", true}, {"profile", options_.profile.string()},
                           {"expressions", names}};
  } else if (saved) {
    reply = make_error(Errc::kIo, fmt::format("the capture is in use but not saved: {}",
                                              saved->error().message));
  } else {
    show_pipeline_profile();
    reply = make_error(Errc::kInvalidArgument,
                       capture_failure_.empty() ? std::string("the capture ended without a profile")
                                                : capture_failure_);
  }
  capture_client_->done(reply);
  capture_client_.reset();
  capture_active_.store(false);
  set_caption("");
}

void Engine::set_caption(std::string text) {
  {
    std::lock_guard lock(pending_mutex_);
    if (caption_ == text) return;
    caption_ = std::move(text);
  }
  caption_version_.fetch_add(1);
}

Result<void> Engine::capture_expressions(std::vector<std::string> names, CaptureClient client) {
  if (options_.profile.empty()) {
    return make_error(Errc::kUnsupported,
                      "calibrate --expressions: this guised keeps no profile (started with "
                      "--profile \"\")");
  }
  if (!names.empty()) {  // checked here, so that a bad name is refused at once
    if (auto c = pipeline::ExpressionCapture::create(names); !c) return c.error();
  }
  if (capture_active_.exchange(true)) {
    return make_error(Errc::kBusy, "calibrate --expressions: a capture is already running; "
                                   "finish it (or press Ctrl-C in its guisectl) first");
  }
  std::lock_guard lock(pending_mutex_);
  pending_capture_ = PendingCapture{std::move(names), std::move(client)};
  return {};
}

Result<void> Engine::reset_profile() {
  if (options_.profile.empty()) {
    return make_error(Errc::kUnsupported,
                      "calibrate --reset: this guised keeps no profile (started with --profile \"\")");
  }
  if (auto r = pipeline::remove_profile(options_.profile); !r) return r.error();
  set_profile_state("none", nullptr, "");
  forget_profile_.store(true);
  return {};
}

std::string Engine::status_line() const {
  const double up = static_cast<double>(clock_.now() - started_ns_.load()) / kNsPerSec;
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
      {"uptime_s", static_cast<double>(clock_.now() - started_ns_.load()) / kNsPerSec},
  };
}

Result<void> Engine::Options::validate() const {
  return OptionCheck("engine options")
      .require(clock != nullptr, "clock is null: pass a clock, or leave the system clock")
      .nested(config::validate(config))
      .result();
}

}  // namespace guise::runtime
