#include "track/pupils.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace guise::track {

namespace {
constexpr float kMinCornerPx = 4.f;   // smaller eyes hold too few pixels to weigh
constexpr float kMinSigma = 4.f;      // grey levels; keeps flat eyes from dividing by ~0
constexpr int kHistBins = 256;
}  // namespace

EyeState estimate_eye(const cv::Mat& gray, const Shape2D& p, int eye) {
  EyeState e;
  const int b = landmark::eye(eye).first;
  const Eigen::Vector2f outer = p.row(landmark::eye_outer(eye)).transpose();
  const Eigen::Vector2f inner = p.row(landmark::eye_inner(eye)).transpose();
  const float d = (inner - outer).norm();
  if (d < 1e-3f) return e;
  e.openness = ((p.row(b + 1) - p.row(b + 5)).norm() + (p.row(b + 2) - p.row(b + 4)).norm()) /
               (2.f * d);
  // The eye-corner frame: x from outer to inner corner, y down the face (perpendicular
  // to the line through the outer corners, the same for both eyes).
  const Eigen::Vector2f ex = (inner - outer) / d;
  const Eigen::Vector2f line =
      (p.row(landmark::kLeftEyeOuter) - p.row(landmark::kRightEyeOuter)).transpose().normalized();
  const Eigen::Vector2f ey(-line.y(), line.x());
  const Eigen::Vector2f mid = (inner + outer) / 2.f;
  e.pupil_px = mid;
  e.pupil_rel = Eigen::Vector2f(0.5f, 0.f);
  if (d < kMinCornerPx || gray.empty() || gray.type() != CV_8UC1) return e;

  std::array<Eigen::Vector2f, 6> poly;
  for (int i = 0; i < 6; ++i) poly[i] = p.row(b + i).transpose();
  float x0 = poly[0].x(), x1 = x0, y0 = poly[0].y(), y1 = y0;
  for (const auto& q : poly) {
    x0 = std::min(x0, q.x()); x1 = std::max(x1, q.x());
    y0 = std::min(y0, q.y()); y1 = std::max(y1, q.y());
  }
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int iy0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int ix1 = std::min(gray.cols - 1, static_cast<int>(std::ceil(x1)));
  const int iy1 = std::min(gray.rows - 1, static_cast<int>(std::ceil(y1)));
  if (ix1 <= ix0 || iy1 <= iy0) return e;
  // The polygon is ordered around the eye; a pixel is inside when it is on the same side
  // of every edge (the lids make it convex or nearly so).
  auto inside = [&](float x, float y) {
    int sign = 0;
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector2f& a = poly[i];
      const Eigen::Vector2f& c = poly[(i + 1) % 6];
      const float cr = (c.x() - a.x()) * (y - a.y()) - (c.y() - a.y()) * (x - a.x());
      const int s = cr > 0 ? 1 : (cr < 0 ? -1 : 0);
      if (s == 0) continue;
      if (sign == 0) sign = s; else if (s != sign) return false;
    }
    return true;
  };
  std::array<int, kHistBins> hist{};
  int n = 0;
  double sum = 0;
  for (int y = iy0; y <= iy1; ++y) {
    const unsigned char* row = gray.ptr<unsigned char>(y);
    for (int x = ix0; x <= ix1; ++x) {
      if (!inside(static_cast<float>(x), static_cast<float>(y))) continue;
      ++hist[row[x]];
      sum += row[x];
      ++n;
    }
  }
  if (n < 6) return e;
  int acc = 0, mu = 0;
  for (; mu < kHistBins; ++mu) {
    acc += hist[mu];
    if (acc * 20 >= n) break;  // 5th percentile
  }
  const float mean = static_cast<float>(sum / n);
  const float sigma = std::max(kMinSigma, 0.5f * (mean - static_cast<float>(mu)));
  double wx = 0, wy = 0, ws = 0;
  for (int y = iy0; y <= iy1; ++y) {
    const unsigned char* row = gray.ptr<unsigned char>(y);
    for (int x = ix0; x <= ix1; ++x) {
      if (!inside(static_cast<float>(x), static_cast<float>(y))) continue;
      const float z = (static_cast<float>(row[x]) - static_cast<float>(mu)) / sigma;
      const double w = std::exp(-0.5f * z * z);
      wx += w * x;
      wy += w * y;
      ws += w;
    }
  }
  if (ws <= 1e-9) return e;
  e.pupil_px = Eigen::Vector2f(static_cast<float>(wx / ws), static_cast<float>(wy / ws));
  const Eigen::Vector2f r = e.pupil_px - outer;
  e.pupil_rel = Eigen::Vector2f(r.dot(ex) / d, (e.pupil_px - mid).dot(ey) / d);
  e.pupil_ok = true;
  return e;
}

float mouth_openness(const Shape2D& p) {
  using namespace landmark;
  const float w = (p.row(kInnerLeft) - p.row(kInnerRight)).norm();
  return w > 1e-3f ? (p.row(kInnerBottom) - p.row(kInnerTop)).norm() / w : 0.f;
}

}  // namespace guise::track
