#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"
#include "io/fd.hpp"
#include "io/sink.hpp"

namespace guise::io {

/// \brief Checks \p format for a v4l2loopback output (pure): positive even width and
/// height, YUYV or I420, positive fps. Errors are kInvalidArgument and say what to change.
Result<void> validate_output_format(const OutputFormat& format);

/// \brief Writes avatar frames to a v4l2loopback device with write(2).
///
/// The format is set once (VIDIOC_S_FMT on the output queue) and the device stays open for
/// the sink's lifetime, so consumers (browsers, Zoom) keep seeing a camera. write() converts
/// into a buffer allocated once. Threading: write() from the output thread only.
class V4l2Sink final : public Sink {
 public:
  /// \brief Opens \p target: a /dev/videoN path, a card label ("guise"), or empty for "guise".
  static Result<std::unique_ptr<V4l2Sink>> open(const std::string& target,
                                                const OutputFormat& format);

  Result<void> write(const RenderedFrame& frame) override;
  std::string description() const override { return description_; }
  const std::string& path() const { return path_; }

 private:
  V4l2Sink() = default;
  Result<void> write_all(const std::uint8_t* data, std::size_t size);

  UniqueFd fd_;
  OutputFormat format_;
  std::string path_;
  std::string description_;
  std::vector<std::uint8_t> out_;  // one converted frame, allocated once
  cv::Mat scratch_;                // bgr_to_yuyv's I420 staging, sized on first write
};

}  // namespace guise::io
