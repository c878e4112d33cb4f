#include "io/v4l2_source.hpp"

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "io/devices.hpp"
#include "io/v4l2_device.hpp"
#include "support/data.hpp"

namespace guise::io {
namespace {

using namespace std::chrono_literals;

constexpr auto kFrameTimeout = 3000ms;      // generous: the VM guest runs under TCG
constexpr TimestampNs kClockSkewNs = 2'000'000'000;
constexpr double kMinPatternStddev = 10;    // ffmpeg testsrc is colourful, not flat
constexpr int kFramesToRead = 10;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

Spec v4l2(const std::string& target) { return Spec{"v4l2", target, {}}; }

TEST(V4l2Source, MissingDeviceIsNotFoundAndListsCameras) {
  auto s = open_v4l2_source(v4l2("/dev/video-guise-missing"), {});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kNotFound);
  const auto& m = s.error().message;
  EXPECT_TRUE(contains(m, "/dev/video-guise-missing")) << m;
  EXPECT_TRUE(contains(m, "cameras here") || contains(m, "no V4L2 camera")) << m;
}

TEST(V4l2Source, DevNullIsNotAV4l2Device) {
  auto s = open_v4l2_source(v4l2("/dev/null"), {});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  EXPECT_TRUE(contains(s.error().message, "'/dev/null' is not a V4L2 device")) << s.error().message;
}

TEST(V4l2Source, RegularFileIsNotAV4l2Device) {
  const auto path = (test::temp_dir("v4l2_source") / "not-a-camera").string();
  std::ofstream(path) << "hello";
  auto s = open_v4l2_source(v4l2(path), {});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  EXPECT_TRUE(contains(s.error().message, "is not a V4L2 device (it is a regular file)"))
      << s.error().message;
}

TEST(V4l2Source, UnknownCardNameIsNotFound) {
  auto s = open_v4l2_source(v4l2("No Such Camera 4711"), {});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kNotFound);
  EXPECT_TRUE(contains(s.error().message, "no V4L2 device named 'No Such Camera 4711'"))
      << s.error().message;
}

TEST(V4l2Source, FindCameraDeviceNeverReturnsALoopback) {
  const auto cam = find_camera_device();
  if (!cam) GTEST_SKIP() << "no V4L2 camera on this machine";
  for (const auto& d : v4l2::scan_devices()) {
    if (d.path == *cam) {
      EXPECT_FALSE(d.loopback()) << d.describe();
      EXPECT_TRUE(d.capture()) << d.describe();
    }
  }
}

// --- with a real v4l2loopback device fed by a producer (the VM test, tests/e2e/vm/) ---
// GUISE_TEST_LOOPBACK_IN=/dev/videoY: a loopback device some producer (ffmpeg testsrc)
// writes to, so it offers capture. Without it, a loopback labelled "guise-test-in".
std::optional<std::string> fed_loopback() {
  if (const char* env = std::getenv("GUISE_TEST_LOOPBACK_IN"); env && *env) return env;
  return find_loopback_device("guise-test-in");
}

class V4l2SourceLoopback : public ::testing::Test {
 protected:
  void SetUp() override {
    auto dev = fed_loopback();
    if (!dev) GTEST_SKIP() << "no fed v4l2loopback device (set GUISE_TEST_LOOPBACK_IN)";
    path_ = *dev;
    auto s = V4l2Source::open(path_, CaptureRequest{});
    ASSERT_TRUE(s.ok()) << s.error().message;
    source_ = std::move(*s);
  }
  std::string path_;
  std::unique_ptr<V4l2Source> source_;
};

TEST_F(V4l2SourceLoopback, StreamsDecodedFramesWithDriverTimestamps) {
  const SourceInfo info = source_->info();
  ASSERT_GT(info.width, 0);
  ASSERT_GT(info.height, 0);
  EXPECT_TRUE(contains(info.description, path_)) << info.description;
  TimestampNs last_ts = 0;
  std::uint64_t last_seq = 0;
  std::set<double> sums;
  for (int i = 0; i < kFramesToRead; ++i) {
    auto f = source_->read(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << "frame " << i << ": " << f.error().message;
    EXPECT_EQ(f->width(), info.width);
    EXPECT_EQ(f->height(), info.height);
    EXPECT_EQ(f->pixels().type(), CV_8UC3);
    EXPECT_GT(f->timestamp(), last_ts) << "frame " << i;
    EXPECT_LT(std::llabs(monotonic_now_ns() - f->timestamp()), kClockSkewNs) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(f->sequence(), last_seq);
    }
    cv::Scalar mean, stddev;
    cv::meanStdDev(f->pixels(), mean, stddev);
    EXPECT_GT(stddev[0] + stddev[1] + stddev[2], kMinPatternStddev) << "flat frame " << i;
    sums.insert(cv::sum(f->pixels())[0] + cv::sum(f->pixels())[1] * 3 + cv::sum(f->pixels())[2] * 7);
    last_ts = f->timestamp();
    last_seq = f->sequence();
  }
  EXPECT_GT(sums.size(), 1u) << "every frame was identical: the producer's pattern moves";
}

TEST_F(V4l2SourceLoopback, LatestFrameWinsAfterAStall) {
  ASSERT_TRUE(source_->read(kFrameTimeout).ok());
  // Stall the reader while the producer keeps going. The frame read next must be from
  // the end of the stall (newest), not the oldest buffer queued at its start.
  constexpr auto kStall = 1500ms;
  constexpr TimestampNs kFreshNs = 500'000'000;
  std::this_thread::sleep_for(kStall);
  const TimestampNs stall_end = monotonic_now_ns();
  auto f = source_->read(kFrameTimeout);
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_GT(f->timestamp(), stall_end - kFreshNs)
      << "got a frame " << (stall_end - f->timestamp()) / 1000000 << " ms old";
}

TEST_F(V4l2SourceLoopback, InterruptWakesARead) {
  source_->interrupt();
  const auto t0 = std::chrono::steady_clock::now();
  auto f = source_->read(std::chrono::milliseconds(60'000));
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.error().code, Errc::kTimeout);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(30));
  // The next read works normally again.
  EXPECT_TRUE(source_->read(kFrameTimeout).ok());
}

TEST_F(V4l2SourceLoopback, OpensByCardName) {
  std::string card;
  for (const auto& d : v4l2::scan_devices()) {
    if (d.path == path_) card = d.card;
  }
  ASSERT_FALSE(card.empty());
  source_.reset();
  auto s = open_v4l2_source(v4l2(card), CaptureRequest{});
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE(contains((*s)->info().description, path_)) << (*s)->info().description;
  EXPECT_TRUE((*s)->read(kFrameTimeout).ok());
  EXPECT_TRUE((*s)->reopen().ok());  // not lost: a no-op
}

}  // namespace
}  // namespace guise::io
