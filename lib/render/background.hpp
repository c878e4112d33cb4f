#pragma once

#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"
#include "render/mesh.hpp"

namespace guise::render {

/// \brief What shows behind the avatar's head: its own image (keep), a colour or an image.
struct Background {
  avatar::BackgroundMode mode = avatar::BackgroundMode::kKeep;
  cv::Scalar colour{0, 0, 0};  ///< BGR, for kColour
  cv::Mat image;               ///< BGR 8 bit, for kImage
  std::string spec = "keep";   ///< as written: "keep", "#rrggbb" or the image's path
};

/// \brief Parses config `render.background` / `guisectl set background`: "keep", "#rrggbb"
/// or the path of an image (decoded now: an unreadable file is an error naming it).
Result<Background> parse_background(std::string_view spec);

/// \brief The background \p avatar's package asks for (avatar.json "background").
Background avatar_background(const avatar::Avatar& avatar);

/// \brief Replaces the background of the framed avatar \p framed (BGR, in place) by
/// \p background. The foreground is \p alpha where given (CV_8UC1, framed size: the
/// avatar image's own transparency), else the head: the hull of the face outline and the
/// mesh's head ring (forehead, ears, neck), feathered so no hard seam shows. Done once per
/// avatar (set_avatar), so it costs nothing per frame; the mesh's outer ring and border
/// are anchored, so the new background stays still while the head moves.
void replace_background(cv::Mat& framed, const cv::Mat& alpha, const Mesh& mesh,
                        const Background& background);

}  // namespace guise::render
