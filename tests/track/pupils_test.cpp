#include "track/pupils.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace guise::track {
namespace {

constexpr float kPupilTolerancePx = 1.0f;
constexpr float kOpennessTolerance = 0.02f;

// An eye: corners 40 px apart, lids 12 px above and below the corner line, a dark iris of
// radius 6 at \p iris on a light sclera (fully visible: eq. 19 weighs visible pixels, so
// an iris cut by the lids pulls towards the eye's centre).
Shape2D eye_shape(cv::Mat& img, cv::Point2f iris) {
  img = cv::Mat(200, 300, CV_8UC1, cv::Scalar(150));
  Shape2D p = Shape2D::Zero();
  // Image-left eye 36-41: 36 outer (left), 39 inner (right); the other eye 42-47 mirrored
  // far to the right so the eye line (36-45) is horizontal.
  p.row(36) << 60, 100;  p.row(37) << 73, 88;  p.row(38) << 87, 88;
  p.row(39) << 100, 100; p.row(40) << 87, 112; p.row(41) << 73, 112;
  p.row(42) << 200, 100; p.row(43) << 213, 88; p.row(44) << 227, 88;
  p.row(45) << 240, 100; p.row(46) << 227, 112; p.row(47) << 213, 112;
  std::vector<cv::Point> poly;
  for (int i = 36; i < 42; ++i) poly.emplace_back(cvRound(p(i, 0)), cvRound(p(i, 1)));
  cv::fillConvexPoly(img, poly, cv::Scalar(230));
  cv::circle(img, iris, 6, cv::Scalar(40), cv::FILLED, cv::LINE_AA);
  return p;
}

TEST(Pupils, CentreOfDarkIrisInEyeCornerFrame) {
  for (const cv::Point2f iris : {cv::Point2f(80, 100), cv::Point2f(75, 102), cv::Point2f(85, 97)}) {
    cv::Mat img;
    const Shape2D p = eye_shape(img, iris);
    const EyeState e = estimate_eye(img, p, 0);
    ASSERT_TRUE(e.pupil_ok);
    EXPECT_NEAR(e.pupil_px.x(), iris.x, kPupilTolerancePx);
    EXPECT_NEAR(e.pupil_px.y(), iris.y, kPupilTolerancePx);
    // Outer corner (60) = 0, inner corner (100) = 1.
    EXPECT_NEAR(e.pupil_rel.x(), (iris.x - 60.f) / 40.f, kPupilTolerancePx / 40.f);
    EXPECT_NEAR(e.pupil_rel.y(), (iris.y - 100.f) / 40.f, kPupilTolerancePx / 40.f);
    EXPECT_NEAR(e.openness, 24.f / 40.f, kOpennessTolerance);
  }
}

TEST(Pupils, TinyOrFlatEyesAreNotWeighed) {
  cv::Mat img;
  Shape2D p = eye_shape(img, {80, 100});
  const Shape2D tiny = p * 0.05f;
  EXPECT_FALSE(estimate_eye(img, tiny, 0).pupil_ok);
  EXPECT_FALSE(estimate_eye(cv::Mat(), p, 0).pupil_ok);
}

TEST(Pupils, MouthOpenness) {
  Shape2D p = Shape2D::Zero();
  p.row(60) << 0, 0;
  p.row(64) << 50, 0;
  p.row(62) << 25, -2;
  p.row(66) << 25, 18;
  EXPECT_NEAR(mouth_openness(p), 20.f / 50.f, 1e-5f);
}

}  // namespace
}  // namespace guise::track
