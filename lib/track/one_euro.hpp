#pragma once

#include <cmath>
#include <numbers>

#include <Eigen/Core>

#include "core/option_check.hpp"
#include "core/result.hpp"

namespace guise::track {

/// \brief One-Euro filter parameters (Casiez et al. 2012): the cutoff rises with speed,
/// so slow jitter is smoothed hard and fast motion passes with little lag.
struct OneEuroOptions {
  float min_cutoff_hz = 1.0f;  ///< cutoff at rest
  float beta = 8.0f;           ///< cutoff gain per unit of speed (units/s, see speed_scale)
  float d_cutoff_hz = 1.0f;    ///< cutoff of the speed estimate
  /// \brief What is wrong with these options (the first problem found), or nothing.
  /// Beyond 1000 Hz the filter no longer smooths anything at camera rates.
  Result<void> validate(std::string_view what = "smoothing options") const {
    return OptionCheck(what)
        .above_up_to("min_cutoff_hz", min_cutoff_hz, 0, 1000)
        .in_range("beta", beta, 0, 1000)
        .above_up_to("d_cutoff_hz", d_cutoff_hz, 0, 1000)
        .result();
  }
};

/// \brief One-Euro filter over a fixed-size vector with one shared cutoff, driven by the
/// RMS speed of all components: a shape is smoothed as a whole, so it never deforms from
/// components filtered at different rates. Pure state, no allocation.
template <int N>
class OneEuro {
 public:
  using Vec = Eigen::Matrix<float, N, 1>;
  explicit OneEuro(OneEuroOptions o = {}) : o_(o) {}

  void reset() { primed_ = false; }
  /// \brief New parameters from the next sample on; the state is kept (no jump).
  void set_options(const OneEuroOptions& o) { o_ = o; }
  const OneEuroOptions& options() const { return o_; }

  /// \brief Filters \p x observed \p dt_s seconds after the previous sample;
  /// \p speed_scale divides the speed (e.g. the eye distance, to make beta scale-free).
  const Vec& filter(const Vec& x, float dt_s, float speed_scale = 1.f) {
    if (!primed_ || !(dt_s > 0.f)) {
      x_ = x;
      dx_.setZero();
      primed_ = true;
      return x_;
    }
    const Vec dx = (x - x_) / dt_s;
    dx_ += alpha(o_.d_cutoff_hz, dt_s) * (dx - dx_);
    const float speed = std::sqrt(dx_.squaredNorm() / static_cast<float>(N)) /
                        std::max(speed_scale, 1e-6f);
    const float cutoff = o_.min_cutoff_hz + o_.beta * speed;
    x_ += alpha(cutoff, dt_s) * (x - x_);
    return x_;
  }
  const Vec& value() const { return x_; }

 private:
  static float alpha(float cutoff_hz, float dt_s) {
    const float tau = 1.f / (2.f * std::numbers::pi_v<float> * cutoff_hz);
    return 1.f / (1.f + tau / dt_s);
  }
  OneEuroOptions o_;
  bool primed_ = false;
  Vec x_ = Vec::Zero();
  Vec dx_ = Vec::Zero();
};

}  // namespace guise::track
