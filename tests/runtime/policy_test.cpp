// The engine's policies, played through at chosen times: the camera's stall and reopen
// timing, the output clock's schedule, the latest-frame slot, and the config -> settings
// mapping of start-up and reload. No thread sleeps here.
#include <atomic>
#include <thread>

#include <gtest/gtest.h>

#include "runtime/camera_watch.hpp"
#include "runtime/clock.hpp"
#include "runtime/latest_slot.hpp"
#include "runtime/settings.hpp"
#include "support/options.hpp"

namespace guise::runtime {
namespace {

using namespace std::chrono_literals;
using Step = CameraWatch::Step;

constexpr TimestampNs kMs = 1'000'000;
constexpr TimestampNs kT0 = 1'000 * kMs;  // any start time

CameraWatch::Options watch_options() {
  return {.stall_ns = 1000 * kMs, .reopen_ns = 500 * kMs, .restart_after_stalls = 3};
}

TEST(CameraWatch, AStallIsSaidAfterStallTimeoutAndTheDeviceRestartsAfterThreeTimesThat) {
  CameraWatch w(watch_options(), kT0);
  w.frame(kT0 + 100 * kMs);
  // Reads that time out within stall_timeout of the last frame are nothing.
  auto t = w.timed_out(kT0 + 1100 * kMs);
  EXPECT_FALSE(t.stalled);
  EXPECT_EQ(w.next(kT0 + 1100 * kMs), Step::kRead);
  t = w.timed_out(kT0 + 1101 * kMs);
  EXPECT_TRUE(t.stalled);
  EXPECT_FALSE(t.restart);
  EXPECT_EQ(w.next(kT0 + 1101 * kMs), Step::kRead) << "a stall keeps reading";
  t = w.timed_out(kT0 + 3100 * kMs);
  EXPECT_TRUE(t.stalled);
  EXPECT_FALSE(t.restart) << "exactly three stall timeouts is not yet more than that";
  t = w.timed_out(kT0 + 3101 * kMs);
  EXPECT_TRUE(t.restart);
  EXPECT_TRUE(w.away());
  EXPECT_EQ(w.next(kT0 + 3101 * kMs), Step::kRestart) << "restarted at once, not after a wait";
}

TEST(CameraWatch, AFrameEndsTheStall) {
  CameraWatch w(watch_options(), kT0);
  EXPECT_TRUE(w.timed_out(kT0 + 1500 * kMs).stalled);
  w.frame(kT0 + 1600 * kMs);
  EXPECT_FALSE(w.timed_out(kT0 + 2500 * kMs).stalled);
  EXPECT_TRUE(w.timed_out(kT0 + 2700 * kMs).stalled);
}

TEST(CameraWatch, ALostDeviceIsReopenedAfterTheIntervalAndRetriedEveryInterval) {
  CameraWatch w(watch_options(), kT0);
  w.lost(kT0 + 200 * kMs);
  EXPECT_TRUE(w.away());
  EXPECT_EQ(w.next(kT0 + 200 * kMs), Step::kWait);
  EXPECT_EQ(w.next(kT0 + 699 * kMs), Step::kWait);
  EXPECT_EQ(w.reopen_at(), kT0 + 700 * kMs);
  EXPECT_EQ(w.next(kT0 + 700 * kMs), Step::kReopen) << "lost: reopened, not restarted";
  // Each failure waits another interval, counted from the failure.
  w.reopen_failed(kT0 + 730 * kMs);
  EXPECT_EQ(w.next(kT0 + 1229 * kMs), Step::kWait);
  EXPECT_EQ(w.next(kT0 + 1230 * kMs), Step::kReopen);
  w.reopen_failed(kT0 + 1240 * kMs);
  EXPECT_EQ(w.reopen_at(), kT0 + 1740 * kMs);
  w.reopened(kT0 + 1750 * kMs);
  EXPECT_FALSE(w.away());
  EXPECT_EQ(w.next(kT0 + 1750 * kMs), Step::kRead);
  // The reopen counts as a frame: the stall clock starts again from it.
  EXPECT_FALSE(w.timed_out(kT0 + 2700 * kMs).stalled);
  EXPECT_TRUE(w.timed_out(kT0 + 2751 * kMs).stalled);
}

TEST(CameraWatch, AFailedRestartIsRetriedAsARestart) {
  CameraWatch w(watch_options(), kT0);
  ASSERT_TRUE(w.timed_out(kT0 + 3001 * kMs).restart);
  w.reopen_failed(kT0 + 3002 * kMs);
  EXPECT_EQ(w.next(kT0 + 3100 * kMs), Step::kWait);
  EXPECT_EQ(w.next(kT0 + 3502 * kMs), Step::kRestart);
  w.reopened(kT0 + 3510 * kMs);
  // A later loss is a plain reopen again.
  w.lost(kT0 + 4000 * kMs);
  EXPECT_EQ(w.next(kT0 + 4500 * kMs), Step::kReopen);
}

TEST(OutputTicks, OnTimeTicksFollowThePeriodFromTheFirst) {
  OutputTicks ticks(33 * kMs, kT0);
  EXPECT_EQ(ticks.next(), kT0);
  EXPECT_EQ(ticks.advance(kT0 + 2 * kMs), 0u);
  EXPECT_EQ(ticks.next(), kT0 + 33 * kMs);
  // Late by up to a period: no skip, the schedule keeps its phase (no drift).
  EXPECT_EQ(ticks.advance(kT0 + 33 * kMs + 60 * kMs), 0u);
  EXPECT_EQ(ticks.next(), kT0 + 66 * kMs);
}

TEST(OutputTicks, FarBehindSkipsTheMissedTicksAndCountsThem) {
  OutputTicks ticks(10 * kMs, kT0);
  // The work of the first tick ended 105 ms late (a suspend): the ticks at 10..100 ms are
  // not written in a burst; the next is one period after now.
  EXPECT_EQ(ticks.advance(kT0 + 105 * kMs), 9u);
  EXPECT_EQ(ticks.next(), kT0 + 115 * kMs);
  EXPECT_EQ(ticks.advance(kT0 + 116 * kMs), 0u);
  EXPECT_EQ(ticks.next(), kT0 + 125 * kMs);
}

TEST(LatestSlot, ANewValueReplacesAnUntakenOneAndSaysSo) {
  LatestSlot<int> slot;
  EXPECT_FALSE(slot.put(1));
  EXPECT_TRUE(slot.put(2)) << "1 was never taken: dropped";
  EXPECT_TRUE(slot.put(3));
  auto v = slot.take(0ms);
  ASSERT_TRUE(v);
  EXPECT_EQ(*v, 3) << "the latest wins";
  slot.done();
  EXPECT_FALSE(slot.take(0ms)) << "taken once";
  EXPECT_FALSE(slot.put(4)) << "the slot was empty: nothing dropped";
  EXPECT_EQ(slot.peek(), 4);
  EXPECT_EQ(slot.peek(), 4) << "peek leaves the value";
}

TEST(LatestSlot, WakeEndsAWaitingTakeWithoutAValue) {
  LatestSlot<int> slot;
  std::atomic<bool> returned{false};
  std::optional<int> got = 7;
  std::thread consumer([&] {
    got = slot.take(std::chrono::hours(1));
    returned = true;
  });
  slot.wake();
  consumer.join();  // would wait an hour if wake() did not end the take
  EXPECT_TRUE(returned);
  EXPECT_FALSE(got);
}

TEST(LatestSlot, ClearAndWaitIdleWaitsForTheConsumerToLetGo) {
  LatestSlot<int> slot;
  slot.put(1);
  ASSERT_TRUE(slot.take(0ms));  // held
  slot.put(2);                  // untaken
  std::atomic<bool> idle{false};
  std::thread producer([&] {
    slot.clear_and_wait_idle([] { return false; });
    idle = true;
  });
  // The producer cannot be idle while the value is held; giving it back lets it go on.
  EXPECT_FALSE(idle.load());
  slot.done();
  producer.join();
  EXPECT_TRUE(idle);
  EXPECT_FALSE(slot.take(0ms)) << "the untaken value was dropped";
}

TEST(LatestSlot, ClearAndWaitIdleGivesUpWhenAsked) {
  LatestSlot<int> slot;
  slot.put(1);
  ASSERT_TRUE(slot.take(0ms));  // held, never given back
  int asked = 0;
  slot.clear_and_wait_idle([&] { return ++asked >= 2; });
  EXPECT_GE(asked, 2);
}

TEST(RuntimeSettings, TheConfigReachesThePipelineSettings) {
  config::Config c;
  c.output.width = 640;
  c.output.height = 360;
  c.output.fps = 25;
  c.output.format = PixelFormat::kI420;
  c.render.background = "#102030";
  c.render.framing = Framing::kLetterbox;
  c.avatar.name = "robot";
  c.avatar.directory = "/tmp/avatars";
  c.transfer.alpha = 0.25;
  c.transfer.pose_damping = 0.5;
  c.tracking.smoothing = 2.0;
  c.tracking.smoothing_beta = 10.0;
  c.tracking.switch_area_ratio = 2.0;
  c.tracking.switch_checks = 3;
  c.render.texture_weight = 0.5;
  auto s = pipeline_settings(c);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->output.width, 640);
  EXPECT_EQ(s->output.height, 360);
  EXPECT_EQ(s->output.fps, 25);
  EXPECT_EQ(s->output.pixel_format, PixelFormat::kI420);
  EXPECT_EQ(s->framing, Framing::kLetterbox);
  EXPECT_EQ(s->avatar, "robot");
  EXPECT_EQ(s->avatar_dir, "/tmp/avatars");
  EXPECT_FLOAT_EQ(s->alpha, 0.25f);
  EXPECT_FLOAT_EQ(s->pose_damping, 0.5f);
  EXPECT_FLOAT_EQ(s->smoothing_hz, 2.f);
  EXPECT_FLOAT_EQ(s->smoothing_beta, 10.f);
  EXPECT_FLOAT_EQ(s->switch_area_ratio, 2.f);
  EXPECT_EQ(s->switch_checks, 3);
  EXPECT_FLOAT_EQ(s->texture_weight, 0.5f);
  // A colour also fills the letterbox bars (BGR).
  EXPECT_EQ(s->background, cv::Scalar(0x30, 0x20, 0x10));
  EXPECT_EQ(s->background_override.mode, avatar::BackgroundMode::kColour);
}

TEST(RuntimeSettings, ABadBackgroundIsRefusedWithItsKey) {
  config::Config c;
  c.render.background = "/nonexistent/backdrop.png";
  auto s = pipeline_settings(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("render.background"), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find("/nonexistent/backdrop.png"), std::string::npos)
      << s.error().message;
}

TEST(RuntimeSettings, AReloadChangesWhatTheFileChangedAndKeepsWhatWasSetLive) {
  config::Config before, live, after;
  // Set live while running (guisectl set): alpha and mouth.
  live.transfer.alpha = 0.5;
  live.render.mouth = MouthMode::kSynthetic;
  // The file now changes smoothing and alpha, and leaves mouth as it was.
  after.tracking.smoothing = 3.0;
  after.transfer.alpha = 0.1;
  const config::Config next = merge_reload(live, before, after);
  EXPECT_DOUBLE_EQ(next.tracking.smoothing, 3.0);
  EXPECT_DOUBLE_EQ(next.transfer.alpha, 0.1) << "the file changed it: the file wins";
  EXPECT_EQ(next.render.mouth, MouthMode::kSynthetic) << "the file did not change it: kept";
  // Restart-only keys are never applied live, only named.
  after.output.width = 640;
  after.camera.fps = 15;
  EXPECT_EQ(merge_reload(live, before, after).output.width, live.output.width);
  EXPECT_EQ(changed_restart_keys(before, after),
            (std::vector<std::string>{"camera.fps", "output.width"}));
  EXPECT_TRUE(changed_restart_keys(before, before).empty());
}

TEST(RuntimeSettings, EveryLiveKeyIsShownAndAnUnknownOneNamesTheLiveOnes) {
  config::Config c;
  c.transfer.alpha = 0.125;
  for (const std::string& key : live_setting_keys()) {
    EXPECT_TRUE(get_live_setting(c, key).ok()) << key;
  }
  EXPECT_EQ(*get_live_setting(c, "alpha"), "0.125");
  auto bad = get_live_setting(c, "camera.fps");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, Errc::kNotFound);
  EXPECT_NE(bad.error().message.find("alpha, log_level, mouth"), std::string::npos)
      << bad.error().message;
}

TEST(CameraWatch, OptionsNeedAStallTimeAndAReopenCount) {
  using O = CameraWatch::Options;
  ASSERT_TRUE(O{}.validate().ok());
  guise::test::expect_refused(O{}, [](O& o) { o.stall_ns = 0; }, "stall_ns");
  guise::test::expect_refused(O{}, [](O& o) { o.reopen_ns = -1; }, "reopen_ns");
  guise::test::expect_refused(O{}, [](O& o) { o.restart_after_stalls = 0; }, "restart_after_stalls");
}

}  // namespace
}  // namespace guise::runtime
