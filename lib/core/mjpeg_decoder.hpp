#pragma once

#include <cstdint>
#include <span>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"

namespace guise {

/// \brief Decodes MJPEG frames (one JPEG each) into BGR with libjpeg-turbo.
///
/// The decompressor handle is created once; decoding into a correctly sized \p bgr
/// allocates nothing. Not thread-safe: one decoder per thread.
class MjpegDecoder {
 public:
  MjpegDecoder();
  ~MjpegDecoder();
  MjpegDecoder(const MjpegDecoder&) = delete;
  MjpegDecoder& operator=(const MjpegDecoder&) = delete;

  /// \brief Reads the image size from the JPEG header.
  Result<cv::Size> peek_size(std::span<const std::uint8_t> jpeg);
  /// \brief Decodes \p jpeg into \p bgr (re-created only if the size changes).
  Result<void> decode(std::span<const std::uint8_t> jpeg, cv::Mat& bgr);

 private:
  /// A new decompressor after an error: libjpeg-turbo 2.1 leaves the old one failing every
  /// later frame with the same error (one bad frame from the camera would be the last good).
  void reset();

  void* handle_ = nullptr;  // tjhandle
};

}  // namespace guise
