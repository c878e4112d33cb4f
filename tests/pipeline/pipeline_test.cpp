#include "pipeline/pipeline.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "io/open.hpp"
#include "support/data.hpp"

namespace guise::pipeline {
namespace {

// DESIGN.md: the driver's face must not reappear in the output (NCC < 0.9).
constexpr double kMaxCameraSimilarity = 0.9;

double ncc(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat ga, gb, r;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  cv::matchTemplate(ga, gb, r, cv::TM_CCOEFF_NORMED);
  return r.at<float>(0, 0);
}

TEST(Pipeline, OutputIsTheAvatarNeverTheCamera) {
  Settings s;
  s.output = {352, 288, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok()) << p.error().message;
  auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
  ASSERT_TRUE(src.ok());
  int n = 0;
  while (auto cam = (*src)->read(std::chrono::milliseconds(1000))) {
    auto out = (*p)->process(*cam);
    ASSERT_TRUE(out.ok());
    ASSERT_EQ(out->width(), 352);
    cv::Mat cam_up;
    cv::resize(cam->pixels(), cam_up, {352, 288});
    EXPECT_LT(ncc(out->pixels(), cam_up), kMaxCameraSimilarity) << "frame " << n;
    ++n;
  }
  EXPECT_EQ(n, 120);
}

TEST(Pipeline, FailedAvatarSwitchKeepsTheCurrentAvatar) {
  Settings s;
  s.output = {64, 64, 30, PixelFormat::kI420};
  s.avatar = "robot";
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok());
  auto before = (*p)->neutral().value().pixels().clone();
  EXPECT_FALSE((*p)->use_avatar("no-such-avatar").ok());
  EXPECT_EQ((*p)->avatar_name(), "robot");
  EXPECT_EQ(cv::norm((*p)->neutral().value().pixels(), before, cv::NORM_INF), 0);
  EXPECT_TRUE((*p)->use_avatar("cartoon").ok());
  EXPECT_EQ((*p)->avatar_name(), "cartoon");
}

TEST(Pipeline, RefusesOddOutputSizes) {
  Settings s;
  s.output = {63, 64, 30, PixelFormat::kI420};
  EXPECT_FALSE(Pipeline::create(s).ok());
}

TEST(Pipeline, RunsOutOfFramesRatherThanAllocating) {
  Settings s;
  s.output = {64, 64, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok());
  std::vector<RenderedFrame> held;
  for (;;) {
    auto f = (*p)->neutral();
    if (!f) {
      EXPECT_EQ(f.error().code, Errc::kBusy);
      break;
    }
    held.push_back(std::move(*f));
    ASSERT_LT(held.size(), 100u);
  }
  held.pop_back();
  EXPECT_TRUE((*p)->neutral().ok()) << "a returned frame is reused";
}

}  // namespace
}  // namespace guise::pipeline
