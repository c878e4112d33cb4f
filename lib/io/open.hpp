#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "core/result.hpp"
#include "io/devices.hpp"
#include "io/replay_source.hpp"
#include "io/sink.hpp"
#include "io/source.hpp"

namespace guise::io {

/// \brief Opens a source from its spec text (`v4l2:...`, `libcamera:...`, `replay:...`).
/// \p replay_defaults applies to replay sources (the daemon replays in real time).
Result<std::unique_ptr<Source>> open_source(std::string_view spec, const CaptureRequest& request,
                                            ReplayOptions replay_defaults = {});

/// \brief As open_source(), but a V4L2 camera given by path (`v4l2:/dev/videoN`) that does
/// not exist yet is no error: the source returned waits for it. Its read() answers
/// kDeviceLost and its reopen() kNotFound, both with one unchanging message, until the
/// node appears; then reopen() opens it and the source is that camera from then on.
/// \p waiting, when given, gets that message when the camera is absent (else it is emptied).
Result<std::unique_ptr<Source>> open_source_or_wait(std::string_view spec,
                                                    const CaptureRequest& request,
                                                    ReplayOptions replay_defaults = {},
                                                    std::string* waiting = nullptr);

/// \brief Opens a sink from its spec text (`v4l2:...`, `y4m:PATH`, `pipewire[:NAME]`,
/// `preview`).
Result<std::unique_ptr<Sink>> open_sink(std::string_view spec, const OutputFormat& format);

}  // namespace guise::io
