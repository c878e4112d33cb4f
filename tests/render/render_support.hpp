#pragma once
// Helpers shared by the renderer tests (not a test file itself).

#include <cmath>
#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"

namespace guise::render::test {

/// Mean absolute difference over all channels (and \p mask pixels, if given).
inline double mad(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask = cv::Mat()) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d, mask);
  return (m[0] + m[1] + m[2]) / 3;
}

/// \p p with the mouth opened by \p px: the lower lips and the chin moved down.
inline avatar::Landmarks open_mouth(avatar::Landmarks p, float px) {
  for (int i : {5, 6, 7, 8, 9, 10, 11, 55, 56, 57, 58, 59, 65, 66, 67}) p(i, 1) += px;
  for (int i : {6, 7, 8, 9, 10}) p(i, 1) += 0.3f * px;
  return p;
}

/// \p p rotated by \p degrees about its centroid, then shifted by \p shift.
inline avatar::Landmarks rotate(const avatar::Landmarks& p, float degrees,
                                cv::Point2f shift = {0, 0}) {
  const float cx = p.col(0).mean(), cy = p.col(1).mean();
  const float c = std::cos(degrees * static_cast<float>(CV_PI) / 180),
              s = std::sin(degrees * static_cast<float>(CV_PI) / 180);
  avatar::Landmarks q;
  for (int i = 0; i < 68; ++i) {
    const float x = p(i, 0) - cx, y = p(i, 1) - cy;
    q(i, 0) = cx + c * x - s * y + shift.x;
    q(i, 1) = cy + s * x + c * y + shift.y;
  }
  return q;
}

}  // namespace guise::render::test
