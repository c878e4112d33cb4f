#pragma once
// The one 2-D similarity fit every stage uses: the aligner's cascade frame, the shape
// model's Procrustes alignment and the renderer's head motion. Header-only, no OpenCV.

#include <cstddef>

namespace guise {

/// \brief A 2-D similarity without reflection: (x, y) -> (a x - b y + tx, b x + a y + ty),
/// where a = s cos(theta) and b = s sin(theta).
template <typename T>
struct Similarity2 {
  T a = 1, b = 0, tx = 0, ty = 0;
};

/// \brief The least-squares similarity taking points src(i) onto dst(i), i = 0 .. n-1
/// (Umeyama's closed form in 2-D, summed in index order, in T). \p src and \p dst are
/// called as src(i, 0) for x and src(i, 1) for y. With all source points on one spot
/// (nothing to rotate or scale) the result is the translation between the centroids.
template <typename T, typename Src, typename Dst>
Similarity2<T> fit_similarity(std::size_t n, const Src& src, const Dst& dst) {
  T mx = 0, my = 0, nx = 0, ny = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mx += src(i, 0), my += src(i, 1), nx += dst(i, 0), ny += dst(i, 1);
  }
  const T count = static_cast<T>(n);
  mx /= count, my /= count, nx /= count, ny /= count;
  // Complex least squares: (a + ib) = sum conj(p) q / sum |p|^2.
  T a = 0, b = 0, d = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const T px = src(i, 0) - mx, py = src(i, 1) - my;
    const T qx = dst(i, 0) - nx, qy = dst(i, 1) - ny;
    a += px * qx + py * qy;
    b += px * qy - py * qx;
    d += px * px + py * py;
  }
  if (d <= static_cast<T>(1e-12)) return {1, 0, nx - mx, ny - my};
  a /= d, b /= d;
  return {a, b, nx - a * mx + b * my, ny - b * mx - a * my};
}

}  // namespace guise
