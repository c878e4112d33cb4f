#include "render/oral_cavity.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "render/access.hpp"
#include "render/avatar_renderer.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr float kConfident = 0.95f, kUnsure = 0.3f;
constexpr float kLipShiftTolerancePx = 3;
const cv::Vec3b kCameraGreen(0, 255, 0);  // a colour none of the built-in avatars uses

struct Frames {
  BufferPool out_pool{1280, 720, CV_8UC3, 1};
  BufferPool cam_pool{640, 480, CV_8UC3, 1};
  RenderedFrame out{*out_pool.acquire(), 0, 0};
  CameraFrame camera{*cam_pool.acquire(), 0, 0};
  Frames() {
    camera.mutable_pixels(CaptureAccess::key())
        .setTo(cv::Scalar(kCameraGreen[0], kCameraGreen[1], kCameraGreen[2]));
  }
};

int green_pixels(const cv::Mat& img) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      n += p[1] > 200 && p[0] < 60 && p[2] < 60;
    }
  return n;
}

// The user: the canonical layout in the camera, mouth open.
avatar::Landmarks user_face(float open_px) {
  const auto& c = avatar::canonical_layout();
  avatar::Landmarks u;
  u.col(0) = c.col(0).array() * 90 + 320;
  u.col(1) = c.col(1).array() * 90 + 220;
  return test::open_mouth(u, open_px);
}

// The avatar outlives the renderer's inputs (RenderInput points at it).
const avatar::Avatar& mask_avatar() {
  static const avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  return a;
}

std::unique_ptr<AvatarRenderer> renderer(MouthMode mode) {
  RenderOptions o;
  o.backend = Backend::kCpu;
  o.mouth = mode;
  auto r = AvatarRenderer::create(o).value();
  EXPECT_TRUE(r->set_avatar(mask_avatar()).ok());
  return r;
}

TEST(OralCavity, OpeningTheMouthMovesTheLipsApartAndShowsADarkInterior) {
  auto r = renderer(MouthMode::kSynthetic);
  avatar::Avatar a = avatar::make_builtin_avatar("mask", 512).value();
  ASSERT_TRUE(r->set_avatar(a).ok());
  Frames f;
  const float open = 24;
  RenderInput in = r->neutral_input();
  in.avatar = &a;
  ASSERT_TRUE(r->render(in, nullptr, f.out).ok());
  const cv::Mat closed = f.out.pixels().clone();
  in.target = test::open_mouth(in.target, open);
  in.mouth_openness = 0.8f;
  ASSERT_TRUE(r->render(in, nullptr, f.out).ok());
  // Down the mouth's middle column: the lips' red (mask lips are BGR 50,40,190).
  const int x = cvRound(in.target(62, 0));
  auto lip_rows = [&](const cv::Mat& img, int& first, int& last) {
    first = -1, last = -1;
    for (int y = 0; y < img.rows; ++y) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (p[2] > 150 && p[1] < 80 && p[0] < 90) (first < 0 ? first : last) = y, last = y;
    }
  };
  int f0, l0, f1, l1;
  lip_rows(closed, f0, l0);
  lip_rows(f.out.pixels(), f1, l1);
  ASSERT_GE(f0, 0);
  EXPECT_NEAR(f1, f0, kLipShiftTolerancePx) << "the upper lip stays";
  EXPECT_NEAR(l1 - l0, open, kLipShiftTolerancePx) << "the lower lip moves down";
  // Between the lips: dark, and more of it.
  auto dark_rows = [&](const cv::Mat& img) {
    int n = 0;
    for (int y = f0; y <= l1; ++y) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      n += p[0] + p[1] + p[2] < 180;
    }
    return n;
  };
  EXPECT_GT(dark_rows(f.out.pixels()), dark_rows(closed) + open / 2);
}

TEST(OralCavity, CopiesTheUsersMouthOnlyWhileTrackingIsConfident) {
  auto r = renderer(MouthMode::kUser);
  Frames f;
  OralCavityInput oral{&f.camera, user_face(20), kConfident};
  RenderInput in = r->neutral_input();
  in.target = test::open_mouth(in.target, 25);
  ASSERT_TRUE(r->render(in, &oral, f.out).ok());
  EXPECT_TRUE(r->last_used_user_mouth());
  const int shown = green_pixels(f.out.pixels());
  EXPECT_GT(shown, 200) << "the user's (green) oral cavity fills the avatar's mouth";
  // Only inside the avatar's inner lips.
  cv::Mat outside(f.out.pixels().size(), CV_8UC1, cv::Scalar(255));
  std::vector<cv::Point> lips;
  for (int i = 60; i < 68; ++i)
    lips.emplace_back(cvRound(in.target(i, 0)), cvRound(in.target(i, 1)));
  cv::fillPoly(outside, std::vector<std::vector<cv::Point>>{lips}, cv::Scalar(0));
  cv::erode(outside, outside, cv::Mat(), {-1, -1}, 2);
  cv::Mat masked = cv::Mat::zeros(f.out.pixels().size(), CV_8UC3);
  f.out.pixels().copyTo(masked, outside);
  EXPECT_EQ(green_pixels(masked), 0);

  // Below the threshold (and for NaN) nothing of the camera shows, and the compositor
  // itself is a no-op.
  for (float c : {kUnsure, std::nanf("")}) {
    oral.confidence = c;
    ASSERT_TRUE(r->render(in, &oral, f.out).ok());
    EXPECT_FALSE(r->last_used_user_mouth());
    EXPECT_EQ(green_pixels(f.out.pixels()), 0);
    const cv::Mat before = f.out.pixels().clone();
    MouthScratch scratch;
    auto done = composite_oral_cavity(f.out, f.camera, oral.user_points, in.target, c,
                                      OralCavityOptions{}, scratch);
    ASSERT_TRUE(done.ok());
    EXPECT_FALSE(*done);
    EXPECT_EQ(cv::norm(before, f.out.pixels(), cv::NORM_INF), 0);
  }
}

TEST(OralCavity, SyntheticMouthNeverShowsTheCamera) {
  auto r = renderer(MouthMode::kSynthetic);
  Frames f;
  OralCavityInput oral{&f.camera, user_face(20), 1.0f};
  RenderInput in = r->neutral_input();
  in.target = test::open_mouth(in.target, 25);
  ASSERT_TRUE(r->render(in, &oral, f.out).ok());
  EXPECT_FALSE(r->last_used_user_mouth());
  EXPECT_EQ(green_pixels(f.out.pixels()), 0);
}

TEST(OralCavity, AClosedMouthShowsNoCavity) {
  auto r = renderer(MouthMode::kUser);
  Frames f;
  avatar::Landmarks user = user_face(0);
  for (int k = 0; k < 3; ++k) user.row(67 - k) = user.row(61 + k);
  OralCavityInput oral{&f.camera, user, kConfident};
  ASSERT_TRUE(r->render(r->neutral_input(), &oral, f.out).ok());
  EXPECT_FALSE(r->last_used_user_mouth());
  EXPECT_EQ(green_pixels(f.out.pixels()), 0);
}

}  // namespace
}  // namespace guise::render
