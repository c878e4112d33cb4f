#pragma once

#include <string>
#include <vector>

#include "config/config.hpp"
#include "core/result.hpp"

namespace guise::runtime {

/// \brief Fills in the source and the sinks that neither the command line nor the config
/// names: the first V4L2 camera that is not a loopback; for the sink "auto", the PipeWire
/// camera node when a PipeWire server answers and the v4l2loopback device labelled "guise"
/// when it is loaded (both at once, so apps find guise whichever way they look). An error
/// says what is missing and how to name one.
Result<void> resolve_endpoints(const config::Config& c, std::string& source,
                               std::vector<std::string>& sinks);

}  // namespace guise::runtime
