#include "render/raster.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/core/hal/intrin.hpp>

namespace guise::render {

namespace {
constexpr int kSubRows = 4;
constexpr int kMaxPolygon = 16;

// x where the horizontal line at \p y crosses edge (a, b), computed from the edge's
// lower-y end so that both triangles sharing the edge get the same bits.
float crossing(cv::Point2f a, cv::Point2f b, float y) {
  if (b.y < a.y || (b.y == a.y && b.x < a.x)) std::swap(a, b);
  return a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y);
}

bool spans(cv::Point2f a, cv::Point2f b, float y) {
  return (a.y <= y && y < b.y) || (b.y <= y && y < a.y);
}
}  // namespace

void fill_triangle_ids(cv::Mat& ids, const cv::Point2f t[3], std::uint16_t id) {
  const float y0 = std::min({t[0].y, t[1].y, t[2].y}), y1 = std::max({t[0].y, t[1].y, t[2].y});
  const int row0 = std::max(0, static_cast<int>(std::ceil(y0))),
            row1 = std::min(ids.rows - 1, static_cast<int>(std::ceil(y1)) - 1);
  for (int y = row0; y <= row1; ++y) {
    const float fy = static_cast<float>(y);
    float xs[3];
    int n = 0;
    for (int e = 0; e < 3; ++e) {
      const cv::Point2f a = t[e], b = t[(e + 1) % 3];
      if (spans(a, b, fy)) xs[n++] = crossing(a, b, fy);
    }
    if (n < 2) continue;
    const float xl = std::min(xs[0], xs[1]), xr = std::max(xs[0], xs[1]);
    const int c0 = std::max(0, static_cast<int>(std::ceil(xl))),
              c1 = std::min(ids.cols, static_cast<int>(std::ceil(xr)));
    std::uint16_t* row = ids.ptr<std::uint16_t>(y);
    int x = c0;
#if CV_SIMD
    // Spans are hundreds of pixels on a 720p face; the scalar loop is not vectorised at -O2.
    const cv::v_uint16 v = cv::vx_setall_u16(id);
    for (; x + cv::v_uint16::nlanes <= c1; x += cv::v_uint16::nlanes) cv::v_store(row + x, v);
#endif
    for (; x < c1; ++x) row[x] = id;
  }
}

void fill_polygon_coverage(cv::Mat& mask, const cv::Point2f* pts, int n) {
  n = std::min(n, kMaxPolygon);
  if (n < 3) return;
  float y0 = pts[0].y, y1 = pts[0].y;
  for (int i = 1; i < n; ++i) y0 = std::min(y0, pts[i].y), y1 = std::max(y1, pts[i].y);
  const int row0 = std::max(0, static_cast<int>(std::floor(y0 - 0.5f)));
  const int row1 = std::min(mask.rows - 1, static_cast<int>(std::ceil(y1 + 0.5f)));
  constexpr float kWeight = 255.f / kSubRows;
  for (int y = row0; y <= row1; ++y) {
    uchar* row = mask.ptr<uchar>(y);
    for (int s = 0; s < kSubRows; ++s) {
      const float fy = static_cast<float>(y) - 0.5f + (static_cast<float>(s) + 0.5f) / kSubRows;
      float xs[kMaxPolygon];
      int m = 0;
      for (int i = 0; i < n; ++i) {
        const cv::Point2f a = pts[i], b = pts[(i + 1) % n];
        if (spans(a, b, fy)) xs[m++] = crossing(a, b, fy);
      }
      std::sort(xs, xs + m);
      for (int k = 0; k + 1 < m; k += 2) {
        // Pixel x covers [x - 0.5, x + 0.5); add the overlap with [xl, xr).
        const float xl = xs[k], xr = xs[k + 1];
        const int c0 = std::max(0, static_cast<int>(std::floor(xl + 0.5f)));
        const int c1 = std::min(mask.cols - 1, static_cast<int>(std::floor(xr + 0.5f)));
        for (int x = c0; x <= c1; ++x) {
          const float lo = std::max(xl, x - 0.5f), hi = std::min(xr, x + 0.5f);
          if (hi <= lo) continue;
          row[x] = cv::saturate_cast<uchar>(row[x] + (hi - lo) * kWeight + 0.5f);
        }
      }
    }
  }
}

void zero(cv::Mat& m) {
  const std::size_t bytes = static_cast<std::size_t>(m.cols) * m.elemSize();
  for (int y = 0; y < m.rows; ++y) std::memset(m.ptr(y), 0, bytes);
}

bool affine_between(const cv::Point2f p[3], const cv::Point2f q[3], cv::Matx23f& m) {
  const double ux = p[1].x - p[0].x, uy = p[1].y - p[0].y;
  const double vx = p[2].x - p[0].x, vy = p[2].y - p[0].y;
  const double det = ux * vy - uy * vx;
  if (std::abs(det) < 1e-6) return false;
  // Inverse of [u v] times [q1-q0 q2-q0].
  const double i00 = vy / det, i01 = -vx / det, i10 = -uy / det, i11 = ux / det;
  const double ax = q[1].x - q[0].x, ay = q[1].y - q[0].y, bx = q[2].x - q[0].x,
               by = q[2].y - q[0].y;
  const double m00 = ax * i00 + bx * i10, m01 = ax * i01 + bx * i11;
  const double m10 = ay * i00 + by * i10, m11 = ay * i01 + by * i11;
  m = cv::Matx23f(static_cast<float>(m00), static_cast<float>(m01),
                  static_cast<float>(q[0].x - m00 * p[0].x - m01 * p[0].y), static_cast<float>(m10),
                  static_cast<float>(m11),
                  static_cast<float>(q[0].y - m10 * p[0].x - m11 * p[0].y));
  return true;
}

}  // namespace guise::render
