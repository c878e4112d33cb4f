#pragma once

#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "core/result.hpp"

namespace guise::track {

/// \brief Options of the HOG face detector.
struct DetectorOptions {
  /// Smallest face searched, as a fraction of the image height. The image is resized so
  /// that such a face is about the HOG window (80 px): a 176x144 clip is upscaled, a
  /// 640x480 frame is downscaled to about 355x266.
  float min_face_fraction = 0.30f;
  /// dlib's HOG window; faces smaller than this in the resized image are missed.
  int hog_window_px = 80;
  /// When nothing is found in the downscaled copy, search once more at full resolution
  /// (faces down to 80 px). Costly for video frames (HOG time grows with the pixel
  /// count); offline tools turn it on for photos with small faces.
  bool fallback_full_resolution = false;
  /// Detections scoring below this are dropped (dlib's adjust_threshold).
  double threshold = 0.0;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief dlib's frontal HOG face detector on a resized gray copy.
///
/// A dim copy (99% of its pixels under grey level 160) in which nothing was found is
/// histogram-equalised and searched again: dlib's HOG misses most faces whose grey
/// levels span only the lower part of the range (docs/tracking.md, "Faces unlike the
/// training set").
///
/// Slow compared with tracking (about 7 ms at 640x480): the daemon runs it on a worker
/// thread. One instance is not thread-safe; use one per thread.
class Detector {
 public:
  explicit Detector(DetectorOptions options = {});
  ~Detector();
  Detector(Detector&&) noexcept;
  Detector& operator=(Detector&&) noexcept;

  /// \brief Face boxes in pixels of \p gray (dlib's box convention), largest first.
  /// \p gray must be CV_8UC1; anything else (or an empty image) gives no boxes.
  std::vector<cv::Rect> detect(const cv::Mat& gray);

  /// \brief The resize factor detect() applies to an image of \p rows rows when it
  /// looks for faces down to \p min_face_fraction of the height.
  double scale_for(int rows, float min_face_fraction) const;
  double scale_for(int rows) const { return scale_for(rows, options_.min_face_fraction); }

  const DetectorOptions& options() const { return options_; }

 private:
  std::vector<cv::Rect> detect_at(const cv::Mat& gray, double k);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  DetectorOptions options_;
};

}  // namespace guise::track
