// dlib's HOG scan, kept apart (track/hog.hpp): sanitizer builds leave it uninstrumented.
#include "track/hog.hpp"

#include <dlib/image_processing/frontal_face_detector.h>

#include "track/dlib_view.hpp"

namespace guise::track::detail {

struct HogDetector::Impl {
  dlib::frontal_face_detector hog = dlib::get_frontal_face_detector();
};

HogDetector::HogDetector() : impl_(std::make_unique<Impl>()) {}
HogDetector::~HogDetector() = default;

std::vector<cv::Rect> HogDetector::scan(const cv::Mat& gray, double threshold) {
  const std::vector<dlib::rectangle> dets = impl_->hog(GrayView(gray), threshold);
  std::vector<cv::Rect> out;
  out.reserve(dets.size());
  for (const auto& d : dets) {
    out.emplace_back(static_cast<int>(d.left()), static_cast<int>(d.top()), static_cast<int>(d.width()),
                     static_cast<int>(d.height()));
  }
  return out;
}

}  // namespace guise::track::detail
