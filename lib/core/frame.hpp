#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/clock.hpp"

namespace guise {

/// \brief A fixed set of equally sized BGR images, allocated once and recycled.
///
/// acquire() never allocates: it hands out a free slot or nothing (the caller drops the
/// frame and counts it). A slot returns to the pool when its last BufferRef goes away.
/// Thread-safe. The pool must outlive every BufferRef it handed out.
class BufferPool {
 public:
  class Ref;

  BufferPool(int width, int height, int cv_type, std::size_t count);
  BufferPool(const BufferPool&) = delete;
  BufferPool& operator=(const BufferPool&) = delete;

  /// \return a free buffer, or std::nullopt if every buffer is in use.
  std::optional<Ref> acquire();

  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t capacity() const { return slots_.size(); }
  std::size_t available() const;

 private:
  struct Slot {
    cv::Mat mat;
    std::atomic<int> refs{0};
  };
  void release(std::size_t index);

  int width_;
  int height_;
  std::vector<std::unique_ptr<Slot>> slots_;
  mutable std::mutex mutex_;
  std::vector<std::size_t> free_;  // capacity reserved up front: push_back never allocates
};

/// \brief A counted reference to one pool buffer. Copying shares the buffer.
class BufferPool::Ref {
 public:
  Ref() = default;
  Ref(const Ref& other);
  Ref(Ref&& other) noexcept;
  Ref& operator=(Ref other) noexcept;
  ~Ref();

  explicit operator bool() const { return pool_ != nullptr; }
  cv::Mat& mat() const { return pool_->slots_[index_]->mat; }
  /// \return how many Refs share this buffer (for tests).
  int use_count() const { return pool_ ? pool_->slots_[index_]->refs.load() : 0; }

 private:
  friend class BufferPool;
  Ref(BufferPool* pool, std::size_t index) : pool_(pool), index_(index) {}
  BufferPool* pool_ = nullptr;
  std::size_t index_ = 0;
};

/// Keys that grant write access to frame pixels (the passkey idiom). Only the
/// classes befriended here can construct one, so a reviewer can list every writer.
class CaptureKey {
  CaptureKey() = default;
  friend class CaptureAccess;
};
class RenderKey {
  RenderKey() = default;
  friend class RenderAccess;
};

/// \brief A frame of one kind: pooled BGR pixels, a sequence number, a timestamp.
///
/// CameraFrame (pixels from a camera or a replayed recording) and RenderedFrame (pixels
/// the renderer made) are distinct types built from this template. Sinks accept only
/// RenderedFrame, and the only code that can write a RenderedFrame's pixels is code that
/// holds a RenderKey (lib/render). This is the structural half of the privacy invariant.
template <typename Tag, typename Key>
class Frame {
 public:
  Frame() = default;
  Frame(BufferPool::Ref buffer, std::uint64_t sequence, TimestampNs timestamp)
      : buffer_(std::move(buffer)), sequence_(sequence), timestamp_(timestamp) {}

  explicit operator bool() const { return static_cast<bool>(buffer_); }
  /// \brief Read-only pixels (BGR, 8 bit).
  const cv::Mat& pixels() const { return buffer_.mat(); }
  /// \brief Writable pixels, for holders of the frame kind's key.
  cv::Mat& mutable_pixels(const Key&) { return buffer_.mat(); }

  std::uint64_t sequence() const { return sequence_; }
  TimestampNs timestamp() const { return timestamp_; }
  int width() const { return buffer_.mat().cols; }
  int height() const { return buffer_.mat().rows; }

  /// \brief The pixels already converted to YUYV (height x width, CV_8UC2), when the
  /// producer attached them after its last write; null otherwise. A sink that writes YUYV
  /// takes these bytes instead of converting the frame again (and again, when the output
  /// thread repeats a frame).
  const cv::Mat* yuyv() const { return yuyv_ ? &yuyv_.mat() : nullptr; }
  /// \brief Attaches \p bytes as yuyv() (the key holder fills them with the conversion of
  /// pixels(), and writes no pixel afterwards).
  cv::Mat& attach_yuyv(const Key&, BufferPool::Ref bytes) {
    yuyv_ = std::move(bytes);
    return yuyv_.mat();
  }

 private:
  BufferPool::Ref buffer_;
  BufferPool::Ref yuyv_;
  std::uint64_t sequence_ = 0;
  TimestampNs timestamp_ = 0;
};

struct CameraTag;
struct RenderTag;
/// \brief Pixels of the real camera (or a replayed recording). Never reaches a sink.
using CameraFrame = Frame<CameraTag, CaptureKey>;
/// \brief Pixels the renderer made. The only frame type a sink accepts.
using RenderedFrame = Frame<RenderTag, RenderKey>;

/// \brief Grants CaptureKey to frame sources (lib/io).
class CaptureAccess {
 public:
  static CaptureKey key() { return CaptureKey{}; }
};

}  // namespace guise
