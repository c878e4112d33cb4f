#pragma once
// Internal: lets dlib read a cv::Mat (CV_8UC1) in place, without dlib's cv_image (which
// goes through OpenCV's removed C API) and without a per-frame copy.

#include <dlib/image_processing/generic_image.h>
#include <dlib/pixel.h>
#include <opencv2/core/mat.hpp>

namespace guise::track::detail {

/// \brief Read-only dlib generic-image view of an 8-bit single-channel cv::Mat.
struct GrayView {
  const unsigned char* data = nullptr;
  long rows = 0;
  long cols = 0;
  long step = 0;
  explicit GrayView(const cv::Mat& m)
      : data(m.data), rows(m.rows), cols(m.cols), step(static_cast<long>(m.step)) {}
};

inline long num_rows(const GrayView& v) { return v.rows; }
inline long num_columns(const GrayView& v) { return v.cols; }
inline const void* image_data(const GrayView& v) { return v.data; }
inline long width_step(const GrayView& v) { return v.step; }

}  // namespace guise::track::detail

namespace dlib {
template <>
struct image_traits<guise::track::detail::GrayView> {
  typedef unsigned char pixel_type;
};
}  // namespace dlib
