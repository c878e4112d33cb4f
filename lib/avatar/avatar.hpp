#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "core/landmarks.hpp"
#include "core/result.hpp"

namespace guise::avatar {

/// \brief 68 landmarks in iBUG order, pixel coordinates of the avatar image: the tracker's
/// type (core/landmarks.hpp), named for its role here.
using Landmarks = Shape2D;

/// \brief An eye's pupil: centre (pixels) and iris radius.
struct Pupil {
  cv::Point2f centre;
  float radius = 0;
};

/// \brief The avatar's landmarks for a named expression ("joy", "surprise", ...): real
/// pairs for the semantic term of the transfer (eq. 9) when the user records the same one.
struct Keyframe {
  std::string name;
  Landmarks landmarks;
};

/// \brief What the renderer shows around the face.
enum class BackgroundMode {
  kKeep,    ///< the avatar image's own background, deformed smoothly with the face
  kBlur,    ///< the image's own background, blurred and darkened behind the person (photos)
  kColour,  ///< a flat colour
  kImage,   ///< another image (\c background_image)
};

/// \brief One still avatar: an image and what is known about its face.
struct Avatar {
  std::string name;
  cv::Mat image;         ///< BGR, 8 bit
  Landmarks landmarks;   ///< iBUG-68
  std::array<Pupil, 2> pupils;  ///< [0] the avatar's right eye (points 36-41), [1] left (42-47)
  bool has_pupils = false;
  std::vector<cv::Point2f> mouth_interior;  ///< optional polygon; empty = inner lips 60-67
  std::vector<Keyframe> keyframes;          ///< optional expression keyframes
  /// Foreground matte, CV_8UC1 of the image's size (255 the person: head, hair, ears, neck,
  /// shoulders; 0 the photo's background), or empty when unknown. Computed once at import
  /// for photos; the renderer composites every background mode with it.
  cv::Mat matte;
  BackgroundMode background = BackgroundMode::kKeep;
  cv::Scalar background_colour{0, 0, 0};    ///< BGR, for kColour
  cv::Mat background_image;                 ///< BGR, for kImage
  std::string author;                       ///< from the package ("" for built-ins)
  std::string licence;
};

/// \brief Names of the avatars built into guise ("mask", "cartoon", "robot").
const std::vector<std::string>& builtin_avatar_names();

/// \brief Draws a built-in avatar of \p size x \p size pixels. Its landmarks and pupils
/// are exact by construction: the drawing is made from them. Deterministic.
Result<Avatar> make_builtin_avatar(std::string_view name, int size = 512);

/// \brief The 68-point face layout the built-in avatars are drawn from, in face units:
/// origin between the eyes, x to the image right, y down, half the face width = 1.
const Landmarks& canonical_layout();

}  // namespace guise::avatar
