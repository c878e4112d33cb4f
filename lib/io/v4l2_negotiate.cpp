#include "io/v4l2_negotiate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <tuple>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace guise::io {
namespace {

int format_rank(PixelFormat f) {
  for (int i = 0; i < static_cast<int>(std::size(kCaptureFormats)); ++i) {
    if (kCaptureFormats[i] == f) return i;
  }
  return -1;
}

std::optional<PixelFormat> decodable(std::uint32_t fourcc) {
  auto f = from_fourcc(fourcc);
  if (!f || format_rank(*f) < 0) return std::nullopt;
  return f;
}

// Below-request rates are worse than any rate at or above it: a slower camera makes the
// avatar lag, a faster one only costs dropped frames (latest frame wins).
double fps_cost(double fps, double wanted) {
  if (std::abs(fps - wanted) <= kFpsTolerance) return 0;
  if (fps > wanted) return fps - wanted;
  return 1e6 + (wanted - fps);
}

std::string list_formats(std::span<const OfferedMode> offered) {
  std::set<std::uint32_t> seen;
  std::string out;
  for (const auto& m : offered) {
    if (!seen.insert(m.fourcc).second) continue;
    if (!out.empty()) out += ", ";
    out += fourcc_string(m.fourcc);
  }
  return out;
}

std::string fps_string(double fps) {
  return std::abs(fps - std::round(fps)) < 0.01 ? fmt::format("{:.0f}", fps)
                                                 : fmt::format("{:.2f}", fps);
}

}  // namespace

bool capture_decodable(PixelFormat format) { return format_rank(format) >= 0; }

std::string describe_mode(const OfferedMode& mode) {
  return fmt::format("{} {}x{} {} fps", fourcc_string(mode.fourcc), mode.width, mode.height,
                     fps_string(mode.fps));
}

Negotiation negotiate_capture(std::span<const OfferedMode> offered, const CaptureRequest& request) {
  Negotiation out;
  if (request.width <= 0 || request.height <= 0 || !(request.fps > 0)) {
    out.reason = fmt::format("asked for {}x{} at {} fps: width, height and fps must be positive",
                             request.width, request.height, request.fps);
    return out;
  }
  if (request.format && format_rank(*request.format) < 0) {
    out.reason = fmt::format("cannot capture {}: guise decodes yuyv, mjpeg, nv12 or i420 from "
                             "a camera",
                             to_string(*request.format));
    return out;
  }
  if (offered.empty()) {
    out.reason = "the device offers no capture formats";
    return out;
  }

  const OfferedMode* best = nullptr;
  std::tuple<long, double, int> best_cost{std::numeric_limits<long>::max(), 0, 0};
  for (const auto& m : offered) {
    auto f = decodable(m.fourcc);
    if (!f || m.width <= 0 || m.height <= 0 || !(m.fps > 0)) continue;
    if (request.format && *f != *request.format) continue;
    const std::tuple<long, double, int> cost{
        std::labs(m.width - request.width) + std::labs(m.height - request.height),
        fps_cost(m.fps, request.fps), format_rank(*f)};
    if (!best || cost < best_cost) {
      best = &m;
      best_cost = cost;
    }
  }
  if (!best) {
    if (request.format) {
      out.reason = fmt::format("the device does not offer {} (it offers: {}); drop the format "
                               "setting to let guise choose",
                               to_string(*request.format), list_formats(offered));
    } else {
      out.reason = fmt::format("the device offers no format guise can decode (it offers: {}; "
                               "guise reads YUYV, MJPG, NV12 or YU12)",
                               list_formats(offered));
    }
    return out;
  }

  out.mode = *best;
  out.format = *decodable(best->fourcc);
  std::vector<std::string> changes;
  if (best->width != request.width || best->height != request.height) {
    changes.push_back(fmt::format("size {}x{} instead of {}x{}", best->width, best->height,
                                  request.width, request.height));
  }
  if (std::abs(best->fps - request.fps) > kFpsTolerance) {
    changes.push_back(
        fmt::format("{} fps instead of {}", fps_string(best->fps), fps_string(request.fps)));
  }
  if (changes.empty()) {
    out.status = NegotiationStatus::kValid;
    return out;
  }
  out.status = NegotiationStatus::kAdjusted;
  out.reason = fmt::format("the closest mode the device offers is {}: {}", describe_mode(*best),
                           fmt::join(changes, ", "));
  return out;
}

}  // namespace guise::io
