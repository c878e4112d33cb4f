#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "core/frame.hpp"
#include "core/result.hpp"

namespace guise::io {

/// \brief What a source delivers once opened.
struct SourceInfo {
  std::string description;  ///< e.g. "v4l2:/dev/video0 (HD Webcam) 640x480 YUYV 30 fps"
  int width = 0;
  int height = 0;
  double fps = 0;
};

/// \brief A camera or a recording. Frames come from the source's own BufferPool.
///
/// Threading: read() is called from one thread (the capture thread); interrupt() may be
/// called from any thread to make a blocked read() return kTimeout promptly.
class Source {
 public:
  virtual ~Source() = default;

  /// \brief Waits up to \p timeout for the next frame.
  ///
  /// Errors: kTimeout (nothing arrived: a stall), kEndOfStream (a finite recording ended),
  /// kDeviceLost (unplugged: call reopen() later), kCorrupt (a bad frame, skip it),
  /// kBusy (the pool is exhausted because consumers hold every frame).
  virtual Result<CameraFrame> read(std::chrono::milliseconds timeout) = 0;

  /// \brief Tries to reopen a lost device. Sources that cannot be lost return ok.
  virtual Result<void> reopen() { return {}; }

  /// \brief Closes the device and opens it again, for a camera that stalled for long: a
  /// producer may have changed the format, which it cannot do while we hold the device.
  /// Sources without a device to release just reopen().
  virtual Result<void> restart() { return reopen(); }

  virtual SourceInfo info() const = 0;

  /// \brief Wakes a blocked read(); thread-safe.
  virtual void interrupt() {}
};

}  // namespace guise::io
