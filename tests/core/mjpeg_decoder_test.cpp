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

TEST(MjpegDecoder, AFrameCutOffBeforeItsHeaderIsCorrupt) {
  // SOI and a JFIF APP0 segment, nothing else: libjpeg-turbo reads its "header" as 0x0.
  // Found by tests/fuzz/mjpeg_fuzz.cpp (corpus/mjpeg/regress_no_frame_header.jpg).
  const std::vector<std::uint8_t> cut = {0xff, 0xd8, 0xff, 0xe0, 0x00, 0x10, 0x4a, 0x46, 0x49, 0x46,
                                         0x00, 0x01, 0x02, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00};
  MjpegDecoder dec;
  auto size = dec.peek_size(cut);
  ASSERT_FALSE(size.ok()) << size->width << "x" << size->height;
  EXPECT_EQ(size.error().code, Errc::kCorrupt);
  cv::Mat out;
  EXPECT_FALSE(dec.decode(cut, out).ok());
}

TEST(MjpegDecoder, AGoodFrameDecodesAfterACorruptOne) {
  // libjpeg-turbo 2.1 keeps failing on a handle whose header read failed ("Bogus Huffman
  // table definition" for every later frame). Found by tests/fuzz/mjpeg_fuzz.cpp.
  cv::Mat img(48, 64, CV_8UC3, cv::Scalar(40, 120, 200));
  std::vector<std::uint8_t> good;
  ASSERT_TRUE(cv::imencode(".jpg", img, good));
  std::size_t dht = 0;
  for (std::size_t i = 0; i + 1 < good.size(); ++i) {
    if (good[i] == 0xff && good[i + 1] == 0xc4) { dht = i; break; }
  }
  ASSERT_GT(dht, 0u) << "no Huffman table in the encoded frame";
  const std::vector<std::uint8_t> cut(good.begin(), good.begin() + static_cast<long>(dht) + 10);
  MjpegDecoder dec;
  cv::Mat out;
  ASSERT_TRUE(dec.decode(good, out).ok());
  EXPECT_FALSE(dec.decode(cut, out).ok());
  auto again = dec.decode(good, out);
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(out.size(), img.size());
  EXPECT_TRUE(dec.peek_size(good).ok());
}

}  // namespace
}  // namespace guise
