#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"
#include "io/sink.hpp"

namespace guise::io {

/// \brief The entry point of the preview module (guise-preview.so, built from this folder),
/// which io::open_preview_sink() loads with dlopen() the first time a preview is asked
/// for: guised itself links no GLFW and no desktop GL. It opens a PreviewSink, or returns
/// null with the error's Errc in \p code and its message in \p error (NUL-terminated, cut
/// to \p error_size).
inline constexpr const char* kPreviewEntry = "guise_preview_open";
using PreviewOpenFn = Sink* (*)(const OutputFormat* format, int* code, char* error,
                                std::size_t error_size);

/// \brief A GLFW 3.3 window showing the output (legacy GL texture blit).
///
/// Every GLFW and GL call happens on the sink's own thread, so write() (output thread)
/// only copies the frame into a mailbox allocated once (latest frame wins) and wakes it.
/// When the user closes the window, write() returns kEndOfStream: the daemon drops this
/// sink and carries on with the others. One preview per process.
class PreviewSink final : public Sink {
 public:
  /// \brief Opens the window; fails (kUnsupported) when there is no display.
  static Result<std::unique_ptr<PreviewSink>> open(const OutputFormat& format);
  ~PreviewSink() override;

  Result<void> write(const RenderedFrame& frame) override;
  std::string description() const override;
  /// \brief Drawn in a darkened band along the bottom of each frame written after it.
  void set_caption(const std::string& text) override;

  /// \brief True once the window was closed (by the user or request_close()).
  bool closed() const { return closed_.load(); }
  /// \brief Closes the window as the window manager's close button does (for tests).
  void request_close();
  /// \brief Redraws the last frame and reads back what the window shows (BGR, the
  /// framebuffer's size). For tests and screenshots; not for the frame path.
  Result<cv::Mat> snapshot(std::chrono::milliseconds timeout);

 private:
  explicit PreviewSink(const OutputFormat& format);
  void run();
  void wake();

  OutputFormat format_;
  std::thread thread_;
  std::atomic<bool> closed_{false};
  std::atomic<bool> stop_{false};
  std::atomic<bool> close_requested_{false};

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool started_ = false;  // init finished (ok or not)
  std::string init_error_;
  cv::Mat pending_;  // written by write(), swapped with shown_ by the GL thread
  std::string caption_;  // the writer's thread only
  bool has_pending_ = false;
  bool snapshot_wanted_ = false;
  bool snapshot_ready_ = false;
  cv::Mat snapshot_;
  std::string gl_renderer_;
  std::mutex wake_mutex_;
  bool glfw_live_ = false;  // GLFW initialised and the window exists
};

}  // namespace guise::io
