// The engine's threads over a source and a sink of the test's own: the test decides when
// each camera frame arrives and sees every frame the output writes. Waits are for events
// (a frame written, an event sent), with a generous deadline; nothing sleeps for timing.
#include "runtime/engine.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/opencv_threads.hpp"
#include "io/open.hpp"
#include "support/data.hpp"

namespace guise::runtime {
namespace {

using namespace std::chrono_literals;

constexpr auto kDeadline = 60s;  // a loaded machine under a sanitizer; met in well under 1 s

// OpenCV's workers as guised sets them (daemon/main.cpp): the ThreadSanitizer run asks for
// none (OPENCV_FOR_THREADS_NUM=1, tests/sanitize/run.sh).
class OpenCvThreadsAsGuised final : public ::testing::Environment {
 public:
  void SetUp() override { use_opencv_threads_from_environment(); }
};
[[maybe_unused]] const auto* const kOpenCvThreads =
    ::testing::AddGlobalTestEnvironment(new OpenCvThreadsAsGuised);

/// The sample clip, one frame at a time when the test lets one through; otherwise a read
/// times out, as a quiet camera's does.
class GatedSource final : public io::Source {
 public:
  GatedSource() {
    auto inner = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
    if (inner) inner_ = std::move(*inner);
  }
  bool ok() const { return inner_ != nullptr; }
  void let_through(int n) {
    {
      std::lock_guard lock(mutex_);
      allowed_ += n;
    }
    cv_.notify_all();
  }
  Result<CameraFrame> read(std::chrono::milliseconds timeout) override {
    {
      std::unique_lock lock(mutex_);
      if (!cv_.wait_for(lock, timeout, [&] { return allowed_ > 0 || interrupted_; }) ||
          allowed_ == 0) {
        interrupted_ = false;
        return make_error(Errc::kTimeout, "no frame let through");
      }
      --allowed_;
    }
    return inner_->read(1s);
  }
  io::SourceInfo info() const override { return {"gated carphone.mp4", 176, 144, 30}; }
  void interrupt() override {
    {
      std::lock_guard lock(mutex_);
      interrupted_ = true;
    }
    cv_.notify_all();
  }

 private:
  std::unique_ptr<io::Source> inner_;
  std::mutex mutex_;
  std::condition_variable cv_;
  int allowed_ = 0;
  bool interrupted_ = false;
};

/// Keeps each new frame the output writes (a repeat of the last is counted only). Its
/// status() can be made to block callers other than the writer, as a sink stuck in a
/// slow query would.
class RecordingSink final : public io::Sink {
 public:
  struct Written {
    std::uint64_t sequence;
    cv::Mat pixels;
  };
  Result<void> write(const RenderedFrame& frame) override {
    {
      std::lock_guard lock(mutex_);
      writer_ = std::this_thread::get_id();
      ++writes_;
      if (frames_.empty() || frames_.back().sequence != frame.sequence()) {
        frames_.push_back({frame.sequence(), frame.pixels().clone()});
      }
    }
    cv_.notify_all();
    return {};
  }
  std::string description() const override { return "recording"; }
  void set_caption(const std::string& text) override {
    {
      std::lock_guard lock(mutex_);
      if (std::this_thread::get_id() != writer_ && writer_ != std::thread::id()) ++foreign_captions_;
      captions_.push_back(text);
    }
    cv_.notify_all();
  }
  std::vector<std::string> captions() const {
    std::lock_guard lock(mutex_);
    return captions_;
  }
  int foreign_captions() const {
    std::lock_guard lock(mutex_);
    return foreign_captions_;
  }
  const std::vector<std::string>& captions_locked() const { return captions_; }
  io::SinkStatus status() const override {
    std::unique_lock lock(mutex_);
    if (std::this_thread::get_id() != writer_ && hold_status_) {
      ++held_;
      cv_.notify_all();
      cv_.wait(lock, [&] { return !hold_status_; });
    }
    return {};
  }

  /// Waits until \p pred (called under the lock) holds; false at the deadline.
  template <typename Pred>
  bool wait(Pred pred) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, kDeadline, [&] { return pred(); });
  }
  std::size_t count() const {
    std::lock_guard lock(mutex_);
    return frames_.size();
  }
  std::vector<Written> frames() const {
    std::lock_guard lock(mutex_);
    return frames_;
  }
  std::uint64_t writes() const {
    std::lock_guard lock(mutex_);
    return writes_;
  }
  void hold_status(bool on) {
    {
      std::lock_guard lock(mutex_);
      hold_status_ = on;
    }
    cv_.notify_all();
  }
  int held() const {
    std::lock_guard lock(mutex_);
    return held_;
  }
  // For wait() predicates (called under the lock).
  std::size_t count_locked() const { return frames_.size(); }
  std::uint64_t writes_locked() const { return writes_; }
  int held_locked() const { return held_; }

 private:
  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  std::vector<Written> frames_;
  std::uint64_t writes_ = 0;
  std::thread::id writer_;
  bool hold_status_ = false;
  mutable int held_ = 0;
  std::vector<std::string> captions_;
  int foreign_captions_ = 0;
};

struct Rig {
  GatedSource* source = nullptr;
  RecordingSink* sink = nullptr;
  std::unique_ptr<Engine> engine;
  std::mutex events_mutex;
  std::condition_variable events_cv;
  std::vector<std::string> events;

  explicit Rig(const std::string& avatar, std::filesystem::path profile = {}) {
    config::Config c;
    c.output.width = 320;
    c.output.height = 240;
    c.output.fps = 30;
    c.avatar.name = avatar;
    c.camera.stall_timeout = 60;  // the most the config allows: the test's pauses are no stall
    auto src = std::make_unique<GatedSource>();
    auto rec = std::make_unique<RecordingSink>();
    source = src.get();
    sink = rec.get();
    if (!src->ok()) return;
    Engine::Endpoints endpoints;
    endpoints.source = std::move(src);
    endpoints.sinks.push_back(std::move(rec));
    Engine::Options options{c, "gated", {"recording"}, 0};
    options.profile = std::move(profile);
    auto e = Engine::create(std::move(options), std::move(endpoints));
    if (!e) {
      ADD_FAILURE() << e.error().message;
      return;
    }
    engine = std::move(*e);
    engine->set_event_sink([this](std::string_view event, const nlohmann::json&) {
      {
        std::lock_guard lock(events_mutex);
        events.emplace_back(event);
      }
      events_cv.notify_all();
    });
    engine->start();
    // The first thing written is the neutral avatar, before any camera frame.
    if (!sink->wait([&] { return sink->count_locked() >= 1; })) ADD_FAILURE() << "nothing written";
  }
  ~Rig() {
    if (engine) {
      sink->hold_status(false);
      engine->request_stop();
      engine->join();
    }
  }
  bool wait_event(const std::string& name) {
    std::unique_lock lock(events_mutex);
    return events_cv.wait_for(lock, kDeadline, [&] {
      return std::find(events.begin(), events.end(), name) != events.end();
    });
  }
  /// Lets one camera frame through and waits until the output has written what the
  /// engine rendered from it (a new frame after \p before).
  bool next_frame() {
    const std::uint64_t processed = engine->counters().frames_processed.load();
    const std::size_t before = sink->count();
    source->let_through(1);
    return sink->wait([&] { return sink->count_locked() > before; }) &&
           engine->counters().frames_processed.load() == processed + 1;
  }
};

double mean_difference(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total() * a.channels());
}

TEST(Engine, ALiveSettingAppliesToTheNextCameraFrame) {
  Rig rig("mask");
  ASSERT_TRUE(rig.engine);
  ASSERT_TRUE(rig.next_frame());
  const cv::Vec3b corner_before = rig.sink->frames().back().pixels.at<cv::Vec3b>(2, 2);
  ASSERT_TRUE(rig.engine->set_setting("background", "#00ff00").ok());
  ASSERT_TRUE(rig.next_frame());
  const cv::Vec3b corner = rig.sink->frames().back().pixels.at<cv::Vec3b>(2, 2);
  EXPECT_NE(corner_before, cv::Vec3b(0, 255, 0)) << "the mask's own background was not green";
  EXPECT_EQ(corner, cv::Vec3b(0, 255, 0)) << "the first frame after `set` has the new background";
  EXPECT_EQ(*rig.engine->get_setting("background"), "#00ff00");
}

TEST(Engine, AnAvatarIsHandedOverBetweenTwoFrames) {
  Rig rig("mask");
  ASSERT_TRUE(rig.engine);
  ASSERT_TRUE(rig.next_frame());
  ASSERT_TRUE(rig.next_frame());
  ASSERT_TRUE(rig.engine->use_avatar("robot").ok());
  // The switch needs no camera frame: the new avatar is rendered at once.
  ASSERT_TRUE(rig.wait_event("avatar-changed"));
  ASSERT_TRUE(rig.next_frame());
  ASSERT_TRUE(rig.next_frame());
  EXPECT_EQ(rig.engine->status_json()["avatar"], "robot");

  // Every frame written is wholly the mask or wholly the robot (each much nearer one look
  // than the other), and once the robot shows, the mask never comes back.
  const auto frames = rig.sink->frames();
  const cv::Mat mask = frames.front().pixels, robot = frames.back().pixels;
  const double apart = mean_difference(mask, robot);
  ASSERT_GT(apart, 10.0) << "the two avatars look alike: the test cannot tell them apart";
  bool robot_seen = false;
  int robot_frames = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const double to_mask = mean_difference(frames[i].pixels, mask);
    const double to_robot = mean_difference(frames[i].pixels, robot);
    EXPECT_LT(std::min(to_mask, to_robot), apart / 3) << "frame " << i << " is neither avatar";
    const bool is_robot = to_robot < to_mask;
    EXPECT_FALSE(robot_seen && !is_robot) << "frame " << i << ": the mask came back";
    robot_seen = robot_seen || is_robot;
    robot_frames += is_robot;
  }
  EXPECT_GE(robot_frames, 3) << "the switch frame and the two camera frames after it";
}

// The guided capture's prompt reaches the sinks as a caption (the preview shows it, the
// cameras ignore it), set by the output thread; a client that goes cancels the capture
// and the caption is removed.
TEST(Engine, TheGuidedCapturePromptsOnTheSinksAndEndsWhenTheClientGoes) {
  const std::filesystem::path dir = test::temp_dir("engine-capture");
  Rig rig("mask", dir / "profile.json");
  ASSERT_TRUE(rig.engine);
  std::atomic<bool> gone{false};
  std::mutex m;
  std::vector<nlohmann::json> progress;
  std::optional<Result<nlohmann::json>> done;
  Engine::CaptureClient client{
      [&](const nlohmann::json& d) {
        std::lock_guard lock(m);
        progress.push_back(d);
      },
      [&](const Result<nlohmann::json>& r) {
        std::lock_guard lock(m);
        done = r;
      },
      [&] { return gone.load(); }};
  auto second = client;
  ASSERT_TRUE(rig.engine->capture_expressions({"joy"}, std::move(client)).ok());
  auto busy = rig.engine->capture_expressions({"joy"}, std::move(second));
  ASSERT_FALSE(busy.ok());
  EXPECT_EQ(busy.error().code, Errc::kBusy);
  ASSERT_TRUE(rig.next_frame());
  ASSERT_TRUE(rig.next_frame());
  EXPECT_TRUE(rig.sink->wait([&] {
    const auto& c = rig.sink->captions_locked();
    return !c.empty() && c.back().rfind("[1/2] neutral: look at the camera", 0) == 0;
  })) << "the prompt reaches the sink";
  {
    std::lock_guard lock(m);
    ASSERT_FALSE(progress.empty());
    EXPECT_EQ(progress[0]["stage"], "prepare");
    EXPECT_EQ(progress[0]["step"], "neutral");
    EXPECT_FALSE(done);
  }
  EXPECT_EQ(rig.engine->status_json()["profile"]["state"], "capturing");
  gone.store(true);  // Ctrl-C in guisectl
  EXPECT_TRUE(rig.sink->wait([&] {
    const auto& c = rig.sink->captions_locked();
    return !c.empty() && c.back().empty();
  })) << "the caption is removed";
  EXPECT_EQ(rig.sink->foreign_captions(), 0) << "only the output thread sets captions";
  EXPECT_EQ(rig.engine->status_json()["profile"]["state"], "none");
  EXPECT_FALSE(std::filesystem::exists(dir / "profile.json")) << "nothing is saved";
  std::filesystem::remove_all(dir);
}

TEST(Engine, TheOutputClockNeverWaitsForTheControlThread) {
  Rig rig("mask");
  ASSERT_TRUE(rig.engine);
  ASSERT_TRUE(rig.next_frame());
  // A control thread asks for status while a sink is slow to answer (a PipeWire query, a
  // device ioctl): it is stuck there until the test lets it go.
  rig.sink->hold_status(true);
  std::thread control([&] { (void)rig.engine->status_json(); });
  ASSERT_TRUE(rig.sink->wait([&] { return rig.sink->held_locked() == 1; }));
  // Meanwhile the output clock goes on writing (it repeats the last frame), and a camera
  // frame let through is rendered and written.
  const std::uint64_t writes = rig.sink->writes();
  EXPECT_TRUE(rig.sink->wait([&] { return rig.sink->writes_locked() >= writes + 10; }))
      << "the output waited for the control thread";
  EXPECT_TRUE(rig.next_frame());
  EXPECT_EQ(rig.sink->held(), 1) << "the control thread was still held throughout";
  rig.sink->hold_status(false);
  control.join();
}

}  // namespace
}  // namespace guise::runtime
