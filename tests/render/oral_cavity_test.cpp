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

// Pixels whose grey level differs from \p base's by more than kShownLevels: where the
// camera's (bright) mouth shows over the synthetic (dark) interior.
constexpr int kShownLevels = 40;
int shown_pixels(const cv::Mat& img, const cv::Mat& base, const cv::Mat& where = {}) {
  cv::Mat a, b, d;
  cv::cvtColor(img, a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(base, b, cv::COLOR_BGR2GRAY);
  cv::absdiff(a, b, d);
  if (!where.empty()) d.setTo(0, where == 0);
  return cv::countNonZero(d > kShownLevels);
}

TEST(OralCavity, CopiesTheUsersMouthOnlyWhileTrackingIsConfident) {
  auto r = renderer(MouthMode::kUser);
  Frames f;
  OralCavityInput oral{&f.camera, user_face(20), kConfident};
  RenderInput in = r->neutral_input();
  in.target = test::open_mouth(in.target, 25);
  ASSERT_TRUE(r->render(in, nullptr, f.out).ok());
  const cv::Mat without = f.out.pixels().clone();  // the synthetic interior alone
  ASSERT_TRUE(r->render(in, &oral, f.out).ok());
  EXPECT_TRUE(r->last_used_user_mouth());
  EXPECT_GT(shown_pixels(f.out.pixels(), without), 200)
      << "the user's (bright) oral cavity fills the avatar's mouth";
  // Only inside the avatar's inner lips: elsewhere the frame is the one without it.
  cv::Mat outside(f.out.pixels().size(), CV_8UC1, cv::Scalar(255));
  std::vector<cv::Point> lips;
  for (int i = 60; i < 68; ++i)
    lips.emplace_back(cvRound(in.target(i, 0)), cvRound(in.target(i, 1)));
  cv::fillPoly(outside, std::vector<std::vector<cv::Point>>{lips}, cv::Scalar(0));
  cv::erode(outside, outside, cv::Mat(), {-1, -1}, 2);
  cv::Mat diff;
  cv::absdiff(f.out.pixels(), without, diff);
  cv::Mat diff_outside = cv::Mat::zeros(diff.size(), diff.type());
  diff.copyTo(diff_outside, outside);
  EXPECT_EQ(cv::norm(diff_outside, cv::NORM_INF), 0);
  EXPECT_EQ(green_pixels(f.out.pixels()), 0) << "the camera's colour never shows as it is";

  // Below the threshold (and for NaN) nothing of the camera shows, and the compositor
  // itself is a no-op.
  for (float c : {kUnsure, std::nanf("")}) {
    oral.confidence = c;
    ASSERT_TRUE(r->render(in, &oral, f.out).ok());
    EXPECT_FALSE(r->last_used_user_mouth());
    EXPECT_EQ(cv::norm(f.out.pixels(), without, cv::NORM_INF), 0);
    const cv::Mat before = f.out.pixels().clone();
    MouthScratch scratch;
    auto done = composite_oral_cavity(f.out, f.camera, oral.user_points, in.target, c,
                                      cv::Scalar(40, 30, 75), OralCavityOptions{}, scratch);
    ASSERT_TRUE(done.ok());
    EXPECT_FALSE(*done);
    EXPECT_EQ(cv::norm(before, f.out.pixels(), cv::NORM_INF), 0);
  }
}

TEST(OralCavity, TheMouthTakesTheAvatarsColoursAndFadesInUnderTheLips) {
  // A grey avatar (the mask in grey) and a green camera mouth: the mouth is grey too.
  static avatar::Avatar grey = avatar::make_builtin_avatar("mask", 512).value();
  cv::cvtColor(grey.image, grey.image, cv::COLOR_BGR2GRAY);
  cv::cvtColor(grey.image, grey.image, cv::COLOR_GRAY2BGR);
  // A photo, not a drawing on a flat ground (drawings keep their hard-edged mouth).
  for (int x = 0; x < grey.image.cols; ++x) {
    grey.image.at<cv::Vec3b>(0, x) = cv::Vec3b::all(static_cast<uchar>(x % 200));
  }
  ASSERT_FALSE(is_drawing(grey.image));
  ASSERT_TRUE(is_drawing(mask_avatar().image));
  RenderOptions o;
  o.backend = Backend::kCpu;
  o.mouth = MouthMode::kUser;
  auto r = AvatarRenderer::create(o).value();
  ASSERT_TRUE(r->set_avatar(grey).ok());
  Frames f;
  OralCavityInput oral{&f.camera, user_face(20), kConfident};
  RenderInput in = r->neutral_input();
  in.target = test::open_mouth(in.target, 25);
  ASSERT_TRUE(r->render(in, nullptr, f.out).ok());
  const cv::Mat without = f.out.pixels().clone();
  ASSERT_TRUE(r->render(in, &oral, f.out).ok());
  ASSERT_TRUE(r->last_used_user_mouth());
  EXPECT_GT(shown_pixels(f.out.pixels(), without), 200);
  std::vector<cv::Mat> ch;
  cv::split(f.out.pixels(), ch);
  EXPECT_EQ(cv::norm(ch[0], ch[1], cv::NORM_INF), 0) << "no colour on a grey avatar";
  EXPECT_EQ(cv::norm(ch[1], ch[2], cv::NORM_INF), 0);
  // The lip line: right inside the inner lips the camera shows less than in the middle,
  // so no hard polygon edge.
  const int x = cvRound(0.5f * (in.target(62, 0) + in.target(66, 0)));
  const int top = cvCeil(in.target(62, 1)), mid = cvRound(0.5f * (in.target(62, 1) + in.target(66, 1)));
  cv::Mat g, g0;
  cv::cvtColor(f.out.pixels(), g, cv::COLOR_BGR2GRAY);
  cv::cvtColor(without, g0, cv::COLOR_BGR2GRAY);
  const int edge_change = std::abs(g.at<uchar>(top, x) - g0.at<uchar>(top, x));
  const int mid_change = std::abs(g.at<uchar>(mid, x) - g0.at<uchar>(mid, x));
  EXPECT_GT(mid_change, kShownLevels);
  EXPECT_LT(edge_change, mid_change / 2) << "the interior fades in under the lip";
}

// A smiling photo: the mask in grey (a photo, not a drawing), its inner lips parted by
// 14 px and white teeth painted between them.
const avatar::Avatar& smiling_photo() {
  static const avatar::Avatar a = [] {
    avatar::Avatar s = avatar::make_builtin_avatar("mask", 512).value();
    cv::cvtColor(s.image, s.image, cv::COLOR_BGR2GRAY);
    cv::cvtColor(s.image, s.image, cv::COLOR_GRAY2BGR);
    for (int x = 0; x < s.image.cols; ++x) {
      s.image.at<cv::Vec3b>(0, x) = cv::Vec3b::all(static_cast<uchar>(x % 200));
    }
    for (int i : {65, 66, 67}) s.landmarks(i, 1) += 14;
    std::vector<cv::Point> inner;
    for (int i = 60; i < 68; ++i) inner.emplace_back(cvRound(s.landmarks(i, 0)), cvRound(s.landmarks(i, 1)));
    cv::fillPoly(s.image, std::vector<std::vector<cv::Point>>{inner}, cv::Scalar::all(235));
    return s;
  }();
  return a;
}

// The mean grey level of the 3x3 pixels round \p p (of a grey picture).
int grey_at(const cv::Mat& img, cv::Point2f p) {
  return cvRound(cv::mean(img(cv::Rect(cvRound(p.x) - 1, cvRound(p.y) - 1, 3, 3)))[1]);
}

TEST(OralCavity, APhotosOwnTeethStayAndPartWithTheLips) {
  ASSERT_FALSE(is_drawing(smiling_photo().image));
  for (MouthMode mode : {MouthMode::kSynthetic, MouthMode::kUser}) {
    SCOPED_TRACE(std::string(to_string(mode)));
    RenderOptions o;
    o.backend = Backend::kCpu;
    o.mouth = mode;
    auto r = AvatarRenderer::create(o).value();
    ASSERT_TRUE(r->set_avatar(smiling_photo()).ok());
    Frames f;
    OralCavityInput oral{&f.camera, user_face(30), kConfident};
    // At rest the avatar's own mouth comes back as it is: its teeth, not a dark fill.
    const RenderInput rest = r->neutral_input();
    ASSERT_TRUE(r->render(rest, &oral, f.out).ok());
    const cv::Point2f mid0 = 0.5f * (cv::Point2f(rest.target(62, 0), rest.target(62, 1)) +
                                     cv::Point2f(rest.target(66, 0), rest.target(66, 1)));
    EXPECT_GT(grey_at(f.out.pixels(), mid0), 200) << "the teeth show at rest";
    // Opened wide: the teeth go with their lips, upper and lower, and the mouth's inside
    // shows between them.
    RenderInput open = rest;
    open.target = test::open_mouth(rest.target, 30);
    open.mouth_openness = mouth_openness_of(open.target);
    for (bool rolled : {false, true}) {
      SCOPED_TRACE(rolled ? "rolled 20 degrees" : "upright");
      RenderInput in = open;
      if (rolled) in.target = test::rotate(open.target, 20);
      ASSERT_TRUE(r->render(in, &oral, f.out).ok());
      const cv::Point2f top(in.target(62, 0), in.target(62, 1)), bottom(in.target(66, 0), in.target(66, 1));
      const cv::Point2f down = (bottom - top) * (1.f / static_cast<float>(cv::norm(bottom - top)));
      EXPECT_GT(grey_at(f.out.pixels(), top + 3.f * down), 200) << "the upper teeth under the upper lip";
      EXPECT_GT(grey_at(f.out.pixels(), bottom - 3.f * down), 200) << "the lower teeth over the lower lip";
      const int between = grey_at(f.out.pixels(), 0.5f * (top + bottom));
      if (mode == MouthMode::kSynthetic) {
        EXPECT_LT(between, 120) << "the synthetic interior, dark, between them";
      } else {  // the user's inside at its brightness: the green camera's grey, 150
        EXPECT_NEAR(between, 150, 20) << "the user's interior between them";
      }
      EXPECT_EQ(green_pixels(f.out.pixels()), 0) << "the user's colour never";
    }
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

TEST(OralCavity, MouthOpennessGrowsWithTheGapAndIsBounded) {
  const avatar::Landmarks closed = user_face(0);
  EXPECT_LT(mouth_openness_of(closed), 0.1f);
  EXPECT_GT(mouth_openness_of(user_face(20)), mouth_openness_of(user_face(8)));
  EXPECT_EQ(mouth_openness_of(user_face(500)), 1.f);
  avatar::Landmarks bad = closed;
  bad(66, 1) = std::nanf("");
  EXPECT_EQ(mouth_openness_of(bad), 0.f);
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
