#include "track/landmark_smoother.hpp"

#include "core/option_check.hpp"

namespace guise::track {
namespace {

// Filters the points \p idx of \p raw with \p filter (its own speed, so its own cutoff)
// and writes them into \p out.
template <int N, std::size_t K>
void filter_group(OneEuro<N>& filter, const std::array<int, K>& idx, const Shape2D& raw, float dt,
                  float scale, Shape2D& out) {
  static_assert(N == 2 * static_cast<int>(K));
  Eigen::Matrix<float, N, 1> v;
  for (std::size_t k = 0; k < K; ++k) {
    v(2 * k) = raw(idx[k], 0);
    v(2 * k + 1) = raw(idx[k], 1);
  }
  const auto& f = filter.filter(v, dt, scale);
  for (std::size_t k = 0; k < K; ++k) {
    out(idx[k], 0) = f(2 * k);
    out(idx[k], 1) = f(2 * k + 1);
  }
}

}  // namespace

LandmarkSmoother::LandmarkSmoother(LandmarkSmoothingOptions o)
    : o_(o), face_(o.face), lids_(group_options()), lips_(group_options()) {}

OneEuroOptions LandmarkSmoother::group_options() const {
  OneEuroOptions g = o_.face;
  g.d_cutoff_hz = o_.expression_d_cutoff_hz;
  return g;
}

void LandmarkSmoother::set_options(const LandmarkSmoothingOptions& o) {
  const bool groups_were_on = o_.expression_d_cutoff_hz > 0.f;
  o_ = o;
  face_.set_options(o_.face);
  lids_.set_options(group_options());
  lips_.set_options(group_options());
  // Groups switched on start from the face filter's state, not from an old one.
  if (!groups_were_on) {
    lids_.reset();
    lips_.reset();
  }
}

void LandmarkSmoother::reset() {
  face_.reset();
  lids_.reset();
  lips_.reset();
}

Shape2D LandmarkSmoother::filter(const Shape2D& raw, float dt_s, float eye_distance) {
  Eigen::Map<const Eigen::Matrix<float, 2 * kNumPoints, 1>> v(raw.data());
  const auto& f = face_.filter(v, dt_s, eye_distance);
  Shape2D out = Eigen::Map<const Shape2D>(f.data());
  if (o_.expression_d_cutoff_hz > 0.f) {
    filter_group(lids_, kLidPoints, raw, dt_s, eye_distance, out);
    filter_group(lips_, kLipPoints, raw, dt_s, eye_distance, out);
  }
  return out;
}

Result<void> LandmarkSmoothingOptions::validate() const {
  return OptionCheck("landmark smoothing options")
      .nested(face.validate("landmark smoothing options (face)"))
      .in_range("expression_d_cutoff_hz", expression_d_cutoff_hz, 0, 1000)
      .result();
}

}  // namespace guise::track
