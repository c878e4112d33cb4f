#include "render/framing.hpp"

#include <gtest/gtest.h>


namespace guise::render {
namespace {

constexpr double kPixelTolerance = 1.0;

cv::Point2d map(const cv::Mat& m, double x, double y) {
  return {m.at<double>(0, 0) * x + m.at<double>(0, 1) * y + m.at<double>(0, 2),
          m.at<double>(1, 0) * x + m.at<double>(1, 1) * y + m.at<double>(1, 2)};
}

TEST(Framing, PortraitPutsTheFaceAtAThirdOfTheHeightWhateverTheAvatarFraming) {
  for (int size : {256, 512, 2048}) {
    auto a = avatar::make_builtin_avatar("cartoon", size).value();
    const cv::Mat m = framing_transform(a, {1280, 720}, Framing::kPortrait);
    const double top = a.landmarks.col(1).minCoeff(), bottom = a.landmarks.col(1).maxCoeff();
    const double cx = (a.landmarks.col(0).minCoeff() + a.landmarks.col(0).maxCoeff()) / 2;
    EXPECT_NEAR(map(m, cx, bottom).y - map(m, cx, top).y, 240, kPixelTolerance) << size;
    EXPECT_NEAR(map(m, cx, top).x, 640, kPixelTolerance) << size;
  }
}

// A small image is enlarged at most 3 times: shown whole, centred, smaller than the rule
// would make it, never as ramps of a few pixels.
TEST(Framing, ASmallImageIsEnlargedAtMostThreeTimes) {
  auto a = avatar::make_builtin_avatar("cartoon", 96).value();
  for (Framing f : {Framing::kPortrait, Framing::kLetterbox}) {
    const cv::Mat m = framing_transform(a, {1280, 720}, f);
    EXPECT_NEAR(m.at<double>(0, 0), 3.0, 1e-9);
    EXPECT_NEAR(m.at<double>(1, 1), 3.0, 1e-9);
    const cv::Point2d tl = map(m, -0.5, -0.5), br = map(m, 95.5, 95.5);
    EXPECT_GE(tl.x, 0);
    EXPECT_GE(tl.y, 0);
    EXPECT_LE(br.x, 1280);
    EXPECT_LE(br.y, 720);
  }
}

TEST(Framing, LetterboxFitsAndKeepStretches) {
  auto a = avatar::make_builtin_avatar("robot", 400).value();
  const cv::Mat lb = framing_transform(a, {1280, 720}, Framing::kLetterbox);
  EXPECT_NEAR(map(lb, 0, 0).y, 0, kPixelTolerance);
  EXPECT_NEAR(map(lb, 400, 400).y, 720, kPixelTolerance);
  EXPECT_NEAR(map(lb, 0, 0).x, 280, kPixelTolerance);
  const cv::Mat keep = framing_transform(a, {1280, 720}, Framing::kKeep);
  EXPECT_NEAR(map(keep, 400, 400).x, 1280, kPixelTolerance);
  EXPECT_NEAR(map(keep, 400, 400).y, 720, kPixelTolerance);
  EXPECT_EQ(*parse_framing("letterbox"), Framing::kLetterbox);
  ASSERT_FALSE(parse_framing("zoom").ok());
  EXPECT_EQ(parse_framing("zoom").error().message,
            "'zoom' is not a framing: use portrait, letterbox or keep");
}

}  // namespace
}  // namespace guise::render
