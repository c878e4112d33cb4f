#include "transfer/transfer.hpp"

#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "avatar/avatar.hpp"
#include "transfer_support.hpp"
#include "support/options.hpp"

namespace guise::transfer {
namespace {

constexpr float kNeutralTolPx = 1e-2f;
constexpr float kSemanticTol = 5e-2f;

const avatar::Avatar& cartoon() {
  static const avatar::Avatar a = *avatar::make_builtin_avatar("cartoon", 512);
  return a;
}

track::Shape3D jaw_open(const track::Shape3D& n, float mm) {
  track::Shape3D x = n;
  x += mm * fap_field(12, FapUnits{1, 1, 1, 1, 1});  // mode 12 is FAP 3 open_jaw
  return x;
}

struct Registered {
  Transfer t{test::model()};
  track::FaceState neutral = test::face_state(test::model().mean, 5.f, -3.f, 2.f, 2.5f, {320, 240});
  Registered() {
    EXPECT_TRUE(t.register_avatar(cartoon()).ok());
    EXPECT_TRUE(t.register_user(neutral).ok());
  }
};

TEST(Transfer, NeutralUserGivesTheAvatarsOwnLandmarks) {
  Registered r;
  EXPECT_EQ(fap_table()[12].number, 3);
  const track::Shape2D x = r.t.apply(r.neutral);
  EXPECT_LT((x - cartoon().landmarks).cwiseAbs().maxCoeff(), kNeutralTolPx);
  EXPECT_EQ(r.t.semantic_pairs(), 6);
}

TEST(Transfer, IsBitIdenticalForTheSameInputs) {
  Registered a, b;
  const track::FaceState f = test::face_state(jaw_open(test::model().mean, 8), 12, 4, -6, 2.6f, {330, 250});
  const track::Shape2D x1 = a.t.apply(f), x2 = a.t.apply(f), x3 = b.t.apply(f);
  EXPECT_EQ(0, std::memcmp(x1.data(), x2.data(), sizeof(float) * x1.size()));
  EXPECT_EQ(0, std::memcmp(x1.data(), x3.data(), sizeof(float) * x1.size()));
}

TEST(Transfer, UserOpeningTheJawOpensTheAvatarsMouth) {
  Registered r;
  const track::Shape2D n = r.t.apply(r.neutral);
  const track::FaceState f = test::face_state(jaw_open(test::model().mean, 10), 5.f, -3.f, 2.f, 2.5f, {320, 240});
  const track::Shape2D x = r.t.apply(f);
  // Inner lower lip (66) and chin (8) go down in the avatar image; the brows stay.
  EXPECT_GT(x(66, 1) - n(66, 1), 3.f);
  EXPECT_GT(x(8, 1) - n(8, 1), 3.f);
  EXPECT_LT((x.middleRows<10>(17) - n.middleRows<10>(17)).cwiseAbs().maxCoeff(), 1.f);
}

TEST(Transfer, HeadTranslationIsDampedIntoTheAvatarFrame) {
  TransferOptions o;
  o.translation_gain = 0.5f;
  o.scale_gain = 0.f;
  Transfer t(test::model(), o);
  ASSERT_TRUE(t.register_avatar(cartoon()).ok());
  const auto neutral = test::face_state(test::model().mean, 0, 0, 0, 2.f, {300, 200});
  ASSERT_TRUE(t.register_user(neutral).ok());
  const auto moved = test::face_state(test::model().mean, 0, 0, 0, 2.f, {340, 200});
  const track::Shape2D a = t.apply(neutral), b = t.apply(moved);
  const float avatar_scale = t.avatar_lift().pose.scale;
  // 40 px of the user = 20 mm of face; half of it, in avatar pixels.
  const float expect = 0.5f * 40.f / 2.f * avatar_scale;
  EXPECT_NEAR((b - a).col(0).mean(), expect, 1e-2f * expect);
  EXPECT_NEAR((b - a).col(1).mean(), 0.f, 1e-2f);
}

TEST(Transfer, HeadYawTurnsTheAvatarLikeTheUser) {
  Registered r;
  const track::Shape2D n = r.t.apply(r.neutral);
  const auto turned = test::face_state(test::model().mean, 25.f, -3.f, 2.f, 2.5f, {320, 240});
  const track::Shape2D x = r.t.apply(turned);
  // The nose tip (30) moves against the face outline the way it does on the user.
  auto nose_offset = [](const track::Shape2D& s) { return s(30, 0) - 0.5f * (s(0, 0) + s(16, 0)); };
  const float user = nose_offset(turned.points) - nose_offset(r.neutral.points);
  const float av = nose_offset(x) - nose_offset(n);
  EXPECT_GT(std::abs(av), 5.f);
  EXPECT_GT(user * av, 0.f) << user << " " << av;
}

TEST(Transfer, FailedRegistrationKeepsThePreviousAvatar) {
  Registered r;
  const Mapping before = r.t.mapping();
  avatar::Avatar bad = cartoon();
  bad.landmarks(3, 1) = std::nanf("");
  auto res = r.t.register_avatar(bad);
  ASSERT_FALSE(res.ok());
  EXPECT_NE(res.error().message.find("cartoon"), std::string::npos);
  EXPECT_EQ(r.t.mapping(), before);
  EXPECT_LT((r.t.apply(r.neutral) - cartoon().landmarks).cwiseAbs().maxCoeff(), kNeutralTolPx);
}

TEST(Transfer, WithoutAUserTheAvatarHoldsItsNeutral) {
  Transfer t(test::model());
  ASSERT_TRUE(t.register_avatar(cartoon()).ok());
  const auto f = test::face_state(jaw_open(test::model().mean, 10), 0, 0, 0, 2.f, {300, 200});
  EXPECT_EQ(t.apply(f), cartoon().landmarks);
}

TEST(Transfer, KeyframePairsJoinTheSemanticTerm) {
  avatar::Avatar a = cartoon();
  avatar::Keyframe k{"pout", a.landmarks};
  for (int i = 48; i < 68; ++i) k.landmarks(i, 0) = 0.8f * (k.landmarks(i, 0) - 256.f) + 256.f;
  a.keyframes.push_back(k);
  // The semantic term alone: without the residual of the user's movement outside Phi, and
  // eq. 9 as written (this pair's lip movement and lip narrowing need a gain above the
  // default bound, and parts of its 3 mm move fall below the default noise floor).
  TransferOptions o;
  o.residual_weight = 0.f;
  o.max_gain = 0.f;
  o.noise_floor = 0.f;
  Transfer t(test::model(), o);
  ASSERT_TRUE(t.register_avatar(a).ok());
  const auto neutral = test::face_state(test::model().mean, 0, 0, 0, 2.f, {300, 200});
  track::Shape3D up = test::model().mean;
  for (int i = 57; i < 60; ++i) up(i, 1) -= 3.f;  // a different motion on the user's side
  const track::FaceState pout = test::face_state(up, 0, 0, 0, 2.f, {300, 200});
  const auto ux = expression_from("pout", pout);
  ASSERT_TRUE(ux.ok());
  ASSERT_TRUE(t.register_user(neutral, {*ux}).ok());
  track::FaceState lost = pout;
  lost.ok = false;
  lost.reason = "lost";
  ASSERT_FALSE(expression_from("pout", lost).ok()) << "a frame without a face is no expression";
  EXPECT_EQ(t.semantic_pairs(), 7);
  // The user's recorded expression produces the avatar's keyframe as far as the generic
  // basis spans it: x-bar + Phi Phi^T (x_k - x-bar), posed like the avatar.
  const Lifted& l = t.avatar_lift();
  const ShapeVec xk = vectorize(pose_normalise(k.landmarks, l.fit.shape3d, l.pose));
  const ShapeVec xbar = vectorize(l.shape);
  const ShapeVec proj = xbar + generic_basis() * (generic_basis().transpose() * (xk - xbar));
  const track::Shape2D expect = test::project(unvectorize(proj), l.pose.rotation, l.pose.scale, l.pose.t);
  const track::Shape2D x = t.apply(pout);
  EXPECT_LT((x - expect).cwiseAbs().maxCoeff(), kSemanticTol);
  EXPECT_GT((x - cartoon().landmarks).cwiseAbs().maxCoeff(), 1.f);
}

// What the FAP basis cannot express (here the jaw contour at point 2 and the nose wing at
// 31, which no FAP moves) reaches the avatar through the residual, in face units.
TEST(Transfer, MovementOutsideTheBasisReachesTheAvatarThroughTheResidual) {
  track::Shape3D moved = test::model().mean;
  moved(2, 0) -= 4.f;  // millimetres
  moved(31, 1) += 3.f;
  for (float w : {0.f, 1.f}) {
    TransferOptions o;
    o.residual_weight = w;
    Transfer t(test::model(), o);
    ASSERT_TRUE(t.register_avatar(cartoon()).ok());
    const auto neutral = test::face_state(test::model().mean, 0, 0, 0, 2.f, {300, 200});
    ASSERT_TRUE(t.register_user(neutral).ok());
    const track::Shape2D n = t.apply(neutral);
    const track::Shape2D x = t.apply(test::face_state(moved, 0, 0, 0, 2.f, {300, 200}));
    const float s = t.avatar_lift().pose.scale;  // avatar pixels per millimetre
    if (w == 0.f) {
      EXPECT_LT(std::abs(x(2, 0) - n(2, 0)), 1e-3f);
      EXPECT_LT(std::abs(x(31, 1) - n(31, 1)), 1e-3f);
    } else {
      EXPECT_NEAR(x(2, 0) - n(2, 0), -4.f * s, 0.05f * 4.f * s);
      EXPECT_NEAR(x(31, 1) - n(31, 1), 3.f * s, 0.05f * 3.f * s);
    }
    // Nothing else moves.
    track::Shape2D rest = x - n;
    rest.row(2).setZero();
    rest.row(31).setZero();
    EXPECT_LT(rest.cwiseAbs().maxCoeff(), 1e-3f) << "weight " << w;
  }
}

TEST(NeutralCapture, AveragesTheCalmestFramesOfTheFirstSeconds) {
  NeutralCaptureOptions o;
  o.window_s = 2.0;
  NeutralCapture cap(o);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> talk(0.f, 1.f);
  const track::Shape3D neutral = test::model().mean;
  bool ready = false;
  for (int f = 0; f < 90 && !ready; ++f) {
    const bool expressive = f % 5 == 0;  // 20 % of the frames smile or talk
    track::Shape3D s = expressive ? jaw_open(neutral, 4.f * talk(rng) + 2.f) : neutral;
    auto st = test::face_state(s, 3, -2, 1, 2.f, {300, 200}, f * 33'333'333LL);
    ready = cap.add(st);
    EXPECT_EQ(ready, f * 33'333'333LL >= 2'000'000'000LL) << f;
  }
  ASSERT_TRUE(ready);
  auto n = cap.result();
  ASSERT_TRUE(n.has_value());
  const UserNeutral truth = neutral_from(test::face_state(neutral, 3, -2, 1, 2.f, {300, 200}));
  EXPECT_LT((n->shape - truth.shape).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_NEAR(n->pose.scale, 2.f, 1e-4f);
  track::FaceState lost;
  EXPECT_TRUE(cap.add(lost));  // lost frames are ignored
}

TEST(TransferOptions, DefaultsAreValidAndEachBadFieldIsNamed) {
  ASSERT_TRUE(TransferOptions{}.validate().ok());
  ASSERT_TRUE(NeutralCaptureOptions{}.validate().ok());
  ASSERT_TRUE(KrrOptions{}.validate().ok());
  using O = TransferOptions;
  guise::test::expect_refused(O{}, [](O& o) { o.alpha = -1; }, "alpha");
  guise::test::expect_refused(O{}, [](O& o) { o.max_gain = 0.5f; }, "max_gain");
  guise::test::expect_refused(O{}, [](O& o) { o.max_gain = std::nanf(""); }, "max_gain");
  guise::test::expect_refused(O{}, [](O& o) { o.noise_floor = -1.f; }, "noise_floor");
  guise::test::expect_refused(O{}, [](O& o) { o.noise_floor = std::nanf(""); }, "noise_floor");
  guise::test::expect_refused(O{}, [](O& o) { o.translation_gain = std::nanf(""); }, "translation_gain");
  guise::test::expect_refused(O{}, [](O& o) { o.lift.iterations = 0; }, "iterations");
  guise::test::expect_refused(O{}, [](O& o) { o.lift.min_sigma_mm = 0; }, "min_sigma_mm");
  using N = NeutralCaptureOptions;
  guise::test::expect_refused(N{}, [](N& o) { o.capacity = 3; }, "capacity");
  guise::test::expect_refused(N{}, [](N& o) { o.calm_fraction = 0; }, "calm_fraction");
  using K = KrrOptions;
  guise::test::expect_refused(K{}, [](K& o) { o.lambdas.clear(); }, "lambdas");
  guise::test::expect_refused(K{}, [](K& o) { o.width_factors.push_back(-1); }, "width_factors");

  O bad;
  bad.scale_gain = 3;
  const auto t = Transfer::create({}, bad);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().message.find("scale_gain"), std::string::npos) << t.error().message;
}

}  // namespace
}  // namespace guise::transfer
