#pragma once

#include <memory>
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

/// \brief Opens a sink from its spec text (`v4l2:...`, `y4m:PATH`, `pipewire[:NAME]`,
/// `preview`).
Result<std::unique_ptr<Sink>> open_sink(std::string_view spec, const OutputFormat& format);

}  // namespace guise::io
