#include "track/reinit.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "track_support.hpp"

namespace guise::track {
namespace {

constexpr float kShiftTolerancePx = 1.5f;

TEST(Reinitializer, FindsAShiftedFace) {
  const cv::Mat f = test::upscale_640(test::carphone_gray().front());
  const cv::Rect2f box(230, 90, 170, 170);  // around the face in the upscaled frame
  Reinitializer r;
  r.update(f, box);
  for (const cv::Point2f d : {cv::Point2f(40, 0), cv::Point2f(-40, 0), cv::Point2f(25, -30),
                              cv::Point2f(0, 55)}) {
    cv::Mat moved;
    cv::warpAffine(f, moved, cv::Matx23f(1, 0, d.x, 0, 1, d.y), f.size(), cv::INTER_LINEAR,
                   cv::BORDER_REPLICATE);
    const ReinitResult res = r.search(moved, 0.f);
    ASSERT_TRUE(res.found);
    EXPECT_NEAR(res.shift.x, d.x, kShiftTolerancePx);
    EXPECT_NEAR(res.shift.y, d.y, kShiftTolerancePx);
    EXPECT_GT(res.score, 0.9f);
  }
}

TEST(Reinitializer, NoTemplateFindsNothing) {
  Reinitializer r;
  EXPECT_FALSE(r.search(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), 0.f).found);
}

}  // namespace
}  // namespace guise::track
