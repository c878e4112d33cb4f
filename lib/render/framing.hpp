#pragma once

#include <optional>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/render_modes.hpp"

namespace guise::render {

using guise::Framing;  // core/render_modes.hpp: the enum and its names
using guise::parse_framing;

/// \brief The 2x3 affine map (CV_64F) from avatar image pixels to output pixels.
///
/// Portrait: the landmarks' bounding box (brows to chin) becomes 1/3 of the output height,
/// centred horizontally, with the face centre at 45% of the height. Portrait and
/// letterbox never enlarge the image more than 3 times: a small photo shows smaller, whole,
/// on the backdrop (background.hpp), rather than as smooth ramps of a few pixels.
cv::Mat framing_transform(const avatar::Avatar& avatar, cv::Size output, Framing framing);

}  // namespace guise::render
