#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "core/frame.hpp"
#include "core/pixel_format.hpp"
#include "core/result.hpp"

namespace guise::io {

/// \brief The format every sink of one daemon is opened with.
struct OutputFormat {
  int width = 1280;
  int height = 720;
  int fps = 30;
  PixelFormat pixel_format = PixelFormat::kYuyv;  ///< kYuyv or kI420
};

/// \brief What a sink says of itself for `guisectl status` (any thread may ask).
struct SinkStatus {
  std::string state;                       ///< e.g. "streaming", "no consumer"; empty: writing
  int consumers = -1;                      ///< programs reading it now; -1: cannot tell
  std::optional<std::uint64_t> delivered;  ///< frames that reached a reader; unset: every write
  std::uint64_t dropped = 0;               ///< frames a reader missed (no free buffer)
  std::string format;                      ///< the negotiated format, when readers choose it
};

/// \brief Where avatar frames go: a v4l2loopback device, a y4m file or fifo, a preview.
///
/// A sink accepts only RenderedFrame: camera pixels cannot reach it by construction
/// (docs/design.md, the privacy invariant). write() is called from the output thread only.
class Sink {
 public:
  virtual ~Sink() = default;
  /// \brief Writes one frame (complete, or an error). The frame has the OutputFormat size.
  virtual Result<void> write(const RenderedFrame& frame) = 0;
  virtual std::string description() const = 0;
  /// \brief Finishes the output (a y4m file is published here); an error says what was
  /// lost. Called once, from the thread that wrote; the destructor closes a sink that was
  /// not closed, logging what close() would have returned.
  virtual Result<void> close() { return {}; }
  /// \brief Its state now; thread-safe (the control thread asks while the output writes).
  virtual SinkStatus status() const { return {}; }
  /// \brief A line of text for the user's own eyes (the guided capture's prompt), shown
  /// over the frames written from now on by the sinks a person watches (the preview
  /// window); "" removes it. The virtual cameras ignore it: callers never see it. Called
  /// from the thread that writes.
  virtual void set_caption(const std::string& text) { (void)text; }
};

}  // namespace guise::io
