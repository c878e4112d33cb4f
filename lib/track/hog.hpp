#pragma once
// Internal: dlib's HOG face detector behind a plain interface, in a translation unit of its
// own. Its scan is dlib's template code, instantiated here; sanitizer builds compile this
// file without instrumentation (lib/track/CMakeLists.txt), as they do not instrument the
// prebuilt libraries (OpenCV, libdlib) either, and everything of guise's around it
// (track::Detector: scaling, the dim-frame retry, the boxes) stays checked.

#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace guise::track::detail {

/// \brief dlib's frontal face detector (get_frontal_face_detector()).
class HogDetector {
 public:
  HogDetector();
  ~HogDetector();

  /// \brief The faces in \p gray (CV_8UC1, read in place) whose score is above
  /// \p threshold, in its pixels (dlib's inclusive rectangles as x, y, width, height).
  std::vector<cv::Rect> scan(const cv::Mat& gray, double threshold);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace guise::track::detail
