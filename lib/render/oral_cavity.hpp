#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string_view>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"
#include "core/render_modes.hpp"
#include "core/result.hpp"

namespace guise::render {

/// \brief What fills the avatar's open mouth (config `render.mouth`).
using guise::MouthMode;  // core/render_modes.hpp: the enum and its names
using guise::parse_mouth_mode;

/// \brief When the user's oral cavity may be shown.
struct OralCavityOptions {
  float min_confidence = 0.7f;  ///< below this tracker confidence nothing is copied
  float min_area_px = 4.0f;     ///< inner-lip polygons smaller than this (px^2) count as closed
  /// The interior fades in over this fraction of the inner mouth's width from the lip line
  /// (at least 1.5 px), so the lips seem to close over it; 0: a hard edge (the renderer
  /// uses 0 for drawings, whose style it is, and this for photos).
  float feather = 0.08f;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Scratch images of the mouth compositing; grow-only, so steady state allocates
/// nothing. Owned by the caller (one per renderer).
struct MouthScratch {
  cv::Mat ids, map_xy, map_a, mask, warped;
  void reserve(cv::Size size);
};

/// \brief THE one function that reads camera pixels into a rendered frame (the privacy
/// invariant, docs/architecture.md). Warps the user's inner mouth (inner lips 60-67 of
/// \p user_points, camera coordinates) into the avatar's inner mouth (\p avatar_target,
/// output coordinates) of \p out, piecewise affine over a fixed triangulation of the
/// inner lips.
///
/// The mouth belongs to the avatar: each pixel keeps the user's brightness (teeth, tongue,
/// the dark of the throat) but takes its colour from \p tone (BGR, the avatar's interior
/// colour), so a grey avatar gets a grey mouth; the edge fades in under the lips.
///
/// Reads and writes nothing unless \p confidence >= options.min_confidence (NaN never
/// passes) and both mouths are open; camera pixels outside the user's inner-lip polygon
/// contribute only through bilinear interpolation at its edge.
/// \return true if it composited, false if it left \p out untouched; an error for frames
/// that are empty or not BGR.
Result<bool> composite_oral_cavity(RenderedFrame& out, const CameraFrame& camera,
                                   const avatar::Landmarks& user_points,
                                   const avatar::Landmarks& avatar_target, float confidence,
                                   const cv::Scalar& tone, const OralCavityOptions& options,
                                   MouthScratch& scratch);

/// \brief Paints a synthetic interior inside the inner lips of \p target: \p colour,
/// darkening towards the middle as \p mouth_openness (0 closed .. 1 wide open) grows, its
/// edge fading in under the lips. No camera pixel is involved. \p out is BGR.
void paint_synthetic_mouth(cv::Mat& out, const avatar::Landmarks& target, const cv::Scalar& colour,
                           float mouth_openness, float feather, MouthScratch& scratch);

/// \brief Puts the avatar's own teeth back into the open mouth of \p target: for an
/// avatar whose picture shows its mouth's inside (a smile with its teeth), the upper part
/// of that inside (\p avatar_points' inner lips 60-67 in \p avatar_image, the framed
/// avatar) goes with the upper lip and the lower part with the lower lip, each at its own
/// height, so the teeth part as the mouth opens and what is between them (the synthetic or
/// the user's interior, painted before) shows. A mouth opened less than the avatar's own
/// squeezes the whole inside between the lips; at the avatar's own shape the inside comes
/// back pixel for pixel. Columns are taken along the mouth's axis (60 to 64), so a rolled
/// head keeps them. No camera pixel is involved. \p out and \p avatar_image are BGR.
void paint_own_teeth(cv::Mat& out, const cv::Mat& avatar_image,
                     const avatar::Landmarks& avatar_points, const avatar::Landmarks& target,
                     MouthScratch& scratch);

/// \brief A face's mouth opening for RenderInput::mouth_openness: the inner-lip gap
/// (62-66) over half the inner mouth width (60-64), clamped to 0..1. 0 for NaN input.
float mouth_openness_of(const avatar::Landmarks& points);

/// \brief Twice the area of the inner-lip polygon (60-67) of \p points.
float inner_mouth_area(const avatar::Landmarks& points);

}  // namespace guise::render
