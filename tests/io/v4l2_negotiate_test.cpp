#include "io/v4l2_negotiate.hpp"

#include <linux/videodev2.h>

#include <vector>

#include <gtest/gtest.h>

namespace guise::io {
namespace {

constexpr std::uint32_t kYuyv = V4L2_PIX_FMT_YUYV;
constexpr std::uint32_t kMjpg = V4L2_PIX_FMT_MJPEG;
constexpr std::uint32_t kNv12 = V4L2_PIX_FMT_NV12;

CaptureRequest request(int w, int h, double fps, std::optional<PixelFormat> f = std::nullopt) {
  CaptureRequest r;
  r.width = w;
  r.height = h;
  r.fps = fps;
  r.format = f;
  return r;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// A typical UVC webcam: YUYV is slow at high resolution, MJPEG is not.
const std::vector<OfferedMode> kWebcam = {
    {kYuyv, 640, 480, 30},  {kYuyv, 640, 480, 15},   {kYuyv, 1280, 720, 10},
    {kMjpg, 640, 480, 30},  {kMjpg, 1280, 720, 30},  {kMjpg, 1920, 1080, 30},
    {kNv12, 640, 480, 30},
};

TEST(V4l2Negotiate, ExactMatchIsValidAndPrefersYuyv) {
  const auto n = negotiate_capture(kWebcam, request(640, 480, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kValid);
  EXPECT_EQ(n.mode, (OfferedMode{kYuyv, 640, 480, 30}));
  EXPECT_EQ(n.format, PixelFormat::kYuyv);
  EXPECT_TRUE(n.reason.empty());
}

TEST(V4l2Negotiate, AutoOrderIsYuyvThenMjpegThenNv12) {
  const std::vector<OfferedMode> mjpg_nv12 = {{kNv12, 640, 480, 30}, {kMjpg, 640, 480, 30}};
  EXPECT_EQ(negotiate_capture(mjpg_nv12, request(640, 480, 30)).format, PixelFormat::kMjpeg);
  const std::vector<OfferedMode> nv12 = {{kNv12, 640, 480, 30}};
  const auto n = negotiate_capture(nv12, request(640, 480, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kValid);
  EXPECT_EQ(n.format, PixelFormat::kNv12);
}

TEST(V4l2Negotiate, FormatThatKeepsTheFrameRateWinsOverOrder) {
  // YUYV offers 1280x720 only at 10 fps; MJPEG gives it at 30.
  const auto n = negotiate_capture(kWebcam, request(1280, 720, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kValid);
  EXPECT_EQ(n.mode, (OfferedMode{kMjpg, 1280, 720, 30}));
}

TEST(V4l2Negotiate, RequestedFormatNarrowsTheChoice) {
  const auto n = negotiate_capture(kWebcam, request(1280, 720, 30, PixelFormat::kYuyv));
  EXPECT_EQ(n.status, NegotiationStatus::kAdjusted);
  EXPECT_EQ(n.mode, (OfferedMode{kYuyv, 1280, 720, 10}));
  EXPECT_TRUE(contains(n.reason, "10 fps instead of 30")) << n.reason;
}

TEST(V4l2Negotiate, SizeIsAdjustedToTheClosest) {
  const std::vector<OfferedMode> offered = {{kYuyv, 640, 480, 30}, {kYuyv, 1920, 1080, 30}};
  const auto n = negotiate_capture(offered, request(1280, 720, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kAdjusted);
  EXPECT_EQ(n.mode.width, 640);  // |640-1280|+|480-720| = 880 < 640+360
  EXPECT_TRUE(contains(n.reason, "size 640x480 instead of 1280x720")) << n.reason;
}

TEST(V4l2Negotiate, FasterRateBeatsSlowerRate) {
  const std::vector<OfferedMode> offered = {{kYuyv, 640, 480, 25}, {kYuyv, 640, 480, 60},
                                            {kYuyv, 640, 480, 15}};
  const auto n = negotiate_capture(offered, request(640, 480, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kAdjusted);
  EXPECT_DOUBLE_EQ(n.mode.fps, 60);
}

TEST(V4l2Negotiate, NtscRateCountsAsTheRequest) {
  const std::vector<OfferedMode> offered = {{kYuyv, 640, 480, 30000.0 / 1001}};
  EXPECT_EQ(negotiate_capture(offered, request(640, 480, 30)).status, NegotiationStatus::kValid);
}

TEST(V4l2Negotiate, RequestedFormatNotOfferedIsInvalid) {
  const std::vector<OfferedMode> offered = {{kYuyv, 640, 480, 30}, {kMjpg, 640, 480, 30}};
  const auto n = negotiate_capture(offered, request(640, 480, 30, PixelFormat::kNv12));
  EXPECT_EQ(n.status, NegotiationStatus::kInvalid);
  EXPECT_TRUE(contains(n.reason, "does not offer nv12")) << n.reason;
  EXPECT_TRUE(contains(n.reason, "YUYV, MJPG")) << n.reason;
}

TEST(V4l2Negotiate, OnlyUndecodableFormatsIsInvalid) {
  const std::vector<OfferedMode> offered = {{V4L2_PIX_FMT_H264, 1920, 1080, 30},
                                            {V4L2_PIX_FMT_SRGGB10, 1920, 1080, 30}};
  const auto n = negotiate_capture(offered, request(1280, 720, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kInvalid);
  EXPECT_TRUE(contains(n.reason, "no format guise can decode")) << n.reason;
  EXPECT_TRUE(contains(n.reason, "H264")) << n.reason;
}

TEST(V4l2Negotiate, UndecodableRequestedFormatIsInvalid) {
  const auto n = negotiate_capture(kWebcam, request(640, 480, 30, PixelFormat::kBgr24));
  EXPECT_EQ(n.status, NegotiationStatus::kInvalid);
  EXPECT_TRUE(contains(n.reason, "cannot capture bgr24")) << n.reason;
}

TEST(V4l2Negotiate, I420IsTheLastResort) {
  const std::vector<OfferedMode> offered = {{V4L2_PIX_FMT_YUV420, 640, 480, 30},
                                            {kNv12, 640, 480, 30}};
  EXPECT_EQ(negotiate_capture(offered, request(640, 480, 30)).format, PixelFormat::kNv12);
  const std::vector<OfferedMode> i420 = {{V4L2_PIX_FMT_YUV420, 640, 480, 30}};
  EXPECT_EQ(negotiate_capture(i420, request(640, 480, 30)).format, PixelFormat::kI420);
}

TEST(V4l2Negotiate, NothingOfferedOrBadRequestIsInvalid) {
  EXPECT_EQ(negotiate_capture({}, request(640, 480, 30)).status, NegotiationStatus::kInvalid);
  const auto n = negotiate_capture(kWebcam, request(0, 480, 30));
  EXPECT_EQ(n.status, NegotiationStatus::kInvalid);
  EXPECT_TRUE(contains(n.reason, "must be positive")) << n.reason;
  EXPECT_EQ(negotiate_capture(kWebcam, request(640, 480, 0)).status, NegotiationStatus::kInvalid);
}

TEST(V4l2Negotiate, DescribesModes) {
  EXPECT_EQ(describe_mode({kMjpg, 1280, 720, 30}), "MJPG 1280x720 30 fps");
  EXPECT_EQ(describe_mode({kYuyv, 640, 480, 30000.0 / 1001}), "YUYV 640x480 29.97 fps");
}

}  // namespace
}  // namespace guise::io
