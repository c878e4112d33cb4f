#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.hpp"
#include "config/config.hpp"
#include "core/frame.hpp"
#include "io/devices.hpp"
#include "io/sink.hpp"
#include "io/source.hpp"
#include "pipeline/pipeline.hpp"
#include "runtime/clock.hpp"
#include "runtime/latest_slot.hpp"
#include "track/aligner.hpp"

namespace guise::runtime {

/// \brief Counters of a running daemon (all atomics: read from any thread).
struct Counters {
  std::atomic<std::uint64_t> frames_in{0};        ///< camera frames captured
  std::atomic<std::uint64_t> dropped_in{0};       ///< captured but replaced before processing
  std::atomic<std::uint64_t> frames_processed{0}; ///< rendered from a camera frame
  std::atomic<std::uint64_t> frames_out{0};       ///< output ticks written to the sinks
  std::atomic<std::uint64_t> repeated{0};         ///< ticks that sent the previous frame again
  std::atomic<std::uint64_t> late_ticks{0};       ///< ticks the output clock missed (skipped)
  std::atomic<std::uint64_t> sink_errors{0};
  std::atomic<std::uint64_t> corrupt_frames{0};
  std::atomic<std::uint64_t> stalls{0};           ///< times the camera stalled or was lost
  std::atomic<std::uint64_t> face_switches{0};    ///< tracking moved to a clearly larger face
};

/// \brief The four threads of guised: capture, processing, detection, output.
///
/// Capture keeps at most one pending camera frame (latest wins). Processing renders it;
/// face detection, when the tracker needs it, runs on its own thread off the frame path.
/// Output runs on its own clock at the configured fps and always writes the newest
/// rendered frame, repeating the last one when processing is late or the camera stalls:
/// the virtual camera never freezes while the daemon runs. When the camera stalls or is
/// lost, processing switches the output to the neutral avatar; camera pixels never reach
/// a sink (sinks take RenderedFrame only). The control thread (the caller of use_avatar(),
/// set_setting() and the rest) hands its changes over; the frame threads never wait for it.
class Engine {
 public:
  struct Options {
    /// The config the engine starts with. Never changed afterwards, so every thread may
    /// read it: restart-only settings (camera, output) come from here; live settings from
    /// live_config().
    config::Config config;
    std::string source;              ///< resolved source spec
    std::vector<std::string> sinks;  ///< resolved sink specs
    std::uint64_t frame_limit = 0;   ///< stop after this many output frames; 0 = run
    /// Every time the engine reads or waits for; a test passes one of its own.
    const Clock* clock = &system_clock();
    /// The user profile (docs/profile.md): loaded at creation, written after each completed
    /// `calibrate`, removed by `calibrate --reset`. Empty: none is read or written (tests,
    /// offline replay).
    std::filesystem::path profile = {};
    /// \brief What is wrong with these options (the first problem found), or nothing.
    Result<void> validate() const;
  };

  /// \brief What create() opens from the specs; a test hands in its own.
  struct Endpoints {
    std::unique_ptr<io::Source> source;
    std::vector<std::unique_ptr<io::Sink>> sinks;
    std::string waiting_for;  ///< why the camera is not there yet (it is awaited), or empty
  };

  /// \brief Opens the source, the sinks and the pipeline; errors are fatal start-up errors.
  static Result<std::unique_ptr<Engine>> create(Options options);
  /// \brief The same over a source and sinks already open (options.source and .sinks are
  /// then only the names status shows).
  static Result<std::unique_ptr<Engine>> create(Options options, Endpoints endpoints);
  ~Engine();

  /// \brief Starts the threads; returns at once.
  void start();
  /// \brief Asks the threads to stop (any thread, signal-safe enough: sets a flag).
  void request_stop() { stop_.store(true); }
  /// \brief Joins the threads. Idempotent.
  void join();
  /// \brief Closes every sink once the threads are joined (a y4m file is published here);
  /// the first error, every one logged. Idempotent.
  Result<void> close_sinks();
  /// \brief True once the engine stopped by itself (frame limit, end of a recording).
  bool finished() const { return finished_.load(); }
  /// \brief True once the first frame has been written to every sink.
  bool ready() const { return ready_.load(); }

  /// \brief Applies a reloaded config file: each live key whose value differs between
  /// \p before (the file as loaded last time) and \p after changes; a key the file did not
  /// change keeps its live value (what `set`, `avatar use` or a command-line option chose).
  /// Restart-only keys that changed are named in one warning. Any thread.
  void apply_reload(const config::Config& before, const config::Config& after);
  /// \brief The live settings now: an immutable snapshot, replaced (never edited) by
  /// set_setting(), use_avatar() and apply_reload(). Any thread.
  std::shared_ptr<const config::Config> live_config() const;

  /// \brief Receives events (camera-lost, avatar-changed, ...) from any engine thread.
  using EventFn = std::function<void(std::string_view event, const nlohmann::json& data)>;
  void set_event_sink(EventFn fn) { events_ = std::move(fn); }  ///< before start()

  /// \brief Loads \p ref on the caller's thread and hands it to the processing thread,
  /// which switches between two frames. On error the current avatar stays.
  Result<void> use_avatar(const std::string& ref);
  /// \brief Pause holds the neutral avatar and ignores the camera; resume follows it again.
  void set_paused(bool paused);
  bool paused() const { return paused_.load(); }
  /// \brief Live settings (docs/ipc.md lists the keys).
  Result<std::string> get_setting(const std::string& key) const;
  Result<void> set_setting(const std::string& key, const std::string& value);
    nlohmann::json status_json() const;
  /// \brief Opens or closes the preview window sink (any thread). The window is opened and
  /// closed outside the sinks' lock: the output clock never waits for it. A window the user
  /// closed is opened again by set_preview(true).
  Result<void> set_preview(bool on);
  /// \brief The tracker's face aligner (loaded once at creation; fit() is reentrant), for
  /// annotating an imported photo without loading the model again. Lives as long as the
  /// engine.
  const track::Aligner& aligner() const;
  /// \brief Captures the user's neutral face again from the next calm frames; with a
  /// profile file, the new neutral is saved there when the capture completes.
  void recalibrate() { recalibrate_.store(true); }
  /// \brief `calibrate --reset`: removes the profile file and captures the neutral face
  /// afresh. A path that is not a regular file is refused and left alone.
  Result<void> reset_profile();
  /// \brief Who asked for an expression capture: told of each step (prompts, countdowns,
  /// acceptances, refusals), then once of the end; asked whether it is still there.
  struct CaptureClient {
    std::function<void(const nlohmann::json&)> progress;
    std::function<void(const Result<nlohmann::json>&)> done;
    std::function<bool()> gone;
  };
  /// \brief `calibrate --expressions [NAME...]`: the guided capture of the neutral face and
  /// \p names (none: the avatar's keyframes, or the six basic expressions) on the
  /// processing thread. Completed, the profile is saved and used; failed, or cancelled
  /// because the client went (Ctrl-C), the old profile stays. Refused at once for bad
  /// names, with no profile file, or while another capture runs.
  Result<void> capture_expressions(std::vector<std::string> names, CaptureClient client);

  const Counters& counters() const { return counters_; }
  std::string status_line() const;
  nlohmann::json stats_json() const;

 private:
  explicit Engine(Options options);
  /// The engine and its pipeline (models, avatar), before any source or sink.
  static Result<std::unique_ptr<Engine>> make(Options options);
  void attach(Endpoints endpoints);
  void capture_loop();
  void process_loop();
  void output_loop();
  void set_camera_ok(bool ok, const std::string& why);
  void detect_loop();
  void note_tracking(bool ok, const std::string& reason);
  void load_profile_at_start();
  /// Saves a profile the pipeline's capture made (processing thread).
  /// Nothing when there was none; else whether it was saved.
  std::optional<Result<void>> save_captured_profile();
  /// The expression capture's events to its client, and its end (processing thread).
  void drive_capture(const std::optional<Result<void>>& saved);
  void set_profile_state(std::string state, const pipeline::UserProfile* p, std::string problem);
  /// The status shows the profile the pipeline holds ("in use") or none.
  void show_pipeline_profile();

  Options options_;
  const Clock& clock_;
  std::unique_ptr<pipeline::Pipeline> pipeline_;
  std::unique_ptr<io::Source> source_;
  struct SinkSlot {
    /// Shared so that status_json() can ask a sink outside sinks_mutex_: a sink that is slow
    /// to answer never holds up the output thread's writes.
    std::shared_ptr<io::Sink> sink;
    bool failed = false;  ///< its last write failed (said once)
    bool ended = false;   ///< it ended for good (the preview window was closed): not written
    // The output thread's per-sink rate (under sinks_mutex_): frames delivered (the sink's
    // own count, or its successful writes) over the last second.
    std::uint64_t written = 0;
    std::uint64_t window_count = 0;
    TimestampNs window_start = 0;
    double fps = 0;
  };
  /// Updates each sink's fps once a second (output thread, under sinks_mutex_).
  void update_sink_rates(TimestampNs now);
  /// The output thread writes under it; set_preview() holds it only to add or take out a
  /// sink it opened or closes outside it.
  mutable std::mutex sinks_mutex_;
  std::vector<SinkSlot> sinks_;
  std::mutex preview_mutex_;  ///< one set_preview() at a time

  // Declared after pipeline_ and source_: their frames point into those pools.
  LatestSlot<CameraFrame> camera_slot_;
  LatestSlot<RenderedFrame> output_slot_;

  Counters counters_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> finished_{false};
  std::atomic<bool> ready_{false};
  std::atomic<bool> camera_ok_{false};
  std::string waiting_for_;  // why the camera is not open yet at start (absent), else empty
  std::atomic<TimestampNs> started_ns_{0};  // set by start(); the control thread reads it
  std::atomic<TimestampNs> first_out_ns_{0};
  std::atomic<TimestampNs> last_out_ns_{0};
  std::atomic<TimestampNs> last_latency_ns_{0};
  void emit(std::string_view event, const nlohmann::json& data) const {
    if (events_) events_(event, data);
  }
  EventFn events_;
  mutable std::mutex pending_mutex_;      ///< guards pending_*, live_ and the names below
  std::shared_ptr<const config::Config> live_;  ///< see live_config()
  /// Serialises the writers of live_ (set, avatar use, reload: copy, change, swap); taken
  /// before pending_mutex_, never by the frame threads.
  std::mutex settings_mutex_;
  std::optional<render::Background> pending_background_;  // set/reload -> processing thread
  std::optional<avatar::Avatar> pending_avatar_;
  std::atomic<bool> paused_{false};
  std::atomic<TimestampNs> switch_requested_ns_{0};
  std::atomic<std::uint64_t> switch_sequence_{0};
  std::atomic<double> last_switch_ms_{0};
  std::string avatar_name_;               ///< for status, guarded by pending_mutex_
  std::atomic<bool> recalibrate_{false};
  std::atomic<bool> forget_profile_{false};
  struct PendingCapture {
    std::vector<std::string> names;
    CaptureClient client;
  };
  std::optional<PendingCapture> pending_capture_;  ///< guarded by pending_mutex_
  std::optional<CaptureClient> capture_client_;    ///< processing thread only
  std::string capture_failure_;                    ///< processing thread only
  std::atomic<bool> capture_active_{false};
  /// The capture's prompt for the preview window (Sink::set_caption), guarded by
  /// pending_mutex_; the output thread hands it to the sinks when the version moves.
  std::string caption_;
  std::atomic<std::uint64_t> caption_version_{0};
  void set_caption(std::string text);
  /// What status says of the profile, guarded by pending_mutex_.
  struct ProfileState {
    std::string state = "off";  ///< off | none | in use | capturing | refused | unsaved
    std::string captured;
    std::size_t expressions = 0;
    std::string problem;
  } profile_state_;
  std::atomic<bool> settings_dirty_{false};
  std::atomic<bool> tracking_ok_{false};
  std::string tracking_reason_ = "no face yet";  ///< guarded by pending_mutex_
  std::string renderer_;                        ///< set at creation

  // Face detection off the frame path: one job at a time, its image copied into a buffer
  // that only the detection thread reads while the job is in flight.
  struct DetectJob {
    TimestampNs t = 0;
  };
  struct DetectResult {
    std::vector<cv::Rect> boxes;
    TimestampNs t = 0;
  };
  cv::Mat detect_image_;
  std::atomic<bool> detect_in_flight_{false};
  LatestSlot<DetectJob> detect_jobs_;
  LatestSlot<DetectResult> detect_results_;

  std::thread capture_, process_, output_, detect_;
};

}  // namespace guise::runtime
