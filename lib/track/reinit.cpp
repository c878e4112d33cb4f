#include "track/reinit.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"

namespace guise::track {

namespace {

// Resamples the integer image region \p r (may extend past the border, which is
// replicated) to exactly \p size with area averaging, so the coarse level is not aliased.
void cut(const cv::Mat& gray, const cv::Rect& r, cv::Size size, cv::Mat& tmp, cv::Mat& dst) {
  const cv::Rect in = r & cv::Rect(0, 0, gray.cols, gray.rows);
  if (in.empty() || r.width <= 0 || r.height <= 0) {
    dst.create(size, CV_8UC1);
    dst.setTo(128);
    return;
  }
  const double sx = static_cast<double>(size.width) / r.width;
  const double sy = static_cast<double>(size.height) / r.height;
  const int l = std::clamp(static_cast<int>(std::lround((in.x - r.x) * sx)), 0, size.width - 1);
  const int t = std::clamp(static_cast<int>(std::lround((in.y - r.y) * sy)), 0, size.height - 1);
  const int w = std::clamp(static_cast<int>(std::lround(in.width * sx)), 1, size.width - l);
  const int h = std::clamp(static_cast<int>(std::lround(in.height * sy)), 1, size.height - t);
  cv::resize(gray(in), tmp, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  cv::copyMakeBorder(tmp, dst, t, size.height - t - h, l, size.width - l - w, cv::BORDER_REPLICATE);
}

cv::Rect round_rect(const cv::Rect2f& r) {
  return {static_cast<int>(std::lround(r.x)), static_cast<int>(std::lround(r.y)),
          std::max(1, static_cast<int>(std::lround(r.width))),
          std::max(1, static_cast<int>(std::lround(r.height)))};
}

}  // namespace

void Reinitializer::update(const cv::Mat& gray, const cv::Rect2f& box) {
  if (gray.empty() || box.width < 4.f) return;
  const cv::Rect r = round_rect(box);
  box_ = cv::Rect2f(r);
  scale_ = static_cast<float>(options_.template_px) / static_cast<float>(r.width);
  const int t = options_.template_px;
  cut(gray, r, cv::Size(t, t), patch_, fine_);
  cut(gray, r, cv::Size(t / 2, t / 2), patch_, coarse_);
}

ReinitResult Reinitializer::search(const cv::Mat& gray, float motion_px) {
  ReinitResult res;
  if (fine_.empty() || gray.empty()) return res;
  const float side = box_.width;
  const float radius = std::clamp(options_.min_radius * side + options_.motion_gain * motion_px,
                                  options_.min_radius * side, options_.max_radius * side);
  // Coarse: the whole window at half the template scale.
  const float cs = scale_ / 2.f;
  const int ir = static_cast<int>(std::lround(radius));
  const cv::Rect win(static_cast<int>(box_.x) - ir, static_cast<int>(box_.y) - ir,
                     static_cast<int>(side) + 2 * ir, static_cast<int>(side) + 2 * ir);
  const int cw = std::max(coarse_.cols + 1, static_cast<int>(std::lround(win.width * cs)));
  const float cs_eff = static_cast<float>(cw) / static_cast<float>(win.width);
  cut(gray, win, cv::Size(cw, cw), patch_, region_coarse_);
  cv::matchTemplate(region_coarse_, coarse_, result_, cv::TM_CCOEFF_NORMED);
  double best = 0;
  cv::Point loc;
  cv::minMaxLoc(result_, nullptr, &best, nullptr, &loc);
  const cv::Point2f coarse_shift(loc.x / cs_eff - static_cast<float>(ir),
                                 loc.y / cs_eff - static_cast<float>(ir));

  // Fine: a small window around the coarse answer at the template scale.
  const int fr = options_.fine_radius_px;
  const int fw = fine_.cols + 2 * fr;
  const cv::Rect fwin = round_rect(cv::Rect2f(box_.x + coarse_shift.x - fr / scale_,
                                              box_.y + coarse_shift.y - fr / scale_,
                                              fw / scale_, fw / scale_));
  const float fs = static_cast<float>(fw) / static_cast<float>(fwin.width);
  cut(gray, fwin, cv::Size(fw, fw), patch_, region_);
  cv::matchTemplate(region_, fine_, result_, cv::TM_CCOEFF_NORMED);
  cv::minMaxLoc(result_, nullptr, &best, nullptr, &loc);
  // Sub-pixel peak by a parabola through the neighbours.
  auto sub = [&](int x, int y, bool horiz) {
    const int n = horiz ? result_.cols : result_.rows;
    const int c = horiz ? x : y;
    if (c <= 0 || c >= n - 1) return 0.f;
    const float a = horiz ? result_.at<float>(y, x - 1) : result_.at<float>(y - 1, x);
    const float b = result_.at<float>(y, x);
    const float d = horiz ? result_.at<float>(y, x + 1) : result_.at<float>(y + 1, x);
    const float den = a - 2 * b + d;
    return std::abs(den) > 1e-6f ? std::clamp(0.5f * (a - d) / den, -0.5f, 0.5f) : 0.f;
  };
  const float fx = static_cast<float>(loc.x) + sub(loc.x, loc.y, true);
  const float fy = static_cast<float>(loc.y) + sub(loc.x, loc.y, false);
  res.found = true;
  res.shift = cv::Point2f(static_cast<float>(fwin.x) + fx / fs - box_.x,
                          static_cast<float>(fwin.y) + fy / fs - box_.y);
  res.score = static_cast<float>(best);
  return res;
}

Result<void> ReinitOptions::validate() const {
  return OptionCheck("re-initialisation options")
      .in_range("template_px", template_px, 8, 256)
      .above("min_radius", min_radius, 0)
      .at_least("motion_gain", motion_gain, 0)
      .in_range("max_radius", max_radius, min_radius, 10)
      .in_range("fine_radius_px", fine_radius_px, 0, 32)
      .result();
}

}  // namespace guise::track
