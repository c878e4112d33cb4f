#include "io/v4l2_sink.hpp"

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "io/devices.hpp"
#include "io/v4l2_device.hpp"
#include "io/v4l2_source.hpp"
#include "support/data.hpp"

namespace guise::io {
namespace {

using namespace std::chrono_literals;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

OutputFormat fmt(int w, int h, PixelFormat p = PixelFormat::kYuyv, int fps = 30) {
  OutputFormat f;
  f.width = w;
  f.height = h;
  f.pixel_format = p;
  f.fps = fps;
  return f;
}

Spec v4l2(const std::string& target) { return Spec{"v4l2", target, {}}; }

constexpr const char* kModprobeHint = "modprobe v4l2loopback exclusive_caps=1 card_label=guise";

TEST(V4l2SinkFormat, AcceptsEvenYuyvAndI420) {
  EXPECT_TRUE(validate_output_format(fmt(1280, 720)).ok());
  EXPECT_TRUE(validate_output_format(fmt(640, 480, PixelFormat::kI420)).ok());
}

TEST(V4l2SinkFormat, RefusesOddOrEmptySizes) {
  for (auto [w, h] : {std::pair{641, 480}, {640, 481}, {0, 480}, {640, -2}}) {
    auto r = validate_output_format(fmt(w, h));
    ASSERT_FALSE(r.ok()) << w << "x" << h;
    EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
    EXPECT_TRUE(contains(r.error().message, "even")) << r.error().message;
  }
}

TEST(V4l2SinkFormat, RefusesOtherPixelFormatsAndRates) {
  for (auto p : {PixelFormat::kMjpeg, PixelFormat::kNv12, PixelFormat::kBgr24}) {
    auto r = validate_output_format(fmt(640, 480, p));
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
    EXPECT_TRUE(contains(r.error().message, "use yuyv")) << r.error().message;
  }
  EXPECT_FALSE(validate_output_format(fmt(640, 480, PixelFormat::kYuyv, 0)).ok());
}

TEST(V4l2Sink, OddSizeIsRefusedBeforeTheDeviceIsTouched) {
  auto s = open_v4l2_sink(v4l2("/dev/video-guise-missing"), fmt(1279, 720));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kInvalidArgument);
}

TEST(V4l2Sink, DevNullIsNotALoopbackDevice) {
  auto s = open_v4l2_sink(v4l2("/dev/null"), fmt(640, 480));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  const auto& m = s.error().message;
  EXPECT_TRUE(contains(m, "'/dev/null' is not a v4l2loopback device")) << m;
  EXPECT_TRUE(contains(m, kModprobeHint)) << m;
  EXPECT_TRUE(contains(m, "config/")) << m;
}

TEST(V4l2Sink, RegularFileIsNotALoopbackDevice) {
  const auto path = (test::temp_dir("v4l2_sink") / "frames.yuv").string();
  std::ofstream(path) << "";
  auto s = open_v4l2_sink(v4l2(path), fmt(640, 480));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  EXPECT_TRUE(contains(s.error().message, "is not a v4l2loopback device")) << s.error().message;
  EXPECT_TRUE(contains(s.error().message, kModprobeHint)) << s.error().message;
}

TEST(V4l2Sink, MissingDeviceOrLabelIsNotFound) {
  auto by_path = open_v4l2_sink(v4l2("/dev/video-guise-missing"), fmt(640, 480));
  ASSERT_FALSE(by_path.ok());
  EXPECT_EQ(by_path.error().code, Errc::kNotFound);
  EXPECT_TRUE(contains(by_path.error().message, kModprobeHint)) << by_path.error().message;
  auto by_label = open_v4l2_sink(v4l2("no-such-label-4711"), fmt(640, 480));
  ASSERT_FALSE(by_label.ok());
  EXPECT_EQ(by_label.error().code, Errc::kNotFound);
  EXPECT_TRUE(contains(by_label.error().message, "labelled 'no-such-label-4711'"))
      << by_label.error().message;
}

TEST(V4l2Sink, RealCameraIsNotALoopbackDevice) {
  const auto cam = find_camera_device();
  if (!cam) GTEST_SKIP() << "no V4L2 camera on this machine";
  auto s = open_v4l2_sink(v4l2(*cam), fmt(640, 480));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  EXPECT_TRUE(contains(s.error().message, kModprobeHint)) << s.error().message;
}

// --- with real v4l2loopback devices (the VM test, tests/e2e/vm/) ---
// GUISE_TEST_LOOPBACK_OUT=/dev/videoX: an exclusive_caps=1 loopback device nobody feeds
// (without it, one labelled "guise-test"). GUISE_TEST_LOOPBACK_IN: one a producer feeds.
std::optional<std::string> idle_loopback() {
  if (const char* env = std::getenv("GUISE_TEST_LOOPBACK_OUT"); env && *env) return env;
  return find_loopback_device("guise-test");
}

// Fills a RenderedFrame through its pool buffer: tests hold no RenderKey.
RenderedFrame solid_frame(BufferPool& pool, cv::Scalar bgr, std::uint64_t seq) {
  auto ref = pool.acquire();
  EXPECT_TRUE(ref.has_value());
  ref->mat().setTo(bgr);
  return RenderedFrame(std::move(*ref), seq, monotonic_now_ns());
}

class V4l2SinkLoopback : public ::testing::TestWithParam<PixelFormat> {
 protected:
  void SetUp() override {
    auto dev = idle_loopback();
    if (!dev) GTEST_SKIP() << "no idle v4l2loopback device (set GUISE_TEST_LOOPBACK_OUT)";
    path_ = *dev;
  }
  std::string path_;
};

// What goes in as BGR comes back out of the device as BGR through YUYV/I420 (BT.601
// limited range both ways): a few levels of rounding.
constexpr double kRoundTripTolerance = 6;
constexpr int kReadAttempts = 20;

TEST_P(V4l2SinkLoopback, FramesWrittenComeBackFromTheDevice) {
  const OutputFormat format = fmt(320, 240, GetParam(), 30);
  auto sink = V4l2Sink::open(path_, format);
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_TRUE(contains((*sink)->description(), path_));
  BufferPool pool(format.width, format.height, CV_8UC3, 2);
  const cv::Scalar colour(40, 120, 200);  // B, G, R
  ASSERT_TRUE((*sink)->write(solid_frame(pool, colour, 0)).ok());

  // The first write turned the exclusive_caps device into a camera; keep feeding it at
  // the configured rate (the daemon's output thread does the same) while we read.
  std::atomic<bool> stop{false};
  std::atomic<int> write_errors{0};
  std::thread producer([&] {
    for (std::uint64_t seq = 1; !stop; ++seq) {
      if (!(*sink)->write(solid_frame(pool, colour, seq)).ok()) ++write_errors;
      std::this_thread::sleep_for(std::chrono::milliseconds(1000 / format.fps));
    }
  });
  auto source = V4l2Source::open(path_, CaptureRequest{format.width, format.height, 30.0, {}});
  ASSERT_TRUE(source.ok()) << source.error().message;
  EXPECT_EQ((*source)->info().width, format.width);
  EXPECT_EQ((*source)->info().height, format.height);
  int good = 0;
  for (int i = 0; i < kReadAttempts && good < 5; ++i) {
    auto f = (*source)->read(3000ms);
    if (!f.ok()) {
      ADD_FAILURE() << f.error().message;
      continue;
    }
    const cv::Scalar mean = cv::mean(f->pixels());
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(mean[c], colour[c], kRoundTripTolerance) << c;
    ++good;
  }
  stop = true;
  producer.join();
  EXPECT_EQ(good, 5);
  EXPECT_EQ(write_errors.load(), 0);
}

INSTANTIATE_TEST_SUITE_P(Formats, V4l2SinkLoopback,
                         ::testing::Values(PixelFormat::kYuyv, PixelFormat::kI420),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(V4l2SinkLoopbackRules, SinkCanBeOpenedAgainAfterItClosed) {
  auto dev = idle_loopback();
  if (!dev) GTEST_SKIP() << "no idle v4l2loopback device (set GUISE_TEST_LOOPBACK_OUT)";
  BufferPool pool(320, 240, CV_8UC3, 1);
  for (int round = 0; round < 2; ++round) {  // a daemon restart
    auto sink = V4l2Sink::open(*dev, fmt(320, 240));
    ASSERT_TRUE(sink.ok()) << "round " << round << ": " << sink.error().message;
    EXPECT_TRUE((*sink)->write(solid_frame(pool, cv::Scalar(0, 0, 0), 0)).ok());
  }
}

TEST(V4l2SinkLoopbackRules, IdleExclusiveLoopbackIsNotACamera) {
  auto dev = idle_loopback();
  if (!dev) GTEST_SKIP() << "no idle v4l2loopback device (set GUISE_TEST_LOOPBACK_OUT)";
  auto s = open_v4l2_source(v4l2(*dev), CaptureRequest{});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kUnsupported);
  EXPECT_TRUE(contains(s.error().message, "offers only video output")) << s.error().message;
}

TEST(V4l2SinkLoopbackRules, LoopbackAlreadyFedIsBusy) {
  const char* env = std::getenv("GUISE_TEST_LOOPBACK_IN");
  if (!env || !*env) GTEST_SKIP() << "no fed v4l2loopback device (set GUISE_TEST_LOOPBACK_IN)";
  auto s = open_v4l2_sink(v4l2(env), fmt(640, 480));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kBusy);
  EXPECT_TRUE(contains(s.error().message, "another program is already feeding"))
      << s.error().message;
}

TEST(V4l2SinkLoopbackRules, FindsLoopbackByLabel) {
  auto dev = idle_loopback();
  if (!dev) GTEST_SKIP() << "no idle v4l2loopback device (set GUISE_TEST_LOOPBACK_OUT)";
  std::string card;
  for (const auto& d : v4l2::scan_devices()) {
    if (d.path == *dev) card = d.card;
  }
  ASSERT_FALSE(card.empty());
  EXPECT_EQ(find_loopback_device(card), *dev);
  auto sink = open_v4l2_sink(v4l2(card), fmt(320, 240));
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_TRUE(contains((*sink)->description(), *dev)) << (*sink)->description();
  EXPECT_NE(find_camera_device(), std::optional<std::string>(*dev));
}

}  // namespace
}  // namespace guise::io
