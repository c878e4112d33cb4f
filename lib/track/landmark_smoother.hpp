#pragma once

#include <array>

#include "core/result.hpp"
#include "track/face_state.hpp"
#include "track/one_euro.hpp"

namespace guise::track {

/// \brief Options of the landmark smoothing (config tracking.smoothing, smoothing_beta).
struct LandmarkSmoothingOptions {
  /// The whole face: one shared cutoff, driven by the RMS speed of all 68 points, so the
  /// face is smoothed as a whole and never deforms from points filtered at different rates.
  OneEuroOptions face{1.0f, 24.0f, 1.0f};
  /// The eyelids (37 38 40 41 43 44 46 47) and the lips (48-67) are filtered again, each
  /// group on its own speed with this speed cutoff: a blink or a quick word raises their
  /// cutoff, which the whole face's RMS speed barely notices (8 of 136 coordinates move
  /// in a blink). Their min cutoff and beta are face's. 0: no groups.
  float expression_d_cutoff_hz = 8.0f;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief One-Euro smoothing of the 68 landmarks: the whole face at one rate, then the
/// expressive groups (lids, lips) at their own. Pure state, allocation-free. Not
/// thread-safe.
class LandmarkSmoother {
 public:
  static constexpr std::array<int, 8> kLidPoints = {37, 38, 40, 41, 43, 44, 46, 47};
  static constexpr std::array<int, 20> kLipPoints = {48, 49, 50, 51, 52, 53, 54, 55, 56, 57,
                                                     58, 59, 60, 61, 62, 63, 64, 65, 66, 67};

  explicit LandmarkSmoother(LandmarkSmoothingOptions o = {});
  /// \brief New parameters from the next sample on; the state is kept (no jump).
  void set_options(const LandmarkSmoothingOptions& o);
  const LandmarkSmoothingOptions& options() const { return o_; }
  void reset();
  /// \brief Smooths \p raw seen \p dt_s after the previous sample; \p eye_distance makes
  /// beta scale-free (speed in eye distances per second).
  Shape2D filter(const Shape2D& raw, float dt_s, float eye_distance);

 private:
  OneEuroOptions group_options() const;
  LandmarkSmoothingOptions o_;
  OneEuro<2 * kNumPoints> face_;
  OneEuro<2 * static_cast<int>(kLidPoints.size())> lids_;
  OneEuro<2 * static_cast<int>(kLipPoints.size())> lips_;
};

}  // namespace guise::track
