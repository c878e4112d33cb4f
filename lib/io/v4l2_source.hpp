#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "core/frame.hpp"
#include "core/mjpeg_decoder.hpp"
#include "core/pixel_format.hpp"
#include "io/devices.hpp"
#include "io/fd.hpp"
#include "io/source.hpp"

namespace guise::io {

/// \brief V4L2 capture with mmap streaming (4 driver buffers), decoded to BGR into a
/// BufferPool of 4 frames. Latest frame wins: read() drains every ready buffer and keeps
/// only the newest.
///
/// Threading: read() and reopen() from the capture thread; interrupt() and info() from any.
class V4l2Source final : public Source {
 public:
  /// \brief Resolves \p target (a /dev/videoN path, a card name, or empty for the first
  /// camera), negotiates \p request and starts streaming.
  static Result<std::unique_ptr<V4l2Source>> open(const std::string& target,
                                                  const CaptureRequest& request);
  ~V4l2Source() override;

  Result<CameraFrame> read(std::chrono::milliseconds timeout) override;
  Result<void> reopen() override;
  Result<void> restart() override;
  SourceInfo info() const override;
  void interrupt() override;

  /// \brief Frames the driver delivered that read() skipped (latest frame wins) or that
  /// found the pool exhausted.
  std::uint64_t dropped() const { return dropped_; }
  /// \brief The device node in use (it may change across reopen()).
  std::string path() const;

 private:
  V4l2Source(std::string target, const CaptureRequest& request);
  Result<std::string> resolve_for_reopen() const;
  Result<void> start(const std::string& path);
  void stop();
  Error mark_lost(const std::string& what, int err);
  bool requeue(std::uint32_t index);
  Result<CameraFrame> deliver(std::uint32_t index, std::uint32_t bytesused, TimestampNs ts);
  std::span<const std::uint8_t> packed(std::span<const std::uint8_t> data);

  std::string target_;  // as the user gave it
  CaptureRequest request_;
  std::string card_, bus_info_;  // identity of the device, to find it again after unplug
  // Seen as a v4l2loopback node with exclusive_caps=1 (capture only while a producer
  // streams): a reopen then waits for a producer rather than take the node's stale format.
  bool exclusive_loopback_ = false;

  UniqueFd fd_;
  UniqueFd wake_;  // eventfd: interrupt() makes poll() return
  std::vector<MappedRegion> buffers_;
  bool streaming_ = false;
  bool lost_ = false;

  PixelFormat format_ = PixelFormat::kYuyv;
  int width_ = 0;
  int height_ = 0;
  double fps_ = 0;
  std::uint32_t bytesperline_ = 0;

  std::unique_ptr<BufferPool> pool_;
  // Pools of an earlier resolution; kept until consumers return every frame of theirs.
  std::vector<std::unique_ptr<BufferPool>> retired_pools_;
  MjpegDecoder decoder_;
  std::vector<std::uint8_t> packed_;  // for drivers that pad rows (bytesperline > width)
  std::uint64_t sequence_ = 0;
  std::uint64_t dropped_ = 0;

  mutable std::mutex info_mutex_;
  SourceInfo info_;
  std::string path_;
};

}  // namespace guise::io
