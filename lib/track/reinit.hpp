#pragma once

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "core/result.hpp"

namespace guise::track {

/// \brief Options of the NCC re-initialisation (§IV-B).
struct ReinitOptions {
  int template_px = 48;          ///< side of the face template at the fine level
  float min_radius = 0.35f;      ///< search radius floor, fraction of the face box side
  float motion_gain = 2.0f;      ///< radius grows by this times the recent per-frame motion
  float max_radius = 1.2f;       ///< search radius ceiling, fraction of the face box side
  int fine_radius_px = 3;        ///< refinement window at the fine level, template pixels
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Where the face moved: the translation that best matches the last face
/// appearance (TM_CCOEFF_NORMED), searched coarse (half resolution) to fine.
struct ReinitResult {
  bool found = false;
  cv::Point2f shift{0.f, 0.f};  ///< pixels of the new frame
  float score = 0.f;            ///< NCC peak in [-1, 1]
};

/// \brief Fast re-initialisation of the face location by normalised cross-correlation.
///
/// The template is re-cut from each confident fit (update()), so there is no drift: the
/// fit, not the correlation, decides where the face is. Buffers are reused across frames.
/// Not thread-safe.
class Reinitializer {
 public:
  explicit Reinitializer(ReinitOptions options = {}) : options_(options) {}

  /// \brief Cuts the template from \p gray at \p box (the fitted face box).
  void update(const cv::Mat& gray, const cv::Rect2f& box);
  /// \brief Searches \p gray around the template's box; \p motion_px is the recent
  /// per-frame motion that sizes the window.
  ReinitResult search(const cv::Mat& gray, float motion_px);

  bool has_template() const { return !fine_.empty(); }
  void reset() { fine_.release(); coarse_.release(); }
  const cv::Rect2f& box() const { return box_; }
  /// \brief The fine-level template (template_px square; empty without one).
  const cv::Mat& appearance() const { return fine_; }

 private:
  ReinitOptions options_;
  cv::Rect2f box_;
  float scale_ = 1.f;  // fine-level template pixels per image pixel
  cv::Mat fine_, coarse_;
  cv::Mat region_, region_coarse_, result_, patch_;
};

}  // namespace guise::track
