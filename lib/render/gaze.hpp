#pragma once

#include <array>
#include <opencv2/core.hpp>

#include "core/result.hpp"
#include "avatar/avatar.hpp"

namespace guise::render {

/// \brief A pupil position in the eye-corner frame of eye \p eye (0: points 36-41, 1:
/// 42-47): origin midway between the corners (36/39 or 42/45), x along the corner-to-corner
/// vector d (from point 36 to 39, or 42 to 45), y along d turned 90 degrees towards the
/// image bottom, both in units of |d|. (0, 0) looks straight ahead between the corners.
///
/// This is the relative pupil location of §VI-B: the tracker reports the user's (eq. 19)
/// in this frame, and the renderer maps it into the avatar with the corners' similarity.
cv::Point2f pupil_relative(const avatar::Landmarks& points, int eye, cv::Point2f pupil);
/// \brief The inverse of pupil_relative(): an image position from an eye-frame one.
cv::Point2f pupil_absolute(const avatar::Landmarks& points, int eye, cv::Point2f relative);

/// \brief Options of gaze synthesis.
struct GazeOptions {
  cv::Scalar iris_colour{40, 55, 85};  ///< BGR (dark brown), for avatars without pupils
  float iris_radius = 0.21f;           ///< x corner distance, for avatars without pupils
  float closed_shade = 0.55f;          ///< brightness of iris and sclera when the lids close
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief The avatar's eyes in the framed (output) frame: the iris sprites and the sclera
/// colour. Built once per avatar switch; per frame it paints the irises at the user's
/// relative pupil position, clipped to the target eyelids, shaded by eyelid opening.
class GazeSynth {
 public:
  /// \brief Extracts the iris sprites from \p framed (the framed avatar image, BGR) and
  /// removes the irises from it (sclera colour), so a warped texture shows empty eyes.
  /// \p pupils are in framed coordinates; \p has_pupils false draws synthetic irises.
  /// For a \p photo the iris is cut a pixel wider and a pixel inside the lids, and its
  /// sprite covers all that was cut with the photo's own pixels, so at rest the eye comes
  /// back as it was: a photo's soft iris edge otherwise shows a light ring of sclera fill
  /// round the iris and along the lids. A drawing's flat sclera hides that ring, and its
  /// eyes keep the tighter cut.
  void prepare(cv::Mat& framed, const avatar::Landmarks& framed_points,
               const std::array<avatar::Pupil, 2>& pupils, bool has_pupils,
               const GazeOptions& options, bool photo = false);
  /// \brief Paints both eyes into \p out (BGR). Allocation-free after prepare().
  void paint(cv::Mat& out, const avatar::Landmarks& target,
             const std::array<cv::Point2f, 2>& pupil_rel, const std::array<float, 2>& eye_openness);
  /// \brief The avatar's own relative pupil positions (a neutral gaze).
  const std::array<cv::Point2f, 2>& neutral_pupil_rel() const { return neutral_rel_; }

 private:
  struct Eye {
    cv::Mat sprite;         // CV_8UC4 BGRA, iris with anti-aliased alpha
    cv::Point2f centre;     // sprite pixel at the iris centre
    float corner_distance;  // |d| in the framed avatar
    float corner_angle;     // angle of d in the framed avatar
  };
  std::array<Eye, 2> eyes_;
  std::array<cv::Point2f, 2> neutral_rel_{};
  GazeOptions options_;
  cv::Mat mask_;  // frame-sized scratch, used through ROI headers
};

}  // namespace guise::render
