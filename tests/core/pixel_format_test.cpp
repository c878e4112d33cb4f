#include "core/pixel_format.hpp"

#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace guise {
namespace {

// BT.601 limited range in 8-bit integers plus 2x2 chroma subsampling of a smooth gradient:
// a round trip is off by a few levels (a wrong matrix or plane order is off by tens).
constexpr double kRoundTripMaxMeanError = 3.5;

cv::Mat test_pattern(int w, int h) {
  // Smooth colour (chroma is subsampled): random colours at 4x3 knots, interpolated.
  cv::Mat knots(3, 4, CV_8UC3), img;
  cv::RNG rng(1234);
  rng.fill(knots, cv::RNG::UNIFORM, 0, 256);
  cv::resize(knots, img, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
  return img;
}

double mean_abs_diff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2]) / 3;
}

TEST(PixelFormat, YuyvRoundTripsThroughOpenCv) {
  const cv::Mat bgr = test_pattern(64, 48);
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, 64, 48));
  cv::Mat scratch;
  bgr_to_yuyv(bgr, yuyv, scratch);
  cv::Mat back;
  ASSERT_TRUE(raw_to_bgr(PixelFormat::kYuyv, yuyv, 64, 48, back));
  EXPECT_LT(mean_abs_diff(back, bgr), kRoundTripMaxMeanError);
}

TEST(PixelFormat, I420RoundTripsThroughOpenCv) {
  const cv::Mat bgr = test_pattern(64, 48);
  std::vector<std::uint8_t> i420(frame_bytes(PixelFormat::kI420, 64, 48));
  bgr_to_i420(bgr, i420);
  cv::Mat back;
  ASSERT_TRUE(raw_to_bgr(PixelFormat::kI420, i420, 64, 48, back));
  EXPECT_LT(mean_abs_diff(back, bgr), kRoundTripMaxMeanError);
}

TEST(PixelFormat, YuyvUsesLimitedRangeLuma) {
  cv::Mat black(2, 2, CV_8UC3, cv::Scalar(0, 0, 0)), white(2, 2, CV_8UC3, cv::Scalar::all(255));
  std::vector<std::uint8_t> out(frame_bytes(PixelFormat::kYuyv, 2, 2));
  cv::Mat scratch;
  bgr_to_yuyv(black, out, scratch);
  EXPECT_EQ(out[0], 16);
  EXPECT_EQ(out[1], 128);
  bgr_to_yuyv(white, out, scratch);
  EXPECT_EQ(out[0], 235);
}

TEST(PixelFormat, FourccAndNames) {
  EXPECT_EQ(fourcc_string(to_fourcc(PixelFormat::kYuyv)), "YUYV");
  EXPECT_EQ(fourcc_string(to_fourcc(PixelFormat::kMjpeg)), "MJPG");
  EXPECT_EQ(from_fourcc(to_fourcc(PixelFormat::kNv12)), PixelFormat::kNv12);
  EXPECT_EQ(*parse_pixel_format("i420"), PixelFormat::kI420);
  const auto bad = parse_pixel_format("rgb565");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("'rgb565' is not a pixel format: use one of bgr24"),
            std::string::npos) << bad.error().message;
  EXPECT_EQ(frame_bytes(PixelFormat::kI420, 1280, 720), 1280u * 720 * 3 / 2);
}

TEST(PixelFormat, ShortBufferIsRefused) {
  std::vector<std::uint8_t> tiny(10);
  cv::Mat out;
  EXPECT_FALSE(raw_to_bgr(PixelFormat::kYuyv, tiny, 64, 48, out));
  EXPECT_FALSE(raw_to_bgr(PixelFormat::kMjpeg, tiny, 64, 48, out));
}

}  // namespace
}  // namespace guise
