#pragma once

#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"
#include "render/mesh.hpp"

namespace guise::render {

/// \brief What shows behind the avatar's head: its own image (keep), its own background
/// blurred (blur), a colour or an image; or whatever the avatar asks for (auto).
struct Background {
  avatar::BackgroundMode mode = avatar::BackgroundMode::kKeep;
  /// "auto": the avatar's own choice (avatar.json "background"; photos blur, built-ins keep)
  bool from_avatar = true;
  cv::Scalar colour{0, 0, 0};  ///< BGR, for kColour
  cv::Mat image;               ///< BGR 8 bit, for kImage
  std::string spec = "auto";   ///< as written: "auto", "keep", "blur", "#rrggbb" or a path
};

/// \brief Parses config `render.background` / `guisectl set background`: "auto", "keep",
/// "blur", "#rrggbb" or the path of an image (decoded now: an unreadable file is an error
/// naming it).
Result<Background> parse_background(std::string_view spec);

/// \brief The background \p avatar's package asks for (avatar.json "background").
Background avatar_background(const avatar::Avatar& avatar);

/// \brief \p image (BGR 8 bit) bicubically warped into a \p size frame by \p m, a scale and
/// translation (no rotation or shear), edge pixels replicated: what cv::warpAffine with
/// INTER_CUBIC and BORDER_REPLICATE gives (within a grey level), done as two 1D passes
/// (8 taps a pixel, not 16). An avatar switch's largest step.
void warp_cubic_scale(const cv::Mat& image, const cv::Matx23d& m, cv::Size size, cv::Mat& out);

/// \brief The framed avatar on its backdrop, once per avatar (set_avatar), so it costs
/// nothing per frame.
///
/// \p image (BGR 8 bit) is mapped into an \p output frame by \p to_output (2x3 CV_64F,
/// scale and translation: framing_transform()). Edge pixels are never stretched: where
/// the image does not cover the frame lies a backdrop, the image's own background (the
/// person filled in from around it) mirrored outwards, blurred and darkened (the more the
/// farther from the image), and the
/// image's edge is feathered into it. \p matte (CV_8UC1 of \p image's size, 255 the
/// person; may be empty) separates the person from the photo's background for the blur,
/// colour and image modes; without one, the head (hull of the face outline and the mesh's
/// head ring, feathered) stands for it. The mesh's outer ring and border are anchored,
/// so the backdrop stays still while the head moves.
cv::Mat compose_framed(const cv::Mat& image, const cv::Mat& matte, const cv::Mat& to_output,
                       cv::Size output, const Mesh& mesh, const Background& background);

/// \brief Whether \p image (BGR 8 bit) is a drawing on a flat ground: every border pixel
/// within 2 levels of one colour. Such an image extends as that colour (its border is
/// replicated: no smear), and keeps its drawn, hard-edged mouth.
bool is_drawing(const cv::Mat& image);

/// \brief Whether \p image_size mapped by \p to_output covers every pixel of \p output.
bool covers_output(cv::Size image_size, const cv::Mat& to_output, cv::Size output);

}  // namespace guise::render
