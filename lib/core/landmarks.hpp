#pragma once
// The 68 facial points every stage shares: the tracker's fit, an avatar's annotation, the
// transfer's shapes and the renderer's mesh are all this one type.

#include <Eigen/Core>

namespace guise {

/// \brief Number of landmarks (iBUG-68 layout, the order dlib's predictor and menpo use).
inline constexpr int kNumPoints = 68;

/// \brief 68 image points, one row per landmark, (x, y) in pixels of their image.
using Shape2D = Eigen::Matrix<float, kNumPoints, 2>;

}  // namespace guise
