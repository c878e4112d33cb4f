#include "track/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "track/pts.hpp"
#include "track_support.hpp"

namespace guise::track {
namespace {

constexpr int kCarphoneMinOk = 118;          // of 120 frames
constexpr float kRollVsEyeLineDeg = 3.f;     // median |roll - eye-line angle|
constexpr float kMinJumpsKept = 0.9f;        // fraction of +-40 px jumps without re-detection
constexpr int kShiftPx = 40;
constexpr int kOcclusionFrames = 10;
constexpr int kOcclusionMinFail = 9;
constexpr int kRecoveryFrames = 3;
constexpr float kMirrorToleranceDeg = 3.f;   // median error of negated yaw/roll, equal pitch
constexpr float kRotationToleranceDeg = 2.f;
constexpr float kRotationDeg = 15.f;
constexpr float kNoiseSigma = 3.f;           // grey levels
constexpr int kJitterFrames = 60;
constexpr float kMaxJitter = 0.01f;          // landmark std / eye distance

constexpr float kRad = 180.f / std::numbers::pi_v<float>;

Tracker& tracker() {
  static Tracker t = test::make_tracker();
  return t;
}

float median(std::vector<float> v) {
  if (v.empty()) return 0.f;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

float eye_line_deg(const Shape2D& p) {
  const Eigen::Vector2f l = (p.row(42) + p.row(45) - p.row(36) - p.row(39)).transpose() / 2.f;
  return std::atan2(l.y(), l.x()) * kRad;
}

std::vector<FaceState> run(const std::vector<cv::Mat>& frames) {
  Tracker& t = tracker();
  t.reset();
  std::vector<FaceState> out;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    out.push_back(t.process(frames[i], test::frame_time(static_cast<int>(i))));
  }
  return out;
}

TEST(Tracker, CarphoneTracksAndRollFollowsEyeLine) {
  const auto frames = test::carphone_gray();
  ASSERT_EQ(frames.size(), 120u);
  const auto states = run(frames);
  int ok = 0, detections = 0;
  std::vector<float> roll_err;
  for (const auto& s : states) {
    ok += s.ok;
    detections += s.source == TrackSource::kDetected;
    if (s.ok) roll_err.push_back(std::abs(s.pose.roll_deg - eye_line_deg(s.points)));
  }
  std::printf("carphone: ok %d/120, detections %d, median |roll - eye line| %.2f deg, max %.2f\n",
              ok, detections, median(roll_err),
              roll_err.empty() ? 0.f : *std::max_element(roll_err.begin(), roll_err.end()));
  for (std::size_t i = 0; i < states.size(); ++i) {
    if (!states[i].ok) std::printf("  frame %zu: %s\n", i, states[i].reason.c_str());
  }
  EXPECT_GE(ok, kCarphoneMinOk);
  EXPECT_LE(median(roll_err), kRollVsEyeLineDeg);
}

TEST(Tracker, ReinitialisationFollowsFrameJumps) {
  const auto frames = test::carphone_gray();
  std::vector<cv::Mat> shifted;
  int offset = 0;
  std::vector<int> jump_frames;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i > 0 && i % 10 == 0) {
      offset = offset == 0 ? kShiftPx : (offset > 0 ? -kShiftPx : kShiftPx);
      jump_frames.push_back(static_cast<int>(i));
    }
    const cv::Mat big = test::upscale_640(frames[i]);
    cv::Mat out;
    const cv::Matx23f m(1.f, 0.f, static_cast<float>(offset), 0.f, 1.f, 0.f);
    cv::warpAffine(big, out, m, big.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
    shifted.push_back(out);
  }
  const auto states = run(shifted);
  int kept = 0;
  for (int j : jump_frames) {
    kept += states[j].ok && states[j].source == TrackSource::kTracked;
    if (!(states[j].ok && states[j].source == TrackSource::kTracked)) {
      std::printf("  jump at frame %d: ok %d source %s reason %s\n", j, states[j].ok,
                  to_string(states[j].source), states[j].reason.c_str());
    }
  }
  std::printf("shift re-init: %d of %zu jumps kept without re-detection\n", kept, jump_frames.size());
  EXPECT_GE(kept, static_cast<int>(std::ceil(kMinJumpsKept * jump_frames.size())));
}

TEST(Tracker, GreyBoxOverFaceFailsThenRecovers) {
  const auto frames = test::carphone_gray();
  const auto clean = run(frames);
  std::vector<cv::Mat> occluded;
  const int start = 40;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    cv::Mat f = frames[i].clone();
    if (static_cast<int>(i) >= start && static_cast<int>(i) < start + kOcclusionFrames) {
      const cv::Rect2f b = box_from_shape(clean[i].points);
      cv::rectangle(f, cv::Rect(b), cv::Scalar(128), cv::FILLED);
    }
    occluded.push_back(f);
  }
  const auto states = run(occluded);
  int failed = 0;
  for (int i = start; i < start + kOcclusionFrames; ++i) {
    failed += !states[i].ok;
    if (states[i].ok) std::printf("  occluded frame %d reported ok (confidence %.2f)\n", i, states[i].confidence);
  }
  int recovered_after = -1;
  for (int k = 0; k < kRecoveryFrames; ++k) {
    if (states[start + kOcclusionFrames + k].ok) { recovered_after = k + 1; break; }
  }
  std::printf("grey box: ok=0 on %d of %d occluded frames; ok again after %d frame(s)\n", failed,
              kOcclusionFrames, recovered_after);
  EXPECT_GE(failed, kOcclusionMinFail);
  EXPECT_GE(recovered_after, 1);
}

TEST(Tracker, MirroredClipNegatesYawAndRoll) {
  const auto frames = test::carphone_gray();
  std::vector<cv::Mat> mirrored;
  for (const auto& f : frames) {
    cv::Mat m;
    cv::flip(f, m, 1);
    mirrored.push_back(m);
  }
  const auto a = run(frames);
  const auto b = run(mirrored);
  std::vector<float> ey, ep, er;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].ok || !b[i].ok) continue;
    ey.push_back(std::abs(a[i].pose.yaw_deg + b[i].pose.yaw_deg));
    ep.push_back(std::abs(a[i].pose.pitch_deg - b[i].pose.pitch_deg));
    er.push_back(std::abs(a[i].pose.roll_deg + b[i].pose.roll_deg));
  }
  std::printf("mirror: %zu frames, median |yaw+yaw'| %.2f, |pitch-pitch'| %.2f, |roll+roll'| %.2f deg\n",
              ey.size(), median(ey), median(ep), median(er));
  ASSERT_GT(ey.size(), 100u);
  EXPECT_LE(median(ey), kMirrorToleranceDeg);
  EXPECT_LE(median(ep), kMirrorToleranceDeg);
  EXPECT_LE(median(er), kMirrorToleranceDeg);
}

TEST(Tracker, InPlaneRotationAddsToRoll) {
  const auto frames = test::carphone_gray();
  std::vector<cv::Mat> rotated;
  for (const auto& f : frames) {
    const cv::Mat big = test::upscale_640(f);
    // getRotationMatrix2D turns counter-clockwise on screen for positive angles; roll is
    // clockwise-positive, so rotate by -theta to add theta.
    const cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(319.5f, 239.5f), -kRotationDeg, 1.0);
    cv::Mat out;
    cv::warpAffine(big, out, m, big.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    rotated.push_back(out);
  }
  std::vector<cv::Mat> plain;
  for (const auto& f : frames) plain.push_back(test::upscale_640(f));
  const auto a = run(plain);
  const auto b = run(rotated);
  std::vector<float> err;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].ok && b[i].ok) err.push_back(std::abs(b[i].pose.roll_deg - a[i].pose.roll_deg - kRotationDeg));
  }
  std::printf("rotation by %.0f deg: %zu frames, median roll error %.2f deg\n", kRotationDeg,
              err.size(), median(err));
  ASSERT_GT(err.size(), 100u);
  EXPECT_LE(median(err), kRotationToleranceDeg);
}

TEST(Tracker, StillImageWithNoiseHasLittleJitter) {
  const cv::Mat base = test::upscale_640(test::carphone_gray().front());
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, kNoiseSigma);
  Tracker& t = tracker();
  t.reset();
  std::vector<Shape2D> pts;
  float iod = 0.f;
  for (int i = 0; i < kJitterFrames; ++i) {
    cv::Mat f(base.size(), CV_8UC1);
    for (int y = 0; y < f.rows; ++y) {
      for (int x = 0; x < f.cols; ++x) {
        f.at<unsigned char>(y, x) = cv::saturate_cast<unsigned char>(base.at<unsigned char>(y, x) + noise(rng));
      }
    }
    const FaceState s = t.process(f, test::frame_time(i));
    ASSERT_TRUE(s.ok) << "frame " << i << ": " << s.reason;
    pts.push_back(s.points);
    iod = (s.points.row(45) - s.points.row(36)).norm();
  }
  // Standard deviation over the frames after the filter settled (the first 10).
  Shape2D mean = Shape2D::Zero();
  const int from = 10;
  for (int i = from; i < kJitterFrames; ++i) mean += pts[i];
  mean /= static_cast<float>(kJitterFrames - from);
  double var = 0;
  for (int i = from; i < kJitterFrames; ++i) var += (pts[i] - mean).rowwise().squaredNorm().mean();
  const float sd = static_cast<float>(std::sqrt(var / (kJitterFrames - from)));
  std::printf("jitter: landmark std %.3f px = %.4f of the eye distance (%.1f px)\n", sd, sd / iod, iod);
  EXPECT_LE(sd / iod, kMaxJitter);
}

}  // namespace
}  // namespace guise::track
