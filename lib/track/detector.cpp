#include "track/detector.hpp"

#include <algorithm>
#include <cstdint>

#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"
#include "track/hog.hpp"

namespace guise::track {

struct Detector::Impl {
  detail::HogDetector hog;
  cv::Mat resized, equalized;  // reused between calls
};

namespace {
// A copy whose 99th-percentile grey level is under this is dim (docs/tracking.md).
constexpr int kDimBelow = 160;

// The grey level under which 99% of \p g's pixels lie (a histogram of a subsample).
int percentile99(const cv::Mat& g) {
  int hist[256] = {};
  int n = 0;
  for (int y = 0; y < g.rows; y += 2) {
    const std::uint8_t* row = g.ptr<std::uint8_t>(y);
    for (int x = 0; x < g.cols; x += 2, ++n) ++hist[row[x]];
  }
  int above = 0;
  for (int v = 255; v > 0; --v) {
    above += hist[v];
    if (above * 100 > n) return v;
  }
  return 0;
}
}  // namespace

Detector::Detector(DetectorOptions options) : impl_(std::make_unique<Impl>()), options_(options) {}
Detector::~Detector() = default;
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;

double Detector::scale_for(int rows, float fraction) const {
  const double min_face = std::max(1.0, static_cast<double>(fraction) * rows);
  return options_.hog_window_px / min_face;
}

std::vector<cv::Rect> Detector::detect(const cv::Mat& gray) {
  if (gray.empty() || gray.type() != CV_8UC1) return {};
  std::vector<cv::Rect> out = detect_at(gray, scale_for(gray.rows));
  if (out.empty() && options_.fallback_full_resolution && scale_for(gray.rows) < 1.0) {
    out = detect_at(gray, 1.0);
  }
  return out;
}

std::vector<cv::Rect> Detector::detect_at(const cv::Mat& gray, double k) {
  std::vector<cv::Rect> out;
  const cv::Mat* img = &gray;
  if (std::abs(k - 1.0) > 1e-3) {
    cv::resize(gray, impl_->resized, cv::Size(), k, k, k < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
    img = &impl_->resized;
  }
  if (img->cols < options_.hog_window_px || img->rows < options_.hog_window_px) return out;
  std::vector<cv::Rect> dets = impl_->hog.scan(*img, options_.threshold);
  if (dets.empty() && percentile99(*img) < kDimBelow) {
    // HOG's gradients of a dim frame are few grey levels against the sensor's noise;
    // stretched, the face's edges reach the strengths the detector was trained on.
    cv::equalizeHist(*img, impl_->equalized);
    dets = impl_->hog.scan(impl_->equalized, options_.threshold);
  }
  out.reserve(dets.size());
  for (const auto& d : dets) {
    const int x = static_cast<int>(std::lround(d.x / k));
    const int y = static_cast<int>(std::lround(d.y / k));
    const int w = static_cast<int>(std::lround(d.width / k));
    const int h = static_cast<int>(std::lround(d.height / k));
    out.emplace_back(x, y, w, h);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const cv::Rect& a, const cv::Rect& b) { return a.area() > b.area(); });
  return out;
}

Result<void> DetectorOptions::validate() const {
  return OptionCheck("detector options")
      .above_up_to("min_face_fraction", min_face_fraction, 0, 1)
      .in_range("hog_window_px", hog_window_px, 16, 1024)
      .in_range("threshold", threshold, -10, 10)
      .result();
}

}  // namespace guise::track
