#include "render/gaze.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

#include "core/option_check.hpp"
#include "render/raster.hpp"

namespace guise::render {

namespace {

constexpr float kLidMarginFrac = 0.03f;  // x corner distance: keep the lid line itself
constexpr float kMinCornerPx = 1.0f;
constexpr float kMinIrisPx = 1.0f;
constexpr int kMinVisiblePixels = 3;
constexpr float kCutPx = 1.f;        // a photo's iris is cut this far beyond its radius
constexpr float kCutInsidePx = 1.f;  // and this far inside the lid polygon
constexpr float kPupilFrac = 0.45f;  // synthetic pupil radius / iris radius
const cv::Scalar kDefaultSclera(225, 228, 232);
constexpr int kShift = 4;  // fillPoly fixed point

cv::Point2f pt(const avatar::Landmarks& p, int i) { return {p(i, 0), p(i, 1)}; }

struct Corners {
  cv::Point2f mid, d, perp;
  float len;
};

Corners corners(const avatar::Landmarks& p, int eye) {
  const int first = landmark::eye(eye).first;  // a corner; first + 3 is the other
  const cv::Point2f a = pt(p, first), b = pt(p, first + 3);
  const cv::Point2f d = b - a;
  return {(a + b) * 0.5f, d, {-d.y, d.x}, std::hypot(d.x, d.y)};
}

// The lid polygon pulled towards its centroid by margin pixels, in float pixels relative
// to origin.
void lid_polygon_f(const avatar::Landmarks& p, int eye, float margin, cv::Point2f origin,
                   std::array<cv::Point2f, 6>& out) {
  cv::Point2f c(0, 0);
  const int first = landmark::eye(eye).first;
  for (int k = 0; k < 6; ++k) c += pt(p, first + k);
  c *= 1.f / 6;
  for (int k = 0; k < 6; ++k) {
    cv::Point2f q = pt(p, first + k);
    const cv::Point2f v = c - q;
    const float len = std::hypot(v.x, v.y);
    if (len > 1e-6f) q += v * (std::min(margin, len) / len);
    out[k] = q - origin;
  }
}

// The same polygon in 1/16 px (fixed point for the rasteriser).
void lid_polygon(const avatar::Landmarks& p, int eye, float margin, cv::Point2f origin,
                 std::array<cv::Point, 6>& out) {
  std::array<cv::Point2f, 6> f;
  lid_polygon_f(p, eye, margin, origin, f);
  for (int k = 0; k < 6; ++k) {
    out[k] = cv::Point(cvRound(f[k].x * (1 << kShift)), cvRound(f[k].y * (1 << kShift)));
  }
}

// Bilinear sample of a BGRA sprite at (x, y); transparent outside.
cv::Vec4f sample(const cv::Mat& s, float x, float y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float fx = x - x0, fy = y - y0;
  cv::Vec4f acc(0, 0, 0, 0);
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const int xx = x0 + dx, yy = y0 + dy;
      if (xx < 0 || yy < 0 || xx >= s.cols || yy >= s.rows) continue;
      const float w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      const cv::Vec4b p = s.at<cv::Vec4b>(yy, xx);
      acc += cv::Vec4f(p[0], p[1], p[2], p[3]) * w;
    }
  }
  return acc;
}

cv::Mat synthetic_sprite(float radius, const cv::Scalar& colour, cv::Point2f& centre) {
  const int half = static_cast<int>(std::ceil(radius)) + 1;
  cv::Mat s(2 * half + 1, 2 * half + 1, CV_8UC4, cv::Scalar(0, 0, 0, 0));
  centre = cv::Point2f(static_cast<float>(half), static_cast<float>(half));
  for (int y = 0; y < s.rows; ++y) {
    for (int x = 0; x < s.cols; ++x) {
      const float rho = std::hypot(x - centre.x, y - centre.y);
      const float alpha = std::clamp(radius + 0.5f - rho, 0.f, 1.f);
      const float pupil = std::clamp(kPupilFrac * radius + 0.5f - rho, 0.f, 1.f);
      const float limbus = 0.75f + 0.25f * std::clamp((radius - rho) / (0.25f * radius), 0.f, 1.f);
      cv::Vec4b& px = s.at<cv::Vec4b>(y, x);
      for (int c = 0; c < 3; ++c) {
        px[c] = cv::saturate_cast<uchar>(colour[c] * limbus * (1 - pupil) + 15 * pupil);
      }
      px[3] = cv::saturate_cast<uchar>(255 * alpha);
    }
  }
  return s;
}

}  // namespace

cv::Point2f pupil_relative(const avatar::Landmarks& points, int eye, cv::Point2f pupil) {
  const Corners c = corners(points, eye);
  const float l2 = std::max(c.len * c.len, 1e-12f);
  const cv::Point2f v = pupil - c.mid;
  return {v.dot(c.d) / l2, v.dot(c.perp) / l2};
}

cv::Point2f pupil_absolute(const avatar::Landmarks& points, int eye, cv::Point2f relative) {
  const Corners c = corners(points, eye);
  return c.mid + relative.x * c.d + relative.y * c.perp;
}

void GazeSynth::prepare(cv::Mat& framed, const avatar::Landmarks& framed_points,
                        const std::array<avatar::Pupil, 2>& pupils, bool has_pupils,
                        const GazeOptions& options, bool photo) {
  // A photo: the cut and the sprite's reach (below); a drawing: the tighter cut as before.
  const float cut_px = photo ? kCutPx : 0.5f, reach_px = photo ? 1.f : 0.f;
  const float cut_inside_px = photo ? kCutInsidePx : 0.f;
  options_ = options;
  mask_.create(framed.size(), CV_8UC1);
  const cv::Rect frame(cv::Point(0, 0), framed.size());
  for (int e = 0; e < 2; ++e) {
    Eye& eye = eyes_[e];
    const Corners c = corners(framed_points, e);
    eye.corner_distance = std::max(c.len, kMinCornerPx);
    eye.corner_angle = std::atan2(c.d.y, c.d.x);
    const cv::Point2f centre = pupils[e].centre;
    const float radius = pupils[e].radius;
    bool extracted = false;
    if (has_pupils && std::isfinite(centre.x) && std::isfinite(centre.y) && std::isfinite(radius) &&
        radius >= kMinIrisPx && radius < framed.cols) {
      // The iris is cut out of the texture to kCutPx beyond its radius, and the sprite
      // reaches one pixel further with the photo's own pixels: at rest the sprite covers
      // all that was cut, so the eye comes back as it was, with no ring of sclera fill
      // round the iris.
      const float cut = radius + cut_px;
      const int half = static_cast<int>(std::ceil(cut)) + 2;
      const cv::Point origin(cvFloor(centre.x) - half, cvFloor(centre.y) - half);
      const int side = 2 * half + 1;
      const cv::Rect box(origin, cv::Size(side, side));
      // Eyelid mask over the sprite's box: the visible part of the iris.
      cv::Mat lids(side, side, CV_8UC1, cv::Scalar(0));
      std::array<cv::Point, 6> poly;
      lid_polygon(framed_points, e, kLidMarginFrac * c.len, cv::Point2f(origin), poly);
      cv::fillConvexPoly(lids, poly.data(), 6, cv::Scalar(255), cv::LINE_8, kShift);
      cv::Mat patch;
      cv::getRectSubPix(framed, box.size(), cv::Point2f(origin.x + half, origin.y + half), patch);
      // Radial profile of the visible iris; the part under the lids is filled from it
      // (the circular symmetry of §VI-B).
      const int bins = half + 1;
      std::vector<cv::Vec3d> sum(bins, cv::Vec3d(0, 0, 0));
      std::vector<int> count(bins, 0);
      int visible = 0;
      for (int y = 0; y < side; ++y) {
        for (int x = 0; x < side; ++x) {
          const float rho = std::hypot(origin.x + x - centre.x, origin.y + y - centre.y);
          if (lids.at<uchar>(y, x) && rho <= radius - 0.5f &&
              frame.contains(origin + cv::Point(x, y))) {
            const cv::Vec3b px = patch.at<cv::Vec3b>(y, x);
            sum[static_cast<int>(rho)] += cv::Vec3d(px[0], px[1], px[2]);
            ++count[static_cast<int>(rho)];
            ++visible;
          }
        }
      }
      if (visible >= kMinVisiblePixels) {
        // The sclera's colour: the median of the eye beside the iris.
        std::vector<uchar> sclera[3];
        cv::Rect wide = cv::boundingRect(std::vector<cv::Point>(poly.begin(), poly.end()));
        wide = cv::Rect(origin.x + (wide.x >> kShift) - 2, origin.y + (wide.y >> kShift) - 2,
                        (wide.width >> kShift) + 5, (wide.height >> kShift) + 5) &
               frame;
        cv::Mat eye_mask(wide.size(), CV_8UC1, cv::Scalar(0));
        lid_polygon(framed_points, e, kLidMarginFrac * c.len, cv::Point2f(wide.tl()), poly);
        cv::fillConvexPoly(eye_mask, poly.data(), 6, cv::Scalar(255), cv::LINE_8, kShift);
        for (int y = 0; y < wide.height; ++y) {
          for (int x = 0; x < wide.width; ++x) {
            const float rho = std::hypot(wide.x + x - centre.x, wide.y + y - centre.y);
            if (eye_mask.at<uchar>(y, x) && rho > radius + 2) {
              const cv::Vec3b px = framed.at<cv::Vec3b>(wide.y + y, wide.x + x);
              for (int k = 0; k < 3; ++k) sclera[k].push_back(px[k]);
            }
          }
        }
        cv::Vec3b fill(static_cast<uchar>(kDefaultSclera[0]), static_cast<uchar>(kDefaultSclera[1]),
                       static_cast<uchar>(kDefaultSclera[2]));
        if (photo && sclera[0].size() >= 4) {
          // A photo's sclera: the median of the brighter half of the eye beside the iris
          // (the rest is lashes, lid shadow and skin; with all of it the fill was a flat
          // beige patch wherever the iris moved away). Luma in tenths (B, G, R weights
          // about BT.601's).
          std::vector<std::pair<int, int>> by_luma;  // luma, sample
          for (std::size_t i = 0; i < sclera[0].size(); ++i)
            by_luma.emplace_back(sclera[0][i] + 6 * sclera[1][i] + 3 * sclera[2][i],
                                 static_cast<int>(i));
          std::sort(by_luma.begin(), by_luma.end());
          std::vector<uchar> bright[3];
          for (std::size_t j = by_luma.size() / 2; j < by_luma.size(); ++j)
            for (int k = 0; k < 3; ++k)
              bright[k].push_back(sclera[k][static_cast<std::size_t>(by_luma[j].second)]);
          for (int k = 0; k < 3; ++k) sclera[k].swap(bright[k]);
        }
        if (!sclera[0].empty()) {
          for (int k = 0; k < 3; ++k) {
            auto mid = sclera[k].begin() + static_cast<std::ptrdiff_t>(sclera[k].size() / 2);
            std::nth_element(sclera[k].begin(), mid, sclera[k].end());
            fill[k] = *mid;
          }
        }
        // The sprite: what the lids show of the iris and the ring round it, the photo's own
        // pixels; under the lids the iris from its radial profile and the ring as sclera.
        eye.sprite.create(side, side, CV_8UC4);
        for (int y = 0; y < side; ++y) {
          for (int x = 0; x < side; ++x) {
            const float rho = std::hypot(origin.x + x - centre.x, origin.y + y - centre.y);
            cv::Vec3b colour = patch.at<cv::Vec3b>(y, x);
            const bool seen = lids.at<uchar>(y, x) && frame.contains(origin + cv::Point(x, y));
            if (!seen && photo && rho > radius) {
              colour = fill;
            } else if (!seen) {
              int b = std::min(static_cast<int>(rho), bins - 1);
              int lo = b, hi = b;  // nearest radius with visible pixels
              while (lo >= 0 && count[lo] == 0) --lo;
              while (hi < bins && count[hi] == 0) ++hi;
              b = lo < 0 ? hi : (hi >= bins ? lo : (b - lo <= hi - b ? lo : hi));
              const cv::Vec3d m = sum[b] / count[b];
              colour = cv::Vec3b(cv::saturate_cast<uchar>(m[0]), cv::saturate_cast<uchar>(m[1]),
                                 cv::saturate_cast<uchar>(m[2]));
            }
            const float alpha = std::clamp(cut + reach_px - rho, 0.f, 1.f);
            eye.sprite.at<cv::Vec4b>(y, x) =
                cv::Vec4b(colour[0], colour[1], colour[2], cv::saturate_cast<uchar>(255 * alpha));
          }
        }
        eye.centre = centre - cv::Point2f(origin);
        extracted = true;
        // Empty the eye in the texture: the iris is painted per frame where the user looks.
        // The cut stays a pixel inside the lid polygon the iris is painted in: that
        // polygon's anti-aliased edge then lies over the photo's own lid line, not over
        // the sclera fill (which showed as a light line along the lids).
        cv::Mat cut_mask(wide.size(), CV_8UC1, cv::Scalar(0));
        lid_polygon(framed_points, e, kLidMarginFrac * c.len + cut_inside_px,
                    cv::Point2f(wide.tl()), poly);
        cv::fillConvexPoly(cut_mask, poly.data(), 6, cv::Scalar(255), cv::LINE_8, kShift);
        for (int y = 0; y < wide.height; ++y) {
          for (int x = 0; x < wide.width; ++x) {
            const float rho = std::hypot(wide.x + x - centre.x, wide.y + y - centre.y);
            if (cut_mask.at<uchar>(y, x) && rho <= cut + 1.f - reach_px)
              framed.at<cv::Vec3b>(wide.y + y, wide.x + x) = fill;
          }
        }
        neutral_rel_[e] = pupil_relative(framed_points, e, centre);
      }
    }
    if (!extracted) {
      eye.sprite = synthetic_sprite(options.iris_radius * eye.corner_distance, options.iris_colour,
                                    eye.centre);
      neutral_rel_[e] = cv::Point2f(0, 0);
    }
  }
}

void GazeSynth::paint(cv::Mat& out, const avatar::Landmarks& target,
                      const std::array<cv::Point2f, 2>& pupil_rel,
                      const std::array<float, 2>& eye_openness) {
  const cv::Rect frame(cv::Point(0, 0), out.size());
  for (int e = 0; e < 2; ++e) {
    const Eye& eye = eyes_[e];
    const Corners c = corners(target, e);
    if (c.len < kMinCornerPx || !std::isfinite(pupil_rel[e].x) || !std::isfinite(pupil_rel[e].y))
      continue;
    const int first = landmark::eye(e).first;
    float x0 = target(first, 0), y0 = target(first, 1), x1 = x0, y1 = y0;
    for (int k = 1; k < 6; ++k) {
      x0 = std::min(x0, target(first + k, 0)), x1 = std::max(x1, target(first + k, 0));
      y0 = std::min(y0, target(first + k, 1)), y1 = std::max(y1, target(first + k, 1));
    }
    const cv::Rect roi =
        cv::Rect(cvFloor(x0) - 1, cvFloor(y0) - 1, cvCeil(x1 - x0) + 3, cvCeil(y1 - y0) + 3) &
        frame;
    if (roi.empty()) continue;
    cv::Mat mask = mask_(cv::Rect(0, 0, roi.width, roi.height));
    zero(mask);
    std::array<cv::Point2f, 6> poly;
    lid_polygon_f(target, e, kLidMarginFrac * c.len, cv::Point2f(roi.tl()), poly);
    fill_polygon_coverage(mask, poly.data(), 6);

    // Output -> sprite: the inverse of the eye corners' similarity, placed at the user's
    // pupil, sampled by hand (cv::warpAffine allocates its buffers on every call).
    const cv::Point2f pos = pupil_absolute(target, e, pupil_rel[e]);
    const float s = c.len / eye.corner_distance;
    const float th = std::atan2(c.d.y, c.d.x) - eye.corner_angle;
    const float ia = std::cos(th) / s, ib = std::sin(th) / s;  // inverse rotation / scale
    // Lids closing shade iris and sclera (the eyelashes' shadow, §VI-B).
    const float open = std::clamp(std::isfinite(eye_openness[e]) ? eye_openness[e] : 1.f, 0.f, 1.f);
    const float shade = options_.closed_shade + (1 - options_.closed_shade) * open;
    cv::Mat dst = out(roi);
    for (int y = 0; y < roi.height; ++y) {
      const uchar* mk = mask.ptr<uchar>(y);
      cv::Vec3b* px = dst.ptr<cv::Vec3b>(y);
      const float dy = static_cast<float>(roi.y + y) - pos.y;
      for (int x = 0; x < roi.width; ++x) {
        if (!mk[x]) continue;
        const float dx = static_cast<float>(roi.x + x) - pos.x;
        const cv::Vec4f sp =
            sample(eye.sprite, eye.centre.x + ia * dx + ib * dy, eye.centre.y - ib * dx + ia * dy);
        const float mv = mk[x] * (1.f / 255);
        const float al = sp[3] * (1.f / 255) * mv;
        const float k = 1 - (1 - shade) * mv;
        for (int ch = 0; ch < 3; ++ch) {
          px[x][ch] = cv::saturate_cast<uchar>((px[x][ch] * (1 - al) + sp[ch] * al) * k);
        }
      }
    }
  }
}

Result<void> GazeOptions::validate() const {
  return OptionCheck("gaze options")
      .above_up_to("iris_radius", iris_radius, 0, 1)
      .in_range("closed_shade", closed_shade, 0, 1)
      .result();
}

}  // namespace guise::render
