#include "track/detector.hpp"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "track_support.hpp"

namespace guise::track {
namespace {

// The clip as in a dim room: a tone curve crushing the shadows, half the gain and the
// sensor's noise (sigma 3). Seeded.
cv::Mat dim(const cv::Mat& gray, std::uint64_t seed) {
  cv::Mat lut(1, 256, CV_8UC1), out;
  for (int v = 0; v < 256; ++v) {
    lut.at<std::uint8_t>(v) =
        cv::saturate_cast<std::uint8_t>(0.5f * 255.f * std::pow(static_cast<float>(v) / 255.f, 2.2f));
  }
  cv::LUT(gray, lut, out);
  cv::Mat noise(out.size(), CV_16SC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 3.0);
  cv::add(out, noise, out, cv::noArray(), CV_8UC1);
  return out;
}

// docs/tracking.md, "Faces unlike the training set": on these 12 frames HOG alone finds
// the face on 2; with the equalised second search on 11.
TEST(Detector, FindsTheFaceInDimFrames) {
  const std::vector<cv::Mat> frames = test::carphone_gray();
  ASSERT_EQ(frames.size(), 120u);
  Detector det;
  int found = 0, n = 0;
  for (std::size_t i = 0; i < frames.size(); i += 10, ++n) {
    const std::vector<cv::Rect> boxes = det.detect(dim(frames[i], i));
    if (boxes.empty()) continue;
    // On the face: the box of the undimmed frame overlaps it.
    const std::vector<cv::Rect> lit = det.detect(frames[i]);
    if (!lit.empty() && (boxes.front() & lit.front()).area() > lit.front().area() / 2) ++found;
  }
  EXPECT_GE(found, n - 2) << found << " of " << n;
}

TEST(Detector, AFlatDarkFrameHasNoFace) {
  const cv::Mat dark(480, 640, CV_8UC1, cv::Scalar(20));
  Detector det;
  EXPECT_TRUE(det.detect(dark).empty());
}

}  // namespace
}  // namespace guise::track
