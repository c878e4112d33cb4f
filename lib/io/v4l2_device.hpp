#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"
#include "io/devices.hpp"
#include "io/fd.hpp"
#include "io/v4l2_negotiate.hpp"

/// \file Low-level V4L2 helpers shared by the capture source and the loopback sink.
namespace guise::io::v4l2 {

/// \brief The driver name v4l2loopback reports in VIDIOC_QUERYCAP.
inline constexpr std::string_view kLoopbackDriver = "v4l2 loopback";

/// \brief What VIDIOC_QUERYCAP says about one device node.
struct DeviceCaps {
  std::string path;
  std::string driver;
  std::string card;
  std::string bus_info;
  std::uint32_t capabilities = 0;  ///< of the whole physical device
  std::uint32_t device_caps = 0;   ///< of this node (falls back to capabilities)

  bool capture() const;         ///< single-planar video capture
  bool capture_mplane() const;  ///< multi-planar capture only (not supported)
  bool output() const;          ///< video output
  bool streaming() const;
  bool loopback() const { return driver == kLoopbackDriver; }
  /// \brief A v4l2loopback node offering Video Capture and Video Output at once. On a
  /// node with exclusive_caps=1 that means its producer has gone while a reader held it:
  /// the node keeps the old producer's format, with nobody writing, until the last
  /// opener closes. (With exclusive_caps=0 every node says both, always.)
  bool loopback_without_producer() const { return loopback() && capture() && output(); }
  /// \brief "/dev/video0 (HD Webcam, uvcvideo)".
  std::string describe() const;
};

/// \brief ioctl() that retries on EINTR. \return ioctl's result (errno set on -1).
int xioctl(int fd, unsigned long request, void* arg);

/// \brief /dev/video* nodes, sorted by number.
std::vector<std::string> list_video_nodes();

/// \brief Opens \p path read-write, non-blocking, close-on-exec, and checks it is a
/// character device. Errors name the path and say what to do (missing, permission, busy).
Result<UniqueFd> open_node(const std::string& path);

/// \brief VIDIOC_QUERYCAP; a non-V4L2 file gives kUnsupported naming it.
Result<DeviceCaps> query_caps(int fd, const std::string& path);

/// \brief Every /dev/video* node that answers VIDIOC_QUERYCAP (opened briefly).
std::vector<DeviceCaps> scan_devices();

/// \brief "cameras here: /dev/video0 (HD Webcam, uvcvideo)" or "there is no V4L2 camera".
std::string describe_cameras();

/// \brief Enumerates formats, sizes and frame intervals (VIDIOC_ENUM_FMT, ENUM_FRAMESIZES,
/// ENUM_FRAMEINTERVALS). Stepwise ranges contribute their ends and \p hint clamped into
/// them, so negotiate_capture() can pick the request when the device allows it.
std::vector<OfferedMode> enumerate_modes(int fd, const CaptureRequest& hint);

/// \brief The node whose card matches \p name: exact, then case-insensitive, then a
/// case-insensitive substring; capture nodes before others (a UVC camera's metadata node
/// has the same card). Pure.
std::optional<std::string> find_by_card(std::span<const DeviceCaps> devices,
                                        const std::string& name);

/// \brief Where a lost camera is now: the capture node with the same card and bus, else
/// the same card (it may come back as another /dev/videoN), else \p old_path if it is a
/// capture node again. Pure.
std::optional<std::string> pick_reopen_device(std::span<const DeviceCaps> devices,
                                              const std::string& card,
                                              const std::string& bus_info,
                                              const std::string& old_path);

/// \brief \p devices less the exclusive_caps=1 loopback nodes whose producer has gone
/// (loopback_without_producer()): reopening one would hold its stale format and keep a
/// new producer from setting another (v4l2loopback 0.12 fixes the format while anyone
/// holds the node). Only for a camera seen as an exclusive_caps=1 node before. Pure.
std::vector<DeviceCaps> without_stale_loopbacks(std::span<const DeviceCaps> devices);

/// \brief strerror() of \p err as a std::string.
std::string errno_string(int err);

}  // namespace guise::io::v4l2
