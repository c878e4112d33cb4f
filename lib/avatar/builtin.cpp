// Built-in avatars, drawn by code from one canonical 68-point layout so that their
// landmarks and pupils are exact. Human-like in layout, visibly not human.
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "avatar/avatar.hpp"

namespace guise::avatar {
namespace {

constexpr double kPi = std::numbers::pi;

Landmarks make_layout() {
  Landmarks p;
  // Jaw 0-16: from the face's right (image left) round the chin.
  for (int i = landmark::kJaw.first; i <= landmark::kJaw.last(); ++i) {
    const double t = kPi * i / 16.0;
    p.row(i) << static_cast<float>(-std::cos(t) * 0.98), static_cast<float>(-0.12 + std::sin(t) * 1.28);
  }
  // Brows 17-21 (right) and 22-26 (left): arcs above the eyes.
  for (int k = 0; k < 5; ++k) {
    const double x = 0.18 + 0.17 * k;
    const double arch = 0.1 * std::sin(kPi * (k + 0.6) / 5.2);
    p.row(landmark::kRightBrow.last() - k) << static_cast<float>(-x), static_cast<float>(-0.5 - arch);
    p.row(landmark::kLeftBrow.first + k) << static_cast<float>(x), static_cast<float>(-0.5 - arch);
  }
  // Nose bridge 27-30, nostrils 31-35.
  for (int k = 0; k < 4; ++k) {
    p.row(landmark::kNoseBridge.first + k) << 0.f, static_cast<float>(-0.28 + 0.16 * k);
  }
  const float nx[5] = {-0.2f, -0.1f, 0.f, 0.1f, 0.2f};
  const float ny[5] = {0.27f, 0.3f, 0.32f, 0.3f, 0.27f};
  for (int k = 0; k < 5; ++k) p.row(landmark::kNostrils.first + k) << nx[k], ny[k];
  // Eyes: 36 outer, 37-38 upper lid, 39 inner, 40-41 lower lid (right eye); mirrored left.
  const float ex[6] = {-0.66f, -0.54f, -0.38f, -0.26f, -0.38f, -0.54f};
  const float ey[6] = {-0.28f, -0.37f, -0.37f, -0.28f, -0.2f, -0.2f};
  for (int k = 0; k < 6; ++k) p.row(landmark::kRightEye.first + k) << ex[k], ey[k];
  const int mirror[6] = {45, 44, 43, 42, 47, 46};
  for (int k = 0; k < 6; ++k) p.row(mirror[k]) << -ex[k], ey[k];
  // Outer lips 48-59, inner lips 60-67 (slightly parted so the interior exists).
  const float ox[12] = {-0.4f, -0.26f, -0.1f, 0.f, 0.1f, 0.26f, 0.4f, 0.26f, 0.1f, 0.f, -0.1f, -0.26f};
  const float oy[12] = {0.6f, 0.53f, 0.5f, 0.52f, 0.5f, 0.53f, 0.6f, 0.7f, 0.74f, 0.75f, 0.74f, 0.7f};
  for (int k = 0; k < 12; ++k) p.row(landmark::kOuterLips.first + k) << ox[k], oy[k];
  const float ix[8] = {-0.33f, -0.1f, 0.f, 0.1f, 0.33f, 0.1f, 0.f, -0.1f};
  const float iy[8] = {0.6f, 0.585f, 0.59f, 0.585f, 0.6f, 0.615f, 0.62f, 0.615f};
  for (int k = 0; k < 8; ++k) p.row(landmark::kInnerLips.first + k) << ix[k], iy[k];
  return p;
}

struct Style {
  cv::Scalar background, skin, skin_edge, brow, lips, mouth, sclera, iris;
  bool robot = false;
};

// The built-ins' expression keyframes, made by hand in the layout's units (the face is 2
// wide, y down): each is a list of moves of named points, "out" away from the face's
// midline (mirrored on the two sides), "up" against y. A style scales them (the cartoon
// exaggerates, the porcelain mask is restrained) and the robot moves like a machine: its
// brows as rigid bars. Its mouth moves as the others' do, sideways included, so that a
// user's joy (lips widening) pairs with a widening mouth (docs/rendering.md, "Quality").
struct Move {
  std::initializer_list<int> points;
  float out, up;
};
struct ExpressionMoves {
  const char* name;
  std::initializer_list<Move> moves;
};

const std::initializer_list<ExpressionMoves>& expression_moves() {
  using namespace landmark;
  static const std::initializer_list<ExpressionMoves> table = {
      // A smile with the eyes: the corners out and up, the lips parted a little, the cheeks
      // pushing the lower lids up.
      {"joy",
       {{{kMouthRight, kMouthLeft, kInnerRight, kInnerLeft}, 0.07f, 0.09f},
        {{49, 53}, 0.04f, 0.05f},
        {{59, 55}, 0.04f, 0.04f},
        {{50, 51, 52, 61, 62, 63}, 0.f, 0.02f},
        {{56, 57, 58}, 0.f, -0.02f},
        {{65, 66, 67}, 0.f, -0.03f},
        {{40, 41, 46, 47}, 0.f, 0.025f},
        {{37, 38, 43, 44}, 0.f, -0.01f},
        {{17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0.f, 0.015f}}},
      // Brows high, lids wide, the jaw dropped into an O.
      {"surprise",
       {{{17, 18, 19, 20, 23, 24, 25, 26}, 0.f, 0.12f},
        {{21, 22}, 0.f, 0.13f},
        {{37, 38, 43, 44}, 0.f, 0.045f},
        {{40, 41, 46, 47}, 0.f, -0.01f},
        {{kMouthRight, kMouthLeft, kInnerRight, kInnerLeft}, -0.08f, -0.06f},
        {{49, 50, 51, 52, 53, 61, 62, 63}, 0.f, 0.02f},
        {{55, 59}, -0.02f, -0.12f},
        {{56, 57, 58, 65, 66, 67}, 0.f, -0.2f},
        {{kChin}, 0.f, -0.2f},
        {{7, 9}, 0.f, -0.18f},
        {{6, 10}, 0.f, -0.14f},
        {{5, 11}, 0.f, -0.09f},
        {{4, 12}, 0.f, -0.04f}}},
      // Brows drawn down and together, lids narrowed, lips pressed, nostrils flared.
      {"anger",
       {{{21, 22}, -0.04f, -0.1f},
        {{20, 23}, -0.02f, -0.07f},
        {{19, 24}, 0.f, -0.04f},
        {{18, 25}, 0.f, -0.01f},
        {{17, 26}, 0.f, 0.01f},
        {{37, 38, 43, 44}, 0.f, -0.03f},
        {{40, 41, 46, 47}, 0.f, 0.015f},
        {{61, 62, 63}, 0.f, -0.012f},
        {{65, 66, 67}, 0.f, 0.012f},
        {{kMouthRight, kMouthLeft, kInnerRight, kInnerLeft}, -0.03f, -0.03f},
        {{50, 51, 52}, 0.f, -0.01f},
        {{56, 57, 58}, 0.f, 0.02f},
        {{31, 35}, 0.025f, 0.f}}},
  };
  return table;
}

float style_amplitude(std::string_view name) {
  if (name == "cartoon") return 1.5f;
  if (name == "mask") return 0.85f;
  return 1.f;
}

// The keyframe \p e of the layout \p c, in the layout's units.
Landmarks keyframe_layout(const Landmarks& c, const ExpressionMoves& e, float amplitude, bool robot) {
  Landmarks d = Landmarks::Zero();
  for (const Move& m : e.moves) {
    for (int i : m.points) {
      const float side = c(i, 0) < 0.f ? -1.f : c(i, 0) > 0.f ? 1.f : 0.f;
      d(i, 0) += side * m.out * amplitude;
      d(i, 1) -= m.up * amplitude;
    }
  }
  if (robot) {
    // Each brow a straight bar: its move the best line through the points' moves (it
    // shifts and tilts, it does not bend).
    for (PointRange brow : {landmark::kRightBrow, landmark::kLeftBrow}) {
      const Eigen::VectorXf x = c.col(0).segment(brow.first, brow.count);
      const Eigen::VectorXf dy = d.col(1).segment(brow.first, brow.count);
      const float xm = x.mean(), dym = dy.mean(), dxm = d.col(0).segment(brow.first, brow.count).mean();
      const Eigen::VectorXf xc = x.array() - xm;
      const float slope = xc.dot(dy) / xc.squaredNorm();
      for (int i = brow.first; i < brow.end(); ++i) {
        d(i, 0) = dxm;
        d(i, 1) = dym + slope * (c(i, 0) - xm);
      }
    }
  }
  return c + d;
}

Style style_for(std::string_view name) {
  if (name == "mask") {  // a porcelain carnival mask on deep purple
    return {{70, 20, 45}, {235, 240, 245}, {40, 170, 210}, {60, 120, 160}, {50, 40, 190},
            {30, 20, 40}, {250, 250, 250}, {150, 90, 30}};
  }
  // A yellow cartoon face on a deep blue: in grey the face (205) stands out from it (77) as
  // a real face does from a room; on the light sky blue it had before (180), face
  // landmarkers lost the jaw line of a turned head (docs/rendering.md, "Quality").
  if (name == "cartoon") {
    return {{160, 90, 20}, {60, 210, 250}, {20, 120, 200}, {30, 60, 90}, {60, 60, 200},
            {40, 30, 90}, {255, 255, 255}, {60, 140, 40}};
  }
  // robot: brushed steel on dark teal; eyes of white glass with a blue LED ring round a
  // dark lens, so that, as on the other avatars and on people, the pupil is the darkest
  // part of the eye and the sclera its brightest (with white pupils on a dark sclera the
  // gaze read backwards)
  return {{70, 60, 20}, {175, 170, 165}, {90, 85, 80}, {60, 60, 60}, {80, 80, 80},
          {25, 25, 25}, {235, 230, 220}, {170, 110, 0}, true};
}

std::vector<cv::Point> poly(const Landmarks& p, PointRange r) {
  std::vector<cv::Point> v;
  for (int i = r.first; i < r.end(); ++i) v.emplace_back(cvRound(p(i, 0) * 16), cvRound(p(i, 1) * 16));
  return v;
}

void fill(cv::Mat& img, const std::vector<cv::Point>& pts, const cv::Scalar& c) {
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, c, cv::LINE_AA, 4);
}

}  // namespace

const Landmarks& canonical_layout() {
  static const Landmarks layout = make_layout();
  return layout;
}

const std::vector<std::string>& builtin_avatar_names() {
  static const std::vector<std::string> names = {"mask", "cartoon", "robot"};
  return names;
}

Result<Avatar> make_builtin_avatar(std::string_view name, int size) {
  bool known = false;
  for (const auto& n : builtin_avatar_names()) known = known || n == name;
  if (!known) {
    return make_error(Errc::kNotFound, fmt::format("no built-in avatar '{}'; built-in avatars: "
                                                   "mask, cartoon, robot", name));
  }
  if (size < 64 || size > 4096) {
    return make_error(Errc::kInvalidArgument, fmt::format("avatar size {} is outside 64..4096", size));
  }
  const Style st = style_for(name);
  Avatar a;
  a.name = std::string(name);
  a.image.create(size, size, CV_8UC3);
  a.image.setTo(st.background);
  // Face units -> pixels: the face (2 units wide) spans 45% of the image, a bit above centre.
  const float scale = 0.225f * static_cast<float>(size);
  const cv::Point2f centre(0.5f * static_cast<float>(size), 0.42f * static_cast<float>(size));
  const Landmarks& c = canonical_layout();
  a.landmarks.col(0) = c.col(0).array() * scale + centre.x;
  a.landmarks.col(1) = c.col(1).array() * scale + centre.y;
  for (const ExpressionMoves& e : expression_moves()) {
    const Landmarks k = keyframe_layout(c, e, style_amplitude(name), st.robot);
    Keyframe key{e.name, k};
    key.landmarks.col(0) = k.col(0).array() * scale + centre.x;
    key.landmarks.col(1) = k.col(1).array() * scale + centre.y;
    a.keyframes.push_back(std::move(key));
  }
  const Landmarks& p = a.landmarks;
  const int sh = 4;  // drawing with 4 fractional bits: landmarks are sub-pixel exact

  // Head: the jaw closed over the forehead by an arc through the hairline.
  std::vector<cv::Point> head = poly(p, landmark::kJaw);
  for (int k = 1; k < 16; ++k) {
    const double t = kPi * k / 16.0;
    head.emplace_back(cvRound((centre.x + std::cos(t) * 0.98 * scale) * 16),
                      cvRound((centre.y - 0.12 * scale - std::sin(t) * (st.robot ? 0.85 : 1.05) * scale) * 16));
  }
  // Every head follows the jaw line, the robot's too: a box-shaped head, which it had
  // before, was found by face detectors in only 62% of the quality clip's frames.
  fill(a.image, head, st.skin);
  cv::polylines(a.image, std::vector<std::vector<cv::Point>>{head}, true, st.skin_edge,
                std::max(2, size / 90), cv::LINE_AA, sh);
  // The matte is the head's own cover, drawn the same way (anti-aliased coverage): exact.
  // Everything else is drawn inside the head, but the brows.
  a.matte = cv::Mat(a.image.size(), CV_8UC1, cv::Scalar(0));
  fill(a.matte, head, cv::Scalar(255));
  cv::polylines(a.matte, std::vector<std::vector<cv::Point>>{head}, true, cv::Scalar(255),
                std::max(2, size / 90), cv::LINE_AA, sh);
  if (st.robot) {
    for (int k = 0; k < 5; ++k) {  // rivets along the crown, above the brows
      const double t = kPi * (k + 4) / 12.0;
      cv::circle(a.image,
                 cv::Point(cvRound(centre.x + std::cos(t) * 0.8 * scale),
                           cvRound(centre.y - 0.12 * scale - std::sin(t) * 0.78 * scale)),
                 size / 120, st.skin_edge, cv::FILLED, cv::LINE_AA);
    }
  }
  // Brows (on the robot's flatter crown their outer ends stand out of the head: in the
  // matte too).
  for (PointRange brow : {landmark::kRightBrow, landmark::kLeftBrow}) {
    cv::polylines(a.image, std::vector<std::vector<cv::Point>>{poly(p, brow)}, false,
                  st.brow, std::max(2, size / 45), cv::LINE_AA, sh);
    cv::polylines(a.matte, std::vector<std::vector<cv::Point>>{poly(p, brow)}, false,
                  cv::Scalar(255), std::max(2, size / 45), cv::LINE_AA, sh);
  }
  // Nose.
  cv::polylines(a.image, std::vector<std::vector<cv::Point>>{poly(p, landmark::kNoseBridge)}, false, st.skin_edge,
                std::max(1, size / 150), cv::LINE_AA, sh);
  cv::polylines(a.image, std::vector<std::vector<cv::Point>>{poly(p, landmark::kNostrils)}, false, st.skin_edge,
                std::max(1, size / 150), cv::LINE_AA, sh);
  // Eyes: sclera from the lids, iris and pupil at the eye centre, clipped to the lids.
  for (int e = 0; e < 2; ++e) {
    const int from = landmark::eye(e).first;
    const std::vector<cv::Point> lids = poly(p, landmark::eye(e));
    cv::Mat mask(a.image.size(), CV_8UC1, cv::Scalar(0));
    fill(mask, lids, cv::Scalar(255));
    cv::Mat eye = a.image.clone();
    fill(eye, lids, st.sclera);
    const cv::Point2f ec = (cv::Point2f(p(from, 0), p(from, 1)) + cv::Point2f(p(from + 3, 0), p(from + 3, 1))) * 0.5f;
    const float radius = 0.075f * scale * 1.25f;
    cv::circle(eye, cv::Point(cvRound(ec.x * 16), cvRound(ec.y * 16)), cvRound(radius * 16), st.iris,
               cv::FILLED, cv::LINE_AA, sh);
    cv::circle(eye, cv::Point(cvRound(ec.x * 16), cvRound(ec.y * 16)), cvRound(radius * 0.45f * 16),
               cv::Scalar(15, 15, 15), cv::FILLED, cv::LINE_AA, sh);
    eye.copyTo(a.image, mask);
    cv::polylines(a.image, std::vector<std::vector<cv::Point>>{lids}, true, st.skin_edge,
                  std::max(1, size / 160), cv::LINE_AA, sh);
    a.pupils[e] = {ec, radius};
  }
  a.has_pupils = true;
  // Mouth: lips, then the dark interior between the inner lips.
  fill(a.image, poly(p, landmark::kOuterLips), st.lips);
  fill(a.image, poly(p, landmark::kInnerLips), st.mouth);
  if (st.robot) {
    // A grille on the lips, clipped to them: not across the opening (it would hang in it),
    // and not beyond the lip line (bars drawn from the upper lip's top to the lower lip's
    // bottom stood out above and below the curved lips near the corners, and blurred the
    // lip line the landmarkers read: docs/rendering.md, "Quality").
    cv::Mat ring(a.image.size(), CV_8UC1, cv::Scalar(0));
    fill(ring, poly(p, landmark::kOuterLips), cv::Scalar(255));
    fill(ring, poly(p, landmark::kInnerLips), cv::Scalar(0));
    cv::Mat grille = a.image.clone();
    for (int k = 1; k < 8; ++k) {
      using namespace landmark;
      const float x = p(kMouthRight, 0) + (p(kMouthLeft, 0) - p(kMouthRight, 0)) * k / 8.f;
      const auto at = [&](float y) { return cv::Point(cvRound(x * 16), cvRound(y * 16)); };
      const int w = std::max(1, size / 200);
      cv::line(grille, at(p(kUpperLipTop, 1)), at(p(kLowerLipBottom, 1)), st.skin_edge, w,
               cv::LINE_AA, sh);
    }
    grille.copyTo(a.image, ring);
  }
  return a;
}

}  // namespace guise::avatar
