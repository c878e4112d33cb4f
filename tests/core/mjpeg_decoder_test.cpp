#include "core/mjpeg_decoder.hpp"

#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace guise {
namespace {

constexpr double kJpegQ95MaxMeanError = 4.0;

TEST(MjpegDecoder, DecodesWhatOpenCvEncoded) {
  cv::Mat img(120, 160, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(img, img, cv::Size(9, 9), 3);
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  MjpegDecoder dec;
  cv::Mat out;
  ASSERT_TRUE(dec.decode(jpeg, out).ok());
  ASSERT_EQ(out.size(), img.size());
  cv::Mat diff;
  cv::absdiff(out, img, diff);
  EXPECT_LT(cv::mean(diff)[0], kJpegQ95MaxMeanError);
  const auto* data = out.data;
  ASSERT_TRUE(dec.decode(jpeg, out).ok());
  EXPECT_EQ(out.data, data) << "decoding the same size again must reuse the buffer";
}

TEST(MjpegDecoder, GarbageIsCorruptNotACrash) {
  std::vector<std::uint8_t> garbage(1000);
  cv::RNG rng(3);
  for (auto& b : garbage) b = static_cast<std::uint8_t>(rng.uniform(0, 256));
  MjpegDecoder dec;
  cv::Mat out;
  auto r = dec.decode(garbage, out);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kCorrupt);
  std::vector<std::uint8_t> empty;
  EXPECT_FALSE(dec.decode(empty, out).ok());
}

}  // namespace
}  // namespace guise
