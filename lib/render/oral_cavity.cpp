#include "render/oral_cavity.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"
#include "render/access.hpp"
#include "render/raster.hpp"

namespace guise::render {

namespace {

constexpr float kCentreDarkening = 0.45f;  // at full opening, the middle is this much darker
// A fixed triangulation of the inner lips (60 and 64 are the corners, 61-63 the upper
// and 65-67 the lower lip), the same for user and avatar so triangles correspond.
static_assert(landmark::kInnerLips.first == 60 && landmark::kInnerLips.count == 8);
constexpr std::array<std::array<int, 3>, 6> kMouthTriangles = {
    {{60, 61, 67}, {61, 62, 66}, {61, 66, 67}, {62, 63, 65}, {62, 65, 66}, {63, 64, 65}}};
constexpr float kFar = 16000.f;
constexpr float kTeethEdge = 0.06f;  // paint_own_teeth(): the soft inner edge, of the width
constexpr int kLipSamples = 32;      // paint_own_teeth(): the lip lines tabulated this finely

cv::Point2f pt(const avatar::Landmarks& p, int i) { return {p(i, 0), p(i, 1)}; }

constexpr PointRange kInner = landmark::kInnerLips;

bool inner_finite(const avatar::Landmarks& p) {
  return p.middleRows(kInner.first, kInner.count).allFinite();
}

// Bounding box of the inner lips, padded, clipped to frame.
cv::Rect inner_box(const avatar::Landmarks& p, cv::Size frame) {
  const auto rows = p.middleRows(kInner.first, kInner.count);
  const float x0 = rows.col(0).minCoeff(), x1 = rows.col(0).maxCoeff();
  const float y0 = rows.col(1).minCoeff(), y1 = rows.col(1).maxCoeff();
  if (x1 < -1 || y1 < -1 || x0 > frame.width + 1 || y0 > frame.height + 1) return {};
  return cv::Rect(cvFloor(std::max(x0, -2.f)) - 1, cvFloor(std::max(y0, -2.f)) - 1,
                  cvCeil(std::min(x1, frame.width + 2.f) - std::max(x0, -2.f)) + 3,
                  cvCeil(std::min(y1, frame.height + 2.f) - std::max(y0, -2.f)) + 3) &
         cv::Rect(cv::Point(0, 0), frame);
}

void inner_polygon(const avatar::Landmarks& p, cv::Point origin,
                   std::array<cv::Point2f, kInner.count>& out) {
  for (int k = 0; k < kInner.count; ++k) out[k] = pt(p, kInner.first + k) - cv::Point2f(origin);
}

// A feathered interior fades in over at least this many pixels.
constexpr float kMinFeatherPx = 1.5f;

// Distance from (x, y) to the nearest edge of \p poly (pixel centres, box coordinates).
float edge_distance(const std::array<cv::Point2f, 8>& poly, float x, float y) {
  float best = kFar;
  for (int k = 0; k < 8; ++k) {
    const cv::Point2f a = poly[k], b = poly[(k + 1) % 8];
    const cv::Point2f ab = b - a, ap = cv::Point2f(x, y) - a;
    const float len2 = ab.dot(ab);
    const float t = len2 > 1e-12f ? std::clamp(ap.dot(ab) / len2, 0.f, 1.f) : 0.f;
    const cv::Point2f d = ap - t * ab;
    best = std::min(best, d.x * d.x + d.y * d.y);
  }
  return std::sqrt(best);
}

// Feather width for the mouth \p poly, \p fraction of its width; 0 for none.
float feather_px(const std::array<cv::Point2f, 8>& poly, float fraction) {
  if (!(fraction > 0)) return 0.f;
  const cv::Point2f w = poly[4] - poly[0];  // the inner corners, 64 - 60
  return std::max(kMinFeatherPx, fraction * std::hypot(w.x, w.y));
}

// How much of the interior shows at (x, y): its polygon coverage \p mask_value, fading in
// over \p feather pixels from the lip line.
float feathered(uchar mask_value, const std::array<cv::Point2f, 8>& poly, float feather, int x,
                int y) {
  if (!mask_value) return 0.f;
  if (feather <= 0.f) return mask_value * (1.f / 255);
  const float d = edge_distance(poly, static_cast<float>(x), static_cast<float>(y));
  const float t = std::clamp(d / feather, 0.f, 1.f);
  return mask_value * (1.f / 255) * t * t * (3 - 2 * t);
}

double luma(const cv::Scalar& bgr) { return 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2]; }


}  // namespace

void MouthScratch::reserve(cv::Size size) {
  if (ids.cols >= size.width && ids.rows >= size.height) return;
  const cv::Size s(std::max(size.width, ids.cols), std::max(size.height, ids.rows));
  ids.create(s, CV_16UC1);
  map_xy.create(s, CV_16SC2);
  map_a.create(s, CV_16UC1);
  mask.create(s, CV_8UC1);
  warped.create(s, CV_8UC3);
}

float mouth_openness_of(const avatar::Landmarks& p) {
  using namespace landmark;
  const cv::Point2f gap = pt(p, kInnerBottom) - pt(p, kInnerTop);
  const cv::Point2f width = pt(p, kInnerLeft) - pt(p, kInnerRight);
  const float w = std::hypot(width.x, width.y);
  const float o = w > 1e-6f ? std::hypot(gap.x, gap.y) / (0.5f * w) : 0.f;
  return std::isfinite(o) ? std::clamp(o, 0.f, 1.f) : 0.f;
}

float inner_mouth_area(const avatar::Landmarks& p) {
  float a = 0;
  for (int k = 0; k < kInner.count; ++k) {
    const cv::Point2f u = pt(p, kInner.first + k), v = pt(p, kInner.first + (k + 1) % kInner.count);
    a += u.x * v.y - u.y * v.x;
  }
  return std::abs(a);
}

Result<bool> composite_oral_cavity(RenderedFrame& out, const CameraFrame& camera,
                                   const avatar::Landmarks& user_points,
                                   const avatar::Landmarks& avatar_target, float confidence,
                                   const cv::Scalar& tone, const OralCavityOptions& options,
                                   MouthScratch& scratch) {
  // The privacy gate comes first: below the threshold, not one camera pixel is read.
  if (!(confidence >= options.min_confidence)) return false;
  if (!out || !camera || out.pixels().type() != CV_8UC3 || camera.pixels().type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument,
                      "oral-cavity compositing needs non-empty BGR camera "
                      "and rendered frames");
  }
  if (!inner_finite(user_points) || !inner_finite(avatar_target)) return false;
  if (inner_mouth_area(user_points) < 2 * options.min_area_px ||
      inner_mouth_area(avatar_target) < 2 * options.min_area_px) {
    return false;  // a closed mouth shows no cavity
  }
  cv::Mat& dst_all = out.mutable_pixels(RenderAccess::key());
  const cv::Rect box = inner_box(avatar_target, dst_all.size());
  if (box.empty()) return false;
  scratch.reserve(box.size());
  const cv::Rect local(0, 0, box.width, box.height);
  cv::Mat ids = scratch.ids(local), mask = scratch.mask(local), warped = scratch.warped(local);
  zero(ids);
  zero(mask);
  std::array<cv::Matx23f, kMouthTriangles.size() + 1> inverse;
  for (std::size_t t = 0; t < kMouthTriangles.size(); ++t) {
    cv::Point2f a[3], u[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = pt(avatar_target, kMouthTriangles[t][k]) - cv::Point2f(box.tl());
      u[k] = pt(user_points, kMouthTriangles[t][k]);
    }
    if (!affine_between(a, u, inverse[t + 1])) continue;
    fill_triangle_ids(ids, a, static_cast<std::uint16_t>(t + 1));
  }
  std::array<cv::Point2f, 8> poly;
  inner_polygon(avatar_target, box.tl(), poly);
  fill_polygon_coverage(mask, poly.data(), 8);
  constexpr int kTab = cv::INTER_TAB_SIZE;
  for (int y = 0; y < box.height; ++y) {
    const auto* id = ids.ptr<std::uint16_t>(y);
    auto* xy = scratch.map_xy.ptr<cv::Vec2s>(y);
    auto* al = scratch.map_a.ptr<std::uint16_t>(y);
    for (int x = 0; x < box.width; ++x) {
      if (!id[x]) {
        xy[x] = cv::Vec2s(-1, -1);  // unused: masked out below
        al[x] = 0;
        continue;
      }
      const cv::Matx23f& m = inverse[id[x]];
      const int sx = cvRound(std::clamp(m(0, 0) * x + m(0, 1) * y + m(0, 2), -kFar, kFar) * kTab);
      const int sy = cvRound(std::clamp(m(1, 0) * x + m(1, 1) * y + m(1, 2), -kFar, kFar) * kTab);
      xy[x] = cv::Vec2s(cv::saturate_cast<short>(sx >> cv::INTER_BITS),
                        cv::saturate_cast<short>(sy >> cv::INTER_BITS));
      al[x] = static_cast<std::uint16_t>((sy & (kTab - 1)) * kTab + (sx & (kTab - 1)));
    }
  }
  cv::remap(camera.pixels(), warped, scratch.map_xy(local), scratch.map_a(local), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  // The avatar's colour at the user's brightness: the tone's offset from its own grey,
  // scaled down in the dark (a black throat stays black) and never more than the tone's.
  const double tone_luma = std::max(1.0, luma(tone));
  const float offset[3] = {static_cast<float>(tone[0] - tone_luma),
                           static_cast<float>(tone[1] - tone_luma),
                           static_cast<float>(tone[2] - tone_luma)};
  const float inv_tone_luma = static_cast<float>(1.0 / tone_luma);
  const float feather = feather_px(poly, options.feather);
  cv::Mat dst = dst_all(box);
  for (int y = 0; y < box.height; ++y) {
    const auto* id = ids.ptr<std::uint16_t>(y);
    const uchar* mk = mask.ptr<uchar>(y);
    const cv::Vec3b* src = warped.ptr<cv::Vec3b>(y);
    cv::Vec3b* px = dst.ptr<cv::Vec3b>(y);
    for (int x = 0; x < box.width; ++x) {
      if (!id[x] || !mk[x]) continue;
      const float a = feathered(mk[x], poly, feather, x, y);
      if (a <= 0.f) continue;
      const float l = 0.114f * src[x][0] + 0.587f * src[x][1] + 0.299f * src[x][2];
      const float k = std::min(1.f, l * inv_tone_luma);
      for (int c = 0; c < 3; ++c)
        px[x][c] = cv::saturate_cast<uchar>(px[x][c] * (1 - a) + (l + offset[c] * k) * a);
    }
  }
  return true;
}

void paint_synthetic_mouth(cv::Mat& out, const avatar::Landmarks& target, const cv::Scalar& colour,
                           float mouth_openness, float feather_fraction, MouthScratch& scratch) {
  if (!inner_finite(target) || inner_mouth_area(target) < 1.f) return;
  const cv::Rect box = inner_box(target, out.size());
  if (box.empty()) return;
  scratch.reserve(box.size());
  cv::Mat mask = scratch.mask(cv::Rect(0, 0, box.width, box.height));
  zero(mask);
  std::array<cv::Point2f, 8> poly;
  inner_polygon(target, box.tl(), poly);
  fill_polygon_coverage(mask, poly.data(), 8);
  const float open = std::clamp(std::isfinite(mouth_openness) ? mouth_openness : 0.f, 0.f, 1.f);
  const int top = landmark::kInnerTop, bottom = landmark::kInnerBottom;
  const float cy = 0.5f * (target(top, 1) + target(bottom, 1)) - static_cast<float>(box.y);
  const float half = std::max(1.f, 0.5f * std::abs(target(bottom, 1) - target(top, 1)));
  const float feather = feather_px(poly, feather_fraction);
  cv::Mat dst = out(box);
  for (int y = 0; y < box.height; ++y) {
    const uchar* mk = mask.ptr<uchar>(y);
    cv::Vec3b* px = dst.ptr<cv::Vec3b>(y);
    const float near = std::clamp(1 - std::abs(y - cy) / half, 0.f, 1.f);
    const float k = 1 - kCentreDarkening * open * near;
    for (int x = 0; x < box.width; ++x) {
      if (!mk[x]) continue;
      const float a = feathered(mk[x], poly, feather, x, y);
      if (a <= 0.f) continue;
      for (int c = 0; c < 3; ++c) {
        px[x][c] =
            cv::saturate_cast<uchar>(px[x][c] * (1 - a) + static_cast<float>(colour[c]) * k * a);
      }
    }
  }
}

namespace {

// The inner lips in the mouth's own frame: the origin at the corner 60, u along the axis to
// 64 and v across it (down on an upright face), both in units of the axis' length. The
// upper lip runs 60-61-62-63-64, the lower 60-67-66-65-64.
struct MouthAxes {
  cv::Point2f origin, along, across;
  float length = 0;
  std::array<float, 5> upper_u, upper_v, lower_u, lower_v;
};

bool mouth_axes(const avatar::Landmarks& p, MouthAxes& m) {
  using namespace landmark;
  m.origin = pt(p, kInnerRight);
  const cv::Point2f d = pt(p, kInnerLeft) - m.origin;
  m.length = std::hypot(d.x, d.y);
  if (!(m.length >= 1.f)) return false;
  m.along = d * (1.f / m.length);
  m.across = cv::Point2f(-m.along.y, m.along.x);
  constexpr std::array<int, 5> upper = {60, 61, 62, 63, 64}, lower = {60, 67, 66, 65, 64};
  for (std::size_t k = 0; k < 5; ++k) {
    const cv::Point2f a = pt(p, upper[k]) - m.origin, b = pt(p, lower[k]) - m.origin;
    m.upper_u[k] = a.dot(m.along) / m.length;
    m.upper_v[k] = a.dot(m.across) / m.length;
    m.lower_u[k] = b.dot(m.along) / m.length;
    m.lower_v[k] = b.dot(m.across) / m.length;
  }
  return true;
}

// The lip line \p v over \p u (a polyline from corner to corner) at \p x.
float lip_at(const std::array<float, 5>& u, const std::array<float, 5>& v, float x) {
  if (x <= u[0]) return v[0];
  for (std::size_t k = 1; k < 5; ++k) {
    if (x <= u[k]) {
      const float span = u[k] - u[k - 1];
      const float t = span > 1e-6f ? (x - u[k - 1]) / span : 1.f;
      return v[k - 1] + t * (v[k] - v[k - 1]);
    }
  }
  return v[4];
}

}  // namespace

void paint_own_teeth(cv::Mat& out, const cv::Mat& avatar_image,
                     const avatar::Landmarks& avatar_points, const avatar::Landmarks& target,
                     MouthScratch& scratch) {
  if (avatar_image.empty() || avatar_image.type() != CV_8UC3) return;
  if (!inner_finite(target) || !inner_finite(avatar_points) || inner_mouth_area(target) < 1.f) {
    return;
  }
  MouthAxes t, a;
  if (!mouth_axes(target, t) || !mouth_axes(avatar_points, a)) return;
  const cv::Rect box = inner_box(target, out.size());
  if (box.empty()) return;
  scratch.reserve(box.size());
  cv::Mat mask = scratch.mask(cv::Rect(0, 0, box.width, box.height));
  zero(mask);
  std::array<cv::Point2f, 8> poly;
  inner_polygon(target, box.tl(), poly);
  fill_polygon_coverage(mask, poly.data(), 8);
  const float px_per_unit = t.length;  // target pixels per unit of v
  // the teeth's edge towards the interior between them: soft, like the shadow a mouth's
  // inside casts, over kTeethEdge of the mouth's width (at least 1.5 px)
  const float soft = std::max(kMinFeatherPx, kTeethEdge * t.length);
  const auto edge = [&](float inside_units) {
    const float e = std::clamp(inside_units * px_per_unit / soft + 0.5f, 0.f, 1.f);
    return e * e * (3 - 2 * e);
  };
  // Both mouths' lip lines tabulated over u (0..1, corner to corner): per pixel a lookup.
  std::array<std::array<float, kLipSamples + 1>, 4> lips;  // top, bottom, top0, bottom0
  for (int k = 0; k <= kLipSamples; ++k) {
    const float u = static_cast<float>(k) / kLipSamples;
    lips[0][k] = lip_at(t.upper_u, t.upper_v, u);
    lips[1][k] = lip_at(t.lower_u, t.lower_v, u);
    lips[2][k] = lip_at(a.upper_u, a.upper_v, u);
    lips[3][k] = lip_at(a.lower_u, a.lower_v, u);
  }
  const float du = t.along.x / t.length, dv = t.across.x / t.length;  // per pixel along x
  const int last_col = avatar_image.cols - 1, last_row = avatar_image.rows - 1;
  cv::Mat dst = out(box);
  for (int y = 0; y < box.height; ++y) {
    const uchar* mk = mask.ptr<uchar>(y);
    cv::Vec3b* px = dst.ptr<cv::Vec3b>(y);
    const cv::Point2f q0 = cv::Point2f(static_cast<float>(box.x), static_cast<float>(y + box.y)) - t.origin;
    const float u_row = q0.dot(t.along) / t.length, v_row = q0.dot(t.across) / t.length;
    for (int x = 0; x < box.width; ++x) {
      if (!mk[x]) continue;
      const float u = u_row + du * static_cast<float>(x), v = v_row + dv * static_cast<float>(x);
      const float f = std::clamp(u, 0.f, 1.f) * kLipSamples;
      const int i = std::min(static_cast<int>(f), kLipSamples - 1);
      const float r = f - static_cast<float>(i);
      const auto at = [&](int c) { return lips[c][i] + r * (lips[c][i + 1] - lips[c][i]); };
      const float top = at(0), bottom = at(1), top0 = at(2), bottom0 = at(3);
      const float gap = bottom - top, gap0 = bottom0 - top0;
      if (!(gap0 > 0.f)) continue;  // the avatar shows no inside in this column
      float v0, cover = 1.f;
      if (gap <= gap0) {  // opened less than the avatar's own: the whole inside, squeezed
        v0 = top0 + (v - top) * gap0 / std::max(gap, 1e-6f);
      } else {  // each half with its lip, the interior between them
        const float half = 0.5f * gap0;
        const float from_top = v - top, from_bottom = bottom - v;
        if (from_top <= from_bottom) {
          v0 = top0 + from_top;
          cover = edge(half - from_top);
        } else {
          v0 = bottom0 - from_bottom;
          cover = edge(half - from_bottom);
        }
      }
      const float w = mk[x] * (1.f / 255) * cover;
      if (w <= 0.f) continue;
      // the avatar's pixel there, bilinear
      const cv::Point2f sp = a.origin + a.along * (u * a.length) + a.across * (v0 * a.length);
      const float sx = std::clamp(sp.x, 0.f, static_cast<float>(last_col));
      const float sy = std::clamp(sp.y, 0.f, static_cast<float>(last_row));
      const int x0 = std::min(static_cast<int>(sx), std::max(last_col - 1, 0));
      const int y0 = std::min(static_cast<int>(sy), std::max(last_row - 1, 0));
      const int x1 = std::min(x0 + 1, last_col), y1 = std::min(y0 + 1, last_row);
      const float fx = sx - static_cast<float>(x0), fy = sy - static_cast<float>(y0);
      const cv::Vec3b* r0 = avatar_image.ptr<cv::Vec3b>(y0);
      const cv::Vec3b* r1 = avatar_image.ptr<cv::Vec3b>(y1);
      for (int k = 0; k < 3; ++k) {
        const float c = (r0[x0][k] * (1 - fx) + r0[x1][k] * fx) * (1 - fy) +
                        (r1[x0][k] * (1 - fx) + r1[x1][k] * fx) * fy;
        px[x][k] = cv::saturate_cast<uchar>(px[x][k] * (1 - w) + c * w);
      }
    }
  }
}

Result<void> OralCavityOptions::validate() const {
  return OptionCheck("mouth interior options")
      .in_range("min_confidence", min_confidence, 0, 1)
      .at_least("min_area_px", min_area_px, 0)
      .in_range("feather", feather, 0, 0.5)
      .result();
}

}  // namespace guise::render
