#pragma once

#include <string>
#include <vector>

/// \file libcamera capture behind the Source interface; open it with
/// open_libcamera_source() (io/devices.hpp).
namespace guise::io {

/// \brief Ids of the cameras libcamera finds, in its order; empty without libcamera.
///
/// Shares the process' one libcamera CameraManager with open sources (libcamera allows
/// only one per process).
std::vector<std::string> list_libcamera_cameras();

/// \brief True when this build has libcamera support (GUISE_HAVE_LIBCAMERA).
bool libcamera_built();

}  // namespace guise::io
