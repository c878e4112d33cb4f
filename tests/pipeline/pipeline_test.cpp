#include "pipeline/pipeline.hpp"

#include <cstdio>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/pixel_format.hpp"
#include "core/landmarks.hpp"
#include "io/open.hpp"
#include "support/data.hpp"

namespace guise::pipeline {
namespace {

// docs/design.md: the driver's face must not reappear in the output (NCC < 0.9).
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

// The camera switching resolution mid-stream (a v4l2loopback producer, a camera reopened
// at another mode): the output keeps its size and the face is found again at the new size.
constexpr int kFramesPerSize = 30;
constexpr int kReacquireFrames = 5;       // inline detection finds the face at once
constexpr double kHalfSizeTolerance = 0.15;  // eye distance ratio after halving the camera

double eye_span(const track::FaceState& f) {
  const Eigen::RowVector2f l = f.points.middleRows(36, 6).colwise().mean();
  const Eigen::RowVector2f r = f.points.middleRows(42, 6).colwise().mean();
  return (l - r).norm();
}

TEST(Pipeline, CameraSwitchingResolutionKeepsTheOutputAndFindsTheFaceAgain) {
  Settings s;
  s.output = {352, 288, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok()) << p.error().message;
  auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
  ASSERT_TRUE(src.ok());
  BufferPool big(640, 480, CV_8UC3, 1), small(320, 240, CV_8UC3, 1);
  double span_big = 0;
  int ok_after_switch = -1;
  for (int n = 0; n < 2 * kFramesPerSize; ++n) {
    auto cam = (*src)->read(std::chrono::milliseconds(1000));
    ASSERT_TRUE(cam.ok());
    BufferPool& pool = n < kFramesPerSize ? big : small;
    CameraFrame frame(*pool.acquire(), cam->sequence(), cam->timestamp());
    cv::Mat& px = frame.mutable_pixels(CaptureAccess::key());
    cv::resize(cam->pixels(), px, px.size(), 0, 0, cv::INTER_AREA);
    auto out = (*p)->process(frame);
    ASSERT_TRUE(out.ok()) << "frame " << n << ": " << out.error().message;
    EXPECT_EQ(out->width(), 352);
    EXPECT_EQ(out->height(), 288);
    const auto& face = (*p)->face();
    if (n == kFramesPerSize - 1) {
      ASSERT_TRUE(face.ok) << "no face at 640x480: " << face.reason;
      span_big = eye_span(face);
    }
    if (n >= kFramesPerSize && face.ok && ok_after_switch < 0) {
      ok_after_switch = n - kFramesPerSize;
      EXPECT_NEAR(eye_span(face) / span_big, 0.5, kHalfSizeTolerance);
      EXPECT_EQ((*p)->tracking_image().size(), cv::Size(320, 240));
    }
  }
  ASSERT_GE(ok_after_switch, 0) << "the face was not found again at 320x240";
  EXPECT_LT(ok_after_switch, kReacquireFrames);

  // A detection that ran on a frame of the old size arrives late: it must not seed the
  // tracker with coordinates of the old size.
  const Eigen::MatrixXf before = (*p)->face().points;
  cv::Mat old_gray(480, 640, CV_8UC1, cv::Scalar(128));
  (*p)->acquire(cv::Rect(200, 150, 160, 160), old_gray, 0);
  EXPECT_EQ(((*p)->face().points - before).norm(), 0.f);
}

// The daemon's detection thread hands back what it found; finding nothing while no face
// is tracked changes nothing: the face stays lost for the reason the frames gave.
TEST(Pipeline, NoBoxWhileLostLeavesTheFaceAsItWas) {
  Settings s;
  s.output = {64, 64, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok()) << p.error().message;
  auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
  ASSERT_TRUE(src.ok());
  TimestampNs t = 0;
  for (int n = 0; n < 5; ++n) {  // inline detection: the face is tracked
    auto cam = (*src)->read(std::chrono::milliseconds(1000));
    ASSERT_TRUE(cam.ok());
    t = cam->timestamp();
    ASSERT_TRUE((*p)->process(*cam).ok());
  }
  ASSERT_TRUE((*p)->face().ok) << (*p)->face().reason;
  (*p)->set_deferred_detection(true);
  BufferPool pool(176, 144, CV_8UC3, 1);
  CameraFrame blank(*pool.acquire(), 5, t + 33'000'000);
  blank.mutable_pixels(CaptureAccess::key()).setTo(cv::Scalar(90, 90, 90));
  ASSERT_TRUE((*p)->process(blank).ok());
  const track::FaceState before = (*p)->face();
  ASSERT_FALSE(before.ok);
  ASSERT_NE(before.reason, "no-face") << "the loss must have a reason of its own here";
  (*p)->acquire(std::span<const cv::Rect>(), (*p)->tracking_image(), (*p)->tracking_time());
  EXPECT_FALSE((*p)->face().ok);
  EXPECT_EQ((*p)->face().reason, before.reason);
  EXPECT_EQ((*p)->face().timestamp_ns, before.timestamp_ns);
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

// Total landmark motion over the clip with the given smoothing (live-set after creation).
double landmark_travel(float min_cutoff_hz, float beta) {
  Settings s;
  s.output = {320, 240, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  EXPECT_TRUE(p.ok());
  EXPECT_TRUE((*p)->set_smoothing(min_cutoff_hz, beta).ok());
  auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
  EXPECT_TRUE(src.ok());
  double travel = 0;
  track::Shape2D last;
  bool have = false;
  while (auto cam = (*src)->read(std::chrono::milliseconds(1000))) {
    EXPECT_TRUE((*p)->process(*cam).ok());
    const auto& f = (*p)->face();
    if (!f.ok) { have = false; continue; }
    if (have) travel += (f.points - last).rowwise().norm().mean();
    last = f.points;
    have = true;
  }
  return travel;
}

TEST(Pipeline, SmoothingIsALiveSetting) {
  Settings s;
  s.output = {64, 64, 30, PixelFormat::kI420};
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok());
  EXPECT_FALSE((*p)->set_smoothing(0.f, 8.f).ok());
  EXPECT_FALSE((*p)->set_smoothing(1.f, -1.f).ok());
  s.smoothing_hz = -1.f;
  EXPECT_FALSE(Pipeline::create(s).ok());
  // A much lower cutoff and no speed term: the landmarks travel clearly less.
  const double usual = landmark_travel(1.f, 8.f), heavy = landmark_travel(0.05f, 0.f);
  std::printf("landmark travel over the clip: default %.1f px, heavy smoothing %.1f px\n", usual, heavy);
  EXPECT_LT(heavy, 0.7 * usual);
}

TEST(Pipeline, BackgroundIsALiveSetting) {
  Settings s;
  s.output = {320, 240, 30, PixelFormat::kI420};
  s.avatar = "robot";
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok());
  const cv::Mat before = (*p)->neutral().value().pixels().clone();
  (*p)->set_background(render::parse_background("#ff0000").value());
  const cv::Mat red = (*p)->neutral().value().pixels().clone();
  EXPECT_EQ(red.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(red.at<cv::Vec3b>(239, 319), cv::Vec3b(0, 0, 255));
  (*p)->set_background(render::parse_background("keep").value());
  EXPECT_EQ(cv::norm((*p)->neutral().value().pixels(), before, cv::NORM_INF), 0);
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

// With a YUYV output, every frame carries its YUYV, converted where the frame changed:
// byte for byte what converting the whole frame gives, camera mouth and all.
TEST(Pipeline, YuyvOutputFramesCarryTheirOwnConversion) {
  Settings s;
  s.output = {640, 360, 30, PixelFormat::kYuyv};
  s.backend = render::Backend::kCpu;
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok()) << p.error().message;
  auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
  ASSERT_TRUE(src.ok());
  std::vector<std::uint8_t> whole(frame_bytes(PixelFormat::kYuyv, 640, 360));
  cv::Mat scratch;
  int n = 0, mouths = 0;
  auto check = [&](const RenderedFrame& f, const char* what) {
    ASSERT_NE(f.yuyv(), nullptr) << what << " " << n;
    bgr_to_yuyv(f.pixels(), whole, scratch);
    ASSERT_EQ(f.yuyv()->total() * f.yuyv()->elemSize(), whole.size());
    EXPECT_EQ(0, std::memcmp(f.yuyv()->data, whole.data(), whole.size())) << what << " " << n;
  };
  check(*(*p)->neutral(), "neutral");
  while (auto cam = (*src)->read(std::chrono::milliseconds(1000))) {
    auto out = (*p)->process(*cam);
    ASSERT_TRUE(out.ok());
    check(*out, "frame");
    mouths += (*p)->renderer().last_used_user_mouth();
    ++n;
  }
  EXPECT_EQ(n, 120);
  EXPECT_GT(mouths, 10) << "the user's mouth was composited in some frames";
  check(*(*p)->rerender(), "rerender");

  // Other formats carry none: the sinks convert.
  Settings i420 = s;
  i420.output.pixel_format = PixelFormat::kI420;
  auto q = Pipeline::create(i420);
  ASSERT_TRUE(q.ok());
  EXPECT_EQ((*q)->neutral()->yuyv(), nullptr);
}

// `guisectl calibrate` makes a profile; the next run (the daemon restarted) uses it from
// the first face on: no capture, and the avatar shows what the calibrated run showed.
TEST(Pipeline, ACalibrationMakesAProfileTheNextRunUsesFromTheFirstFace) {
  constexpr int kFrames = 120;
  Settings s;
  s.output = {320, 240, 30, PixelFormat::kI420};
  auto run = [&](Pipeline& p, auto each) {
    auto src = io::open_source("replay:" + test::data_path("carphone.mp4").string(), {});
    ASSERT_TRUE(src.ok());
    for (int n = 0; n < kFrames; ++n) {
      auto cam = (*src)->read(std::chrono::milliseconds(1000));
      ASSERT_TRUE(cam.ok());
      ASSERT_TRUE(p.process(*cam).ok()) << "frame " << n;
      each(n);
    }
  };
  auto a = Pipeline::create(s);
  ASSERT_TRUE(a.ok()) << a.error().message;
  (*a)->recalibrate(true);
  std::optional<UserProfile> made;
  int made_at = -1, a_registered_at = -1;
  std::vector<avatar::Landmarks> a_shown;
  run(**a, [&](int n) {
    if (auto p = (*a)->take_captured_profile()) {
      EXPECT_FALSE(made) << "handed out once";
      made = std::move(p);
      made_at = n;
    }
    if (a_registered_at < 0 && (*a)->user_registered()) a_registered_at = n;
    a_shown.push_back((*a)->shown().target);
  });
  ASSERT_TRUE(made) << "the calibration never completed";
  std::printf("[ measured ] the calibration completed at frame %d\n", made_at);
  EXPECT_GT(made_at, 0);
  EXPECT_EQ(a_registered_at, made_at);
  EXPECT_EQ(made->captured.size(), 20u) << made->captured;
  EXPECT_GT(made->neutral.cwiseAbs().maxCoeff(), 10.f) << "a face in millimetres";
  ASSERT_TRUE((*a)->profile());

  // Through the file's text, as a restart reads it.
  auto back = parse_profile(serialize_profile(*made), "profile.json");
  ASSERT_TRUE(back.ok()) << back.error().message;
  auto b = Pipeline::create(s);
  ASSERT_TRUE(b.ok());
  (*b)->use_profile(*back);
  int b_registered_at = -1;
  double worst = 0;
  float eyes = 0;
  run(**b, [&](int n) {
    if (b_registered_at < 0 && (*b)->user_registered()) b_registered_at = n;
    if (n > made_at) {  // both runs on the same neutral: the same avatar
      const auto& t = (*b)->shown().target;
      eyes = eye_distance(t);
      worst = std::max(worst, static_cast<double>((t - a_shown[n]).rowwise().norm().maxCoeff()));
    }
  });
  EXPECT_EQ(b_registered_at, 0) << "the profile's neutral applies from the first face";
  EXPECT_FALSE((*b)->take_captured_profile()) << "using a profile saves nothing";
  ASSERT_GT(eyes, 0.f);
  std::printf("[ measured ] the two runs differ by %.4f eye distances at most\n", worst / eyes);
  EXPECT_LT(worst, 0.01 * eyes) << "the profile's run shows what the calibrated run showed";

  // Forgotten (calibrate --reset): captured afresh, as with none.
  (*b)->forget_profile();
  EXPECT_FALSE((*b)->profile());
  EXPECT_FALSE((*b)->user_registered());
}

}  // namespace
}  // namespace guise::pipeline
