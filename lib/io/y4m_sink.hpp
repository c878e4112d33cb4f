#pragma once

#include <memory>

#include "core/result.hpp"
#include "io/sink.hpp"
#include "io/spec.hpp"

namespace guise::io {

/// \brief Writes YUV4MPEG2 (4:2:0, C420jpeg) to a file or a fifo.
///
/// A regular file is written to PATH.partial and renamed to PATH when the sink closes, so
/// an interrupted run never leaves a half-written PATH. A fifo is opened without
/// blocking: until a reader opens it, frames are dropped; when the reader goes away
/// (EPIPE), the sink waits for the next one and starts it with a fresh stream header.
/// This is what Chrome's --use-file-for-fake-video-capture and ffmpeg read.
Result<std::unique_ptr<Sink>> open_y4m_sink(const Spec& spec, const OutputFormat& format);

}  // namespace guise::io
