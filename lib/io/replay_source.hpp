#pragma once

#include <memory>

#include "core/result.hpp"
#include "io/source.hpp"
#include "io/spec.hpp"

namespace guise::io {

/// \brief Options of `replay:PATH?...`.
struct ReplayOptions {
  bool loop = false;      ///< loop=1: start again at the end
  bool realtime = false;  ///< realtime=1: deliver frames at the recording's rate, like a camera
  /// stall_at=N&stall_for=MS: after frame N, deliver nothing for MS milliseconds (a
  /// stalled camera, for fault tests and demos). 0 = never.
  long stall_at = 0;
  long stall_for_ms = 0;
  /// stall_every=N: the stall repeats every N frames after frame stall_at (a camera that
  /// stalls again and again, for soak runs). 0 = once.
  long stall_every = 0;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Opens a recording as a camera stand-in: a video file (decoded by FFmpeg), a y4m
/// file, or a folder of images (sorted by name). Errors name the file and say why.
Result<std::unique_ptr<Source>> open_replay_source(const Spec& spec, ReplayOptions defaults = {});

}  // namespace guise::io
