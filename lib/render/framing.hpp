#pragma once

#include <optional>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"

namespace guise::render {

/// \brief How the avatar image is placed in the output frame.
enum class Framing {
  kPortrait,   ///< crop and scale so the face sits like a user's in a call (~1/3 of the height)
  kLetterbox,  ///< the whole image, scaled to fit, bars in the background colour
  kKeep,       ///< the whole image stretched to the output, nothing moved
};

std::optional<Framing> parse_framing(std::string_view name);

/// \brief The 2x3 affine map (CV_64F) from avatar image pixels to output pixels.
///
/// Portrait: the landmarks' bounding box (brows to chin) becomes 1/3 of the output height,
/// centred horizontally, with the face centre at 45% of the height. Portrait and
/// letterbox never enlarge the image more than 3 times: a small photo shows smaller, whole,
/// on the backdrop (background.hpp), rather than as smooth ramps of a few pixels.
cv::Mat framing_transform(const avatar::Avatar& avatar, cv::Size output, Framing framing);

}  // namespace guise::render
