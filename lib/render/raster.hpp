#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace guise::render {

/// \brief Writes \p id into every pixel of \p ids (CV_16UC1) whose centre lies in the
/// triangle \p t (pixel coordinates of \p ids). Half-open in x and y, so triangles that
/// share an edge neither overlap nor leave a gap. Allocation-free (cv::fillConvexPoly
/// copies its points to the heap on every call).
void fill_triangle_ids(cv::Mat& ids, const cv::Point2f t[3], std::uint16_t id);

/// \brief Anti-aliased coverage (0..255) of the simple polygon \p pts (n <= 16 points,
/// pixel coordinates of \p mask, even-odd rule) added into \p mask (CV_8UC1, saturating).
/// Four sub-scanlines per row, exact horizontal coverage. Allocation-free.
void fill_polygon_coverage(cv::Mat& mask, const cv::Point2f* pts, int n);

/// \brief Sets every byte of \p m (any type, ROI allowed) to 0, row by row; unlike
/// cv::Mat::setTo it allocates nothing.
void zero(cv::Mat& m);

/// \brief The affine map taking triangle (p0, p1, p2) onto (q0, q1, q2); false if p is
/// degenerate (twice its area below 1e-6 px^2).
bool affine_between(const cv::Point2f p[3], const cv::Point2f q[3], cv::Matx23f& m);

}  // namespace guise::render
