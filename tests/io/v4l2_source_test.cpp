#include "io/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/devices.hpp"
#include "io/open.hpp"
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

TEST(V4l2Source, AbsentPathIsWaitedForWithOneMessage) {
  std::string waiting;
  auto s = open_source_or_wait("v4l2:/dev/video-guise-absent", {}, {}, &waiting);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE(contains(waiting, "'/dev/video-guise-absent' does not exist yet")) << waiting;
  EXPECT_TRUE(contains((*s)->info().description, "not there yet")) << (*s)->info().description;
  auto frame = (*s)->read(10ms);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().code, Errc::kDeviceLost);
  EXPECT_EQ(frame.error().message, waiting);
  for (int i = 0; i < 2; ++i) {  // the same words every time: the daemon says them once
    auto r = (*s)->reopen();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, Errc::kNotFound);
    EXPECT_EQ(r.error().message, waiting);
  }
  (*s)->interrupt();  // nothing to wake yet; must not crash
}

TEST(V4l2Source, OnlyAnAbsentPathIsWaitedFor) {
  std::string waiting = "stale";
  auto null = open_source_or_wait("v4l2:/dev/null", {}, {}, &waiting);
  ASSERT_FALSE(null.ok());
  EXPECT_EQ(null.error().code, Errc::kUnsupported);
  EXPECT_TRUE(waiting.empty());
  auto named = open_source_or_wait("v4l2:no-such-camera-name", {}, {}, &waiting);
  ASSERT_FALSE(named.ok());
  EXPECT_EQ(named.error().code, Errc::kNotFound);
  EXPECT_TRUE(waiting.empty());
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

// --- a real USB webcam (uvcvideo; the emulated one of tests/e2e/uvc/) ------------------
// GUISE_TEST_WEBCAM=/dev/videoN names it; it offers MJPEG at 640x480 and 1280x720 at 30 and
// 15 fps, YUYV at 640x480 at both and at 1280x720 at 15 only, as USB 2 webcams do. A
// v4l2loopback device that offers capture (guise's own output while guised runs) may sit
// beside it.
TEST(V4l2SourceWebcam, AutoPickAndFormatChoice) {
  const char* env = std::getenv("GUISE_TEST_WEBCAM");
  if (!env || !*env) GTEST_SKIP() << "no webcam named (set GUISE_TEST_WEBCAM=/dev/videoN)";
  const std::string webcam = env;
  // v4l2: is the webcam, never a loopback device
  const auto picked = find_camera_device();
  ASSERT_TRUE(picked.has_value());
  EXPECT_EQ(*picked, webcam);
  struct Case {
    CaptureRequest request;
    std::string mode;
  };
  // 1280x720 at 30: only MJPEG has that rate there (the rate counts before the format
  // order); 640x480 at 15: YUYV, first in the order; 1280x720 as YUYV: its 15 fps
  for (const Case& c : {Case{{1280, 720, 30, std::nullopt}, "1280x720 MJPG 30 fps"},
                        Case{{640, 480, 15, std::nullopt}, "640x480 YUYV 15 fps"},
                        Case{{1280, 720, 30, PixelFormat::kYuyv}, "1280x720 YUYV 15 fps"}}) {
    auto s = open_v4l2_source(v4l2(""), c.request);
    ASSERT_TRUE(s.ok()) << s.error().message;
    const SourceInfo info = (*s)->info();
    EXPECT_TRUE(contains(info.description, webcam)) << info.description;
    EXPECT_TRUE(contains(info.description, c.mode)) << info.description;
    for (int i = 0; i < 3; ++i) {  // decoded frames of that size
      auto f = (*s)->read(kFrameTimeout);
      ASSERT_TRUE(f.ok()) << c.mode << ", frame " << i << ": " << f.error().message;
      EXPECT_EQ(f->width(), info.width);
      EXPECT_EQ(f->height(), info.height);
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
    const cv::Scalar sum = cv::sum(f->pixels());
    sums.insert(sum[0] + sum[1] * 3 + sum[2] * 7);
    last_ts = f->timestamp();
    last_seq = f->sequence();
  }
  EXPECT_GT(sums.size(), 1u) << "every frame was identical: the producer's pattern moves";
}

TEST_F(V4l2SourceLoopback, LatestFrameWinsAfterAStall) {
  ASSERT_TRUE(source_->read(kFrameTimeout).ok());
  // Stall the reader while the producer keeps going, so frames pile up. The read after
  // the stall must take the newest of them: nothing written during the stall may still be
  // queued behind it, so any frame the next (non-blocking) read returns was written after
  // the read was called. Oldest-first reading would return a frame from the stall. This
  // does not depend on how fast the producer runs or how long decoding takes.
  constexpr auto kStall = 1000ms;
  constexpr TimestampNs kTimestampResolutionNs = 1000;  // V4L2 timestamps are timevals
  std::this_thread::sleep_for(kStall);
  const TimestampNs called_at = monotonic_now_ns();
  auto newest = source_->read(kFrameTimeout);
  ASSERT_TRUE(newest.ok()) << newest.error().message;
  EXPECT_LT(newest->timestamp(), called_at) << "the newest frame came from the stall";
  auto next = source_->read(0ms);
  if (next.ok()) {
    EXPECT_GE(next->timestamp(), called_at - kTimestampResolutionNs)
        << "a frame written " << (called_at - next->timestamp()) / 1000 << " us before the "
        << "read was still queued behind the 'newest' one";
  } else {
    EXPECT_EQ(next.error().code, Errc::kTimeout) << next.error().message;
  }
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

// --- MJPEG decoding errors, with a hand-fed idle loopback (GUISE_TEST_LOOPBACK_OUT) ---
std::optional<std::string> idle_loopback() {
  if (const char* env = std::getenv("GUISE_TEST_LOOPBACK_OUT"); env && *env) return env;
  return find_loopback_device("guise-test");
}

// A producer that writes whatever bytes it is given as MJPEG frames.
class MjpegProducer {
 public:
  MjpegProducer(const std::string& path, int w, int h)
      : fd_(::open(path.c_str(), O_RDWR | O_CLOEXEC)) {
    if (!fd_) return;
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    f.fmt.pix.width = static_cast<std::uint32_t>(w);
    f.fmt.pix.height = static_cast<std::uint32_t>(h);
    f.fmt.pix.pixelformat = V4L2_PIX_FMT_MJPEG;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    f.fmt.pix.sizeimage = static_cast<std::uint32_t>(w * h * 2);
    int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
    ok_ = v4l2::xioctl(fd_.get(), VIDIOC_S_FMT, &f) == 0 &&
          v4l2::xioctl(fd_.get(), VIDIOC_STREAMON, &type) == 0;
  }
  bool ok() const { return ok_; }
  bool write(const std::vector<std::uint8_t>& bytes) {
    return ::write(fd_.get(), bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
  }

 private:
  UniqueFd fd_;
  bool ok_ = false;
};

std::vector<std::uint8_t> jpeg(int w, int h, cv::Scalar bgr) {
  std::vector<std::uint8_t> out;
  cv::imencode(".jpg", cv::Mat(h, w, CV_8UC3, bgr), out);
  return out;
}

constexpr double kJpegColourTolerance = 8;

TEST(V4l2SourceMjpeg, CorruptFramesAreReportedAndGoodOnesStillDecode) {
  auto dev = idle_loopback();
  if (!dev) GTEST_SKIP() << "no idle v4l2loopback device (set GUISE_TEST_LOOPBACK_OUT)";
  constexpr int kW = 320, kH = 240;
  MjpegProducer producer(*dev, kW, kH);
  ASSERT_TRUE(producer.ok()) << "cannot set MJPEG output on " << *dev;
  const cv::Scalar colour(200, 60, 30);
  const auto good = jpeg(kW, kH, colour);
  ASSERT_TRUE(producer.write(good));
  CaptureRequest req;
  req.width = kW;
  req.height = kH;
  req.format = PixelFormat::kMjpeg;
  auto source = V4l2Source::open(*dev, req);
  ASSERT_TRUE(source.ok()) << source.error().message;

  const auto expect_good = [&](const char* when) {
    auto f = (*source)->read(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << when << ": " << f.error().message;
    const cv::Scalar mean = cv::mean(f->pixels());
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(mean[c], colour[c], kJpegColourTolerance) << when;
  };
  const auto expect_corrupt = [&](const char* when, const char* words) {
    auto f = (*source)->read(kFrameTimeout);
    ASSERT_FALSE(f.ok()) << when;
    EXPECT_EQ(f.error().code, Errc::kCorrupt) << when << ": " << f.error().message;
    EXPECT_TRUE(contains(f.error().message, words)) << f.error().message;
  };
  ASSERT_TRUE(producer.write(good));
  expect_good("first frame");

  std::vector<std::uint8_t> garbage(4096);
  std::uint32_t state = 12345;  // seeded: the same bytes every run
  for (auto& b : garbage) {
    state = state * 1664525u + 1013904223u;
    b = static_cast<std::uint8_t>(state >> 24);
  }
  ASSERT_TRUE(producer.write(garbage));
  expect_corrupt("garbage", "JPEG");
  ASSERT_TRUE(producer.write(good));
  expect_good("after garbage");

  ASSERT_TRUE(producer.write(jpeg(kW / 2, kH / 2, colour)));
  expect_corrupt("wrong size", "160x120");
  ASSERT_TRUE(producer.write(good));
  expect_good("after wrong size");

  auto truncated = good;
  truncated.resize(good.size() / 3);
  ASSERT_TRUE(producer.write(truncated));
  auto t = (*source)->read(kFrameTimeout);
  // libjpeg-turbo decodes a truncated JPEG with a warning (grey bottom): a usable frame or
  // kCorrupt, never another error.
  if (!t.ok()) {
    EXPECT_EQ(t.error().code, Errc::kCorrupt) << t.error().message;
  }
}

}  // namespace
}  // namespace guise::io
