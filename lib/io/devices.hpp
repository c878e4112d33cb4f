#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "core/pixel_format.hpp"
#include "core/result.hpp"
#include "io/sink.hpp"
#include "io/source.hpp"
#include "io/spec.hpp"

namespace guise::io {

/// \brief What the daemon asks of a camera; the device may adjust it (propose/validate).
struct CaptureRequest {
  int width = 640;
  int height = 480;
  double fps = 30;
  std::optional<PixelFormat> format;  ///< nullopt = auto (YUYV, then MJPEG, then NV12)
};

/// \brief V4L2 capture: spec target is /dev/videoN or a card name (as v4l2-ctl lists it).
Result<std::unique_ptr<Source>> open_v4l2_source(const Spec& spec, const CaptureRequest& request);
/// \brief libcamera capture: spec target is a camera id (or empty for the first camera).
Result<std::unique_ptr<Source>> open_libcamera_source(const Spec& spec,
                                                      const CaptureRequest& request);
/// \brief v4l2loopback output: spec target is /dev/videoN or the card label ("guise").
Result<std::unique_ptr<Sink>> open_v4l2_sink(const Spec& spec, const OutputFormat& format);
/// \brief A GLFW window showing the output.
Result<std::unique_ptr<Sink>> open_preview_sink(const Spec& spec, const OutputFormat& format);

/// \brief The first V4L2 capture device that is not a v4l2loopback device, if any.
std::optional<std::string> find_camera_device();
/// \brief The v4l2loopback device whose card label is \p label, if any.
std::optional<std::string> find_loopback_device(std::string_view label);

}  // namespace guise::io
