#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/pixel_format.hpp"
#include "io/devices.hpp"

namespace guise::io {

/// \brief One (format, size, frame rate) a capture device offers.
struct OfferedMode {
  std::uint32_t fourcc = 0;  ///< V4L2_PIX_FMT_*; may be a format guise cannot decode
  int width = 0;
  int height = 0;
  double fps = 0;

  bool operator==(const OfferedMode&) const = default;
};

/// \brief Outcome of validating a CaptureRequest against what a device offers.
enum class NegotiationStatus {
  kValid,     ///< the request is met as asked
  kAdjusted,  ///< the closest offered mode differs from the request; reason says how
  kInvalid,   ///< nothing usable; reason says why and what to do
};

struct Negotiation {
  NegotiationStatus status = NegotiationStatus::kInvalid;
  OfferedMode mode;                         ///< the chosen mode (unset if kInvalid)
  PixelFormat format = PixelFormat::kYuyv;  ///< mode.fourcc as a PixelFormat
  std::string reason;                       ///< empty when kValid
};

/// \brief Frame rates within this many fps of the request count as the request (29.97 ~ 30).
inline constexpr double kFpsTolerance = 0.5;

/// \brief True if a capture source can decode \p format (one of kCaptureFormats).
bool capture_decodable(PixelFormat format);

/// \brief Picks the offered mode closest to \p request (propose -> validate).
///
/// Pure function. Closest means, in this order: nearest size (sum of width and height
/// differences), then a frame rate at or above the request (nearest), then the format
/// order YUYV, MJPEG, NV12, I420. A requested format narrows the choice to that format.
Negotiation negotiate_capture(std::span<const OfferedMode> offered, const CaptureRequest& request);

/// \brief "YUYV 640x480 30 fps" for messages.
std::string describe_mode(const OfferedMode& mode);

}  // namespace guise::io
