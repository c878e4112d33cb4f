#include "pipeline/expression_capture.hpp"

#include <random>

#include <gtest/gtest.h>

#include "avatar/avatar.hpp"
#include "core/landmarks.hpp"
#include "track/shape_model.hpp"

namespace guise::pipeline {
namespace {

using Kind = CaptureEvent::Kind;
constexpr std::int64_t kFrameNs = 33'333'333;  // 30 fps
constexpr float kMm = 60.f;                    // the layout's unit in model millimetres

// A face in model millimetres: the built-ins' layout, flat; \p smile moves the mouth
// corners up and out by that many millimetres.
track::Shape3D face_shape(float smile) {
  track::Shape3D x = track::Shape3D::Zero();
  x.leftCols<2>() = avatar::canonical_layout() * kMm;
  for (int i : {landmark::kMouthRight, landmark::kMouthLeft, landmark::kInnerRight, landmark::kInnerLeft}) {
    x(i, 0) += (x(i, 0) < 0 ? -1.f : 1.f) * smile;
    x(i, 1) -= smile;
  }
  return x;
}

// One tracked frame of \p shape seen with \p yaw_deg, plus a little seeded noise.
track::FaceState frame(const track::Shape3D& shape, float yaw_deg, std::int64_t t, std::mt19937& rng,
                       bool ok = true) {
  std::normal_distribution<float> noise(0.f, 0.3f);
  track::FaceState f;
  f.ok = ok;
  f.reason = ok ? "" : "lost";
  f.timestamp_ns = t;
  f.pose = {yaw_deg, 0.f, 0.f, 2.f, 320.f, 240.f};
  f.shape3d = shape;
  const Eigen::Matrix3f r = track::rotation_from_euler(yaw_deg, 0.f, 0.f);
  for (int i = 0; i < kNumPoints; ++i) {
    const Eigen::Vector3f q = 2.f * (r * shape.row(i).transpose());
    f.points(i, 0) = q.x() + 320.f + noise(rng);
    f.points(i, 1) = q.y() + 240.f + noise(rng);
  }
  for (auto& e : f.eyes) e.openness = 0.3f;
  return f;
}

struct Session {
  std::vector<CaptureEvent> events;
  std::int64_t t = 0;
};

// Feeds \p seconds of frames made by \p make(t) to \p c.
template <typename Make>
void feed(ExpressionCapture& c, Session& run, double seconds, Make make) {
  const std::array<cv::Point2f, 2> gaze{cv::Point2f(0.02f, 0.f), cv::Point2f(-0.01f, 0.f)};
  for (int n = 0; n < static_cast<int>(seconds * 30); ++n, run.t += kFrameNs) {
    c.add(make(run.t), gaze, run.events);
  }
}

std::vector<CaptureEvent> of_kind(const Session& run, Kind k) {
  std::vector<CaptureEvent> v;
  for (const auto& e : run.events) {
    if (e.kind == k) v.push_back(e);
  }
  return v;
}

TEST(ExpressionCapture, CapturesTheNeutralThenEachExpressionAsTheMedianOfItsHold) {
  auto c = ExpressionCapture::create({"joy"});
  ASSERT_TRUE(c.ok()) << c.error().message;
  std::mt19937 rng(5);
  Session run;
  // Each step: 1.5 s prompt and countdown, then a 2 s hold.
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(0), 0, t, rng); });
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(10), 5, t, rng); });
  ASSERT_TRUE(c->succeeded());
  auto p = c->result();
  ASSERT_TRUE(p);
  EXPECT_LT((p->neutral - face_shape(0)).cwiseAbs().maxCoeff(), 0.3f) << "the median of the hold";
  ASSERT_EQ(p->expressions.size(), 1u);
  EXPECT_EQ(p->expressions[0].name, "joy");
  EXPECT_LT((p->expressions[0].shape - face_shape(10)).cwiseAbs().maxCoeff(), 0.3f)
      << "a turn within 15 degrees is removed with the pose";
  EXPECT_NEAR(p->eye_openness[0], 0.3f, 1e-6f);
  EXPECT_NEAR(p->gaze[0][0], 0.02f, 1e-6f);
  EXPECT_EQ(p->captured.size(), 20u);

  // What the user was told: a prompt counting down 2, 1 (1.5 s), hold, accepted, for each
  // step, then done.
  const auto prepare = of_kind(run, Kind::kPrepare);
  ASSERT_EQ(prepare.size(), 4u);
  EXPECT_EQ(prepare[0].step, "neutral");
  EXPECT_EQ(prepare[0].seconds_left, 2);
  EXPECT_EQ(prepare[1].seconds_left, 1);
  EXPECT_EQ(prepare[2].step, "joy");
  EXPECT_EQ(prepare[2].message, ExpressionCapture::prompt("joy"));
  const auto hold = of_kind(run, Kind::kHold);  // 2, 1 for each step
  ASSERT_EQ(hold.size(), 4u);
  EXPECT_EQ(hold[0].seconds_left, 2);
  EXPECT_EQ(hold[1].seconds_left, 1);
  EXPECT_EQ(of_kind(run, Kind::kAccepted).size(), 2u);
  EXPECT_TRUE(of_kind(run, Kind::kRefused).empty());
  ASSERT_EQ(run.events.back().kind, Kind::kDone);
  EXPECT_EQ(run.events.back().steps, 2);
}

TEST(ExpressionCapture, RefusesATurnedHeadALostFaceAndTooLittleChangeThenTakesARedo) {
  auto c = ExpressionCapture::create({"joy"});
  ASSERT_TRUE(c.ok());
  std::mt19937 rng(6);
  Session run;
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(0), 25, t, rng); });
  auto refused = of_kind(run, Kind::kRefused);
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_EQ(refused[0].step, "neutral");
  EXPECT_NE(refused[0].message.find("the head was turned 25° (more than 15°)"), std::string::npos)
      << refused[0].message;
  // Redone at once: this time the face is lost.
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(0), 0, t, rng, false); });
  refused = of_kind(run, Kind::kRefused);
  ASSERT_EQ(refused.size(), 2u);
  EXPECT_EQ(refused[1].attempt, 2);
  EXPECT_NE(refused[1].message.find("the face was lost"), std::string::npos) << refused[1].message;
  // The third attempt is good; the joy then barely moves: refused as too little change.
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(0), 0, t, rng); });
  EXPECT_EQ(of_kind(run, Kind::kAccepted).size(), 1u);
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(0.3f), 0, t, rng); });
  refused = of_kind(run, Kind::kRefused);
  ASSERT_EQ(refused.size(), 3u);
  EXPECT_EQ(refused[2].step, "joy");
  EXPECT_NE(refused[2].message.find("too little change from the neutral face"), std::string::npos)
      << refused[2].message;
  EXPECT_FALSE(c->finished());
  feed(*c, run, 3.6, [&](std::int64_t t) { return frame(face_shape(10), 0, t, rng); });
  EXPECT_TRUE(c->succeeded());
}

TEST(ExpressionCapture, FailsAfterTheLastAttemptAndSavesNothing) {
  ExpressionCaptureOptions o;
  o.max_attempts = 2;
  auto c = ExpressionCapture::create({"surprise"}, o);
  ASSERT_TRUE(c.ok());
  std::mt19937 rng(7);
  Session run;
  feed(*c, run, 8, [&](std::int64_t t) { return frame(face_shape(0), 40, t, rng); });
  EXPECT_TRUE(c->finished());
  EXPECT_FALSE(c->succeeded());
  EXPECT_FALSE(c->result());
  ASSERT_EQ(run.events.back().kind, Kind::kFailed);
  EXPECT_NE(run.events.back().message.find("refused 2 times"), std::string::npos);
  EXPECT_NE(run.events.back().message.find("nothing was saved"), std::string::npos);
}

TEST(ExpressionCapture, RefusesBadNamesAndOptions) {
  EXPECT_FALSE(ExpressionCapture::create({}).ok());
  for (const char* bad : {"neutral", "../x", "", "a b"}) {
    auto c = ExpressionCapture::create({bad});
    ASSERT_FALSE(c.ok()) << bad;
    EXPECT_NE(c.error().message.find("is not an expression name"), std::string::npos);
  }
  auto twice = ExpressionCapture::create({"joy", "joy"});
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.error().message.find("named twice"), std::string::npos);
  ExpressionCaptureOptions o;
  o.hold_s = 0;
  auto c = ExpressionCapture::create({"joy"}, o);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("hold_s"), std::string::npos) << c.error().message;
}

}  // namespace
}  // namespace guise::pipeline
