#pragma once

#include <opencv2/core/mat.hpp>

#include "track/face_state.hpp"

namespace guise::track {

/// \brief Pupil (eq. 19) and lid opening of eye \p eye (0: points 36-41, 1: 42-47).
///
/// The pupil is the centre of mass of the pixels inside the eye polygon, each weighted
/// by N(I(x); mu, sigma^2) with mu the darkest grey level in the eye (its 5th percentile)
/// and sigma from the spread of the eye's grey levels: dark iris pixels count most.
EyeState estimate_eye(const cv::Mat& gray, const Shape2D& points, int eye);

/// \brief Inner-lip gap (62-66) over mouth width (60-64).
float mouth_openness(const Shape2D& points);

}  // namespace guise::track
