#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/result.hpp"
#include "io/sink.hpp"
#include "io/spec.hpp"

namespace guise::io {

/// The highest frame rate a y4m sink writes in its header.
inline constexpr int kMaxY4mFps = 240;

/// \brief Writes YUV4MPEG2 (4:2:0, C420jpeg) to a file, a fifo, a character device or
/// standard output (PATH "-").
///
/// A regular file (or a new one) is written to a temporary file `.NAME.XXXXXX.partial` in
/// its folder and renamed onto PATH by close(), so an interrupted run never leaves a
/// half-written PATH; through a symlink the file it names is replaced, not the link. A
/// fifo is opened without blocking: until a reader opens it, frames are dropped; when the
/// reader goes away (EPIPE), the sink waits for the next one and starts it with a fresh
/// stream header. This is what Chrome's --use-file-for-fake-video-capture and ffmpeg
/// read. A character device (/dev/null) and standard output are written as they come,
/// never renamed onto. Folders, sockets and block devices are refused here.
Result<std::unique_ptr<Sink>> open_y4m_sink(const Spec& spec, const OutputFormat& format);

/// \brief Refuses two y4m sinks on one file (\p paths as given after `y4m:`): the second
/// would overwrite the first at close. Devices may repeat; "-" may not.
Result<void> check_y4m_targets(const std::vector<std::string>& paths);

}  // namespace guise::io
