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
#include "support/options.hpp"

namespace guise::track {
namespace {

constexpr int kCarphoneMinOk = 118;          // of 120 frames
constexpr float kRollVsEyeLineDeg = 3.f;     // median |roll - eye-line angle|
constexpr float kMinJumpsKept = 0.9f;        // fraction of +-40 px jumps without re-detection
constexpr int kShiftPx = 40;
constexpr int kOcclusionFrames = 10;
constexpr int kOcclusionMinFail = 9;
constexpr int kRecoveryFrames = 3;
constexpr float kOcclusionMargin = 0.1f;     // of the landmarks' extent, each side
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

// The upscaled clip jumps by +-jump px every 10 frames (offsets 0, +j, 0, -j, ...).
int jumps_kept(int jump, std::size_t& n_jumps) {
  const auto frames = test::carphone_gray();
  std::vector<cv::Mat> shifted;
  int offset = 0, sign = 1;
  std::vector<int> jump_frames;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i > 0 && i % 10 == 0) {
      if (offset == 0) { offset = sign * jump; sign = -sign; } else { offset = 0; }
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
  std::printf("shift re-init, %d px jumps: %d of %zu kept without re-detection\n", jump, kept,
              jump_frames.size());
  n_jumps = jump_frames.size();
  return kept;
}

TEST(Tracker, ReinitialisationFollowsFrameJumps) {
  std::size_t n = 0;
  const int kept = jumps_kept(kShiftPx, n);
  EXPECT_GE(kept, static_cast<int>(std::ceil(kMinJumpsKept * n)));
}

// Twice the required jump (offsets alternating +40 / -40): reported, same bar.
TEST(Tracker, ReinitialisationFollowsDoubleJumps) {
  std::size_t n = 0;
  const int kept = jumps_kept(2 * kShiftPx, n);
  EXPECT_GE(kept, static_cast<int>(std::ceil(kMinJumpsKept * n)));
}

TEST(Tracker, GreyBoxOverFaceFailsThenRecovers) {
  const auto frames = test::carphone_gray();
  const auto clean = run(frames);
  std::vector<cv::Mat> occluded;
  const int start = 40;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    cv::Mat f = frames[i].clone();
    if (static_cast<int>(i) >= start && static_cast<int>(i) < start + kOcclusionFrames) {
      // The whole face: the landmarks' bounding box and a margin (the detector-convention
      // box leaves the chin out).
      const Eigen::RowVector2f lo = clean[i].points.colwise().minCoeff();
      const Eigen::RowVector2f hi = clean[i].points.colwise().maxCoeff();
      const Eigen::RowVector2f m = kOcclusionMargin * (hi - lo);
      cv::rectangle(f, cv::Point(cvRound(lo.x() - m.x()), cvRound(lo.y() - m.y())),
                    cv::Point(cvRound(hi.x() + m.x()), cvRound(hi.y() + m.y())), cv::Scalar(128),
                    cv::FILLED);
    }
    occluded.push_back(f);
  }
  const auto states = run(occluded);
  int failed = 0;
  for (int i = start; i < start + kOcclusionFrames; ++i) {
    failed += !states[i].ok;
    std::printf("  occluded frame %d: ok %d reason %s\n", i, states[i].ok, states[i].reason.c_str());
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

// The same occlusion with the fit forced onto it (seeded from where the face was), so
// the failure checks, not NCC loss or the detector, must reject it.
TEST(Tracker, FitForcedOntoGreyBoxIsRejected) {
  const auto frames = test::carphone_gray();
  const auto clean = run(frames);
  Tracker& t = tracker();
  int rejected = 0, by_svm = 0;
  for (int i = 40; i < 40 + kOcclusionFrames; ++i) {
    cv::Mat f = frames[i].clone();
    const Eigen::RowVector2f lo = clean[i].points.colwise().minCoeff();
    const Eigen::RowVector2f hi = clean[i].points.colwise().maxCoeff();
    const Eigen::RowVector2f m = kOcclusionMargin * (hi - lo);
    cv::rectangle(f, cv::Point(cvRound(lo.x() - m.x()), cvRound(lo.y() - m.y())),
                  cv::Point(cvRound(hi.x() + m.x()), cvRound(hi.y() + m.y())), cv::Scalar(128),
                  cv::FILLED);
    t.reset();
    const FaceState s = t.acquire(f, cv::Rect(box_from_shape(clean[i].points)), test::frame_time(i));
    rejected += !s.ok;
    by_svm += s.reason == "failure-check";
    std::printf("  forced fit on grey box, frame %d: ok %d reason %s confidence %.2f\n", i, s.ok,
                s.reason.c_str(), s.confidence);
  }
  std::printf("forced fits on the grey box: %d of %d rejected (%d by the SVM itself)\n", rejected,
              kOcclusionFrames, by_svm);
  EXPECT_GE(rejected, kOcclusionMinFail);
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

namespace guise::track {
namespace {

TEST(TrackerBadInput, EmptyWrongTypeAndTinyFrames) {
  Tracker& t = tracker();
  t.reset();
  const FaceState e = t.process(cv::Mat(), 0);
  EXPECT_FALSE(e.ok);
  EXPECT_EQ(e.reason, "empty-frame");
  const FaceState c = t.process(cv::Mat(480, 640, CV_8UC3, cv::Scalar(1, 2, 3)), 0);
  EXPECT_FALSE(c.ok);
  EXPECT_EQ(c.reason, "not-gray8");
  const FaceState s = t.process(cv::Mat(16, 16, CV_8UC1, cv::Scalar(9)), 0);
  EXPECT_FALSE(s.ok);
  EXPECT_EQ(s.reason, "frame-too-small");
  const FaceState f = t.process(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.5)), 0);
  EXPECT_FALSE(f.ok);
}

TEST(TrackerBadInput, GreyAndNoiseFramesHaveNoFace) {
  Tracker& t = tracker();
  t.reset();
  const FaceState g = t.process(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), 0);
  EXPECT_FALSE(g.ok);
  EXPECT_EQ(g.reason, "no-face");
  cv::Mat noise(480, 640, CV_8UC1);
  cv::theRNG().state = 12345;
  cv::randu(noise, 0, 256);
  const FaceState n = t.process(noise, 1);
  EXPECT_FALSE(n.ok);
  EXPECT_FALSE(n.reason.empty());
}

TEST(TrackerBadInput, GreyFrameWhileTrackingLosesTheFace) {
  Tracker& t = tracker();
  t.reset();
  const auto frames = test::carphone_gray();
  ASSERT_TRUE(t.process(frames[0], 0).ok);
  const FaceState g = t.process(cv::Mat(frames[0].size(), CV_8UC1, cv::Scalar(128)), 1);
  EXPECT_FALSE(g.ok);
  EXPECT_FALSE(g.reason.empty());
  EXPECT_TRUE(t.process(frames[1], 2).ok);
}

TEST(TrackerBadInput, TinyFaceIsNotTracked) {
  Tracker& t = tracker();
  t.reset();
  cv::Mat small;
  cv::resize(test::carphone_gray().front(), small, cv::Size(64, 52), 0, 0, cv::INTER_AREA);
  const FaceState s = t.process(small, 0);
  EXPECT_FALSE(s.ok);
  std::printf("tiny face (64x52 frame): reason %s\n", s.reason.c_str());
  EXPECT_FALSE(s.reason.empty());
}

TEST(TrackerBadInput, FaceCutByTheBorder) {
  Tracker& t = tracker();
  t.reset();
  const cv::Mat f = test::upscale_640(test::carphone_gray().front());
  const FaceState whole = t.process(f, 0);
  ASSERT_TRUE(whole.ok);
  // Move the face so its centre is at the left border: half of it is outside.
  const float cx = whole.points.col(0).mean();
  cv::Mat cut;
  const cv::Matx23f m(1.f, 0.f, -cx, 0.f, 1.f, 0.f);
  cv::warpAffine(f, cut, m, f.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  t.reset();
  const FaceState s = t.process(cut, 1);
  std::printf("face cut by the border: ok %d reason %s\n", s.ok, s.reason.c_str());
  EXPECT_FALSE(s.ok);
  EXPECT_FALSE(s.reason.empty());
}

// Two people: start on the larger, then keep that one even when the other grows.
TEST(TrackerBadInput, SeveralFacesKeepsTheTrackedOne) {
  Tracker& t = tracker();
  t.reset();
  const auto frames = test::carphone_gray();
  auto two = [&](int i, double right_scale) {
    cv::Mat left, right, canvas(480, 960, CV_8UC1, cv::Scalar(90));
    cv::resize(frames[i], left, cv::Size(440, 360));
    cv::resize(frames[i], right, cv::Size(), 2.5 * right_scale / 1.0, 2.5 * right_scale);
    left.copyTo(canvas(cv::Rect(0, 0, left.cols, left.rows)));
    const cv::Rect r(960 - right.cols, 0, right.cols, std::min(480, right.rows));
    right(cv::Rect(0, 0, r.width, r.height)).copyTo(canvas(r));
    return canvas;
  };
  const FaceState first = t.process(two(0, 0.8), 0);  // right copy smaller
  ASSERT_TRUE(first.ok) << first.reason;
  EXPECT_LT(first.points.col(0).mean(), 440.f) << "started on the smaller face";
  int on_left = 0;
  for (int i = 1; i < 20; ++i) {
    const FaceState s = t.process(two(i, 1.05), test::frame_time(i));  // now the right one is larger
    on_left += s.ok && s.points.col(0).mean() < 440.f;
  }
  EXPECT_EQ(on_left, 19) << "jumped to the other person";
}

// Every tracker option, nested ones included, is checked before a model is read.
TEST(TrackerOptions, DefaultsAreValidAndEachBadFieldIsNamed) {
  const TrackerOptions ok;
  ASSERT_TRUE(ok.validate().ok()) << ok.validate().error().message;
  using O = TrackerOptions;
  guise::test::expect_refused(ok, [](O& o) { o.min_ncc = 1.5f; }, "min_ncc");
  guise::test::expect_refused(ok, [](O& o) { o.frame_interval_s = std::nanf(""); }, "frame_interval_s");
  guise::test::expect_refused(ok, [](O& o) { o.max_scale_jump = 0.9f; }, "max_scale_jump");
  guise::test::expect_refused(ok, [](O& o) { o.detector.min_face_fraction = 0; }, "min_face_fraction");
  guise::test::expect_refused(ok, [](O& o) { o.face_choice.switch_checks = 0; }, "switch_checks");
  guise::test::expect_refused(ok, [](O& o) { o.face_choice.switch_area_ratio = 0.5f; }, "switch_area_ratio");
  guise::test::expect_refused(ok, [](O& o) { o.reinit.max_radius = 0.1f; }, "max_radius");
  guise::test::expect_refused(ok, [](O& o) { o.shape_fit.iterations = 0; }, "iterations");
  guise::test::expect_refused(ok, [](O& o) { o.point_smoothing.face.min_cutoff_hz = 0; }, "min_cutoff_hz");
  guise::test::expect_refused(ok, [](O& o) { o.point_smoothing.expression_d_cutoff_hz = -1; },
                       "expression_d_cutoff_hz");
  guise::test::expect_refused(ok, [](O& o) { o.gaze_smoothing.beta = 2000; }, "gaze smoothing options");

  O bad = ok;
  bad.min_ncc = std::nanf("");
  bad.predictor_path = "/nonexistent/predictor.dat";
  const auto t = Tracker::create(bad);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().message.find("min_ncc"), std::string::npos)
      << "the options are checked before the model is looked for: " << t.error().message;
}

}  // namespace
}  // namespace guise::track
