#include "track/face_choice.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"

namespace guise::track {

namespace {

constexpr int kSharpnessPx = 64;
constexpr float kSharpnessHalf = 0.1f;  // ratio scoring 0.5
constexpr int kSearchPx = 4;            // appearance: +-4 template pixels of box offset

// \p r resampled to \p side x \p side; the part outside the image replicates the border.
void cut_square(const cv::Mat& gray, const cv::Rect& r, int side, cv::Mat& dst) {
  const cv::Rect in = r & cv::Rect(0, 0, gray.cols, gray.rows);
  if (in.empty()) {
    dst = cv::Mat(side, side, CV_8UC1, cv::Scalar(128));
    return;
  }
  cv::Mat padded;
  cv::copyMakeBorder(gray(in), padded, in.y - r.y, r.br().y - in.br().y, in.x - r.x,
                     r.br().x - in.br().x, cv::BORDER_REPLICATE);
  cv::resize(padded, dst, cv::Size(side, side), 0, 0,
             padded.cols > side ? cv::INTER_AREA : cv::INTER_LINEAR);
}

float appearance_ncc(const cv::Mat& gray, const cv::Rect& box, const cv::Mat& templ) {
  const int t = templ.cols;
  if (t < 8 || templ.rows != t || box.width <= 0) return 0.f;
  const int pad = static_cast<int>(std::lround(static_cast<double>(kSearchPx) * box.width / t));
  const cv::Rect wide(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad);
  cv::Mat region, result;
  cut_square(gray, wide, t + 2 * kSearchPx, region);
  cv::matchTemplate(region, templ, result, cv::TM_CCOEFF_NORMED);
  double best = 0.0;
  cv::minMaxLoc(result, nullptr, &best);
  return std::isfinite(best) ? static_cast<float>(best) : 0.f;
}

}  // namespace

float sharpness_ratio(const cv::Mat& gray, const cv::Rect& box) {
  cv::Mat patch, lap;
  cut_square(gray, box, kSharpnessPx, patch);
  cv::Laplacian(patch, lap, CV_32F);
  cv::Scalar m, sd, lm, lsd;
  cv::meanStdDev(patch, m, sd);
  cv::meanStdDev(lap, lm, lsd);
  return static_cast<float>(lsd[0] * lsd[0] / (sd[0] * sd[0] + 1.0));
}

std::vector<FaceCandidate> score_faces(const cv::Mat& gray, std::span<const cv::Rect> boxes,
                                       const LostFace* lost, const FaceChoiceOptions& o) {
  std::vector<FaceCandidate> out;
  if (gray.empty() || gray.type() != CV_8UC1) return out;
  const cv::Rect frame(0, 0, gray.cols, gray.rows);
  const float frame_area = static_cast<float>(frame.area());
  const cv::Point2f centre(gray.cols / 2.f, gray.rows / 2.f);
  const float half_diag = std::hypot(centre.x, centre.y);
  for (const cv::Rect& b : boxes) {
    const cv::Rect in = b & frame;
    if (in.empty()) continue;
    FaceCandidate c;
    c.box = b;
    c.area = std::log2(static_cast<float>(in.area()) / frame_area);
    const float r = sharpness_ratio(gray, b);
    c.sharpness = r / (r + kSharpnessHalf);
    const cv::Point2f bc(b.x + b.width / 2.f, b.y + b.height / 2.f);
    c.centrality = 1.f - std::min(1.f, std::hypot(bc.x - centre.x, bc.y - centre.y) / half_diag);
    c.score = c.area + o.sharpness_weight * c.sharpness + o.centrality_weight * c.centrality;
    if (lost != nullptr && lost->box.width > 0.f) {
      const cv::Rect2f& l = lost->box;
      const cv::Point2f lc(l.x + l.width / 2.f, l.y + l.height / 2.f);
      const float d = std::hypot(bc.x - lc.x, bc.y - lc.y) / l.width;  // in box sides
      c.position = std::exp(-0.5f * d * d);
      const float ratio = static_cast<float>(b.area()) / l.area();
      const float lr = std::log2(std::max(ratio, 1e-6f));
      c.size = std::exp(-0.5f * lr * lr);
      if (!lost->appearance.empty()) c.appearance = appearance_ncc(gray, b, lost->appearance);
      c.score += o.position_weight * c.position + o.size_weight * c.size +
                 o.appearance_weight * std::max(0.f, c.appearance);
      // The user, if this is the user: near where the face was (within a box side) or
      // at least half as large. Not by appearance alone: at 48x48 two people's faces
      // can correlate as well as one person's two frames.
      c.plausible = d < 1.f || ratio >= 0.5f;
    }
    out.push_back(c);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const FaceCandidate& a, const FaceCandidate& b) { return a.score > b.score; });
  return out;
}

Result<void> FaceChoiceOptions::validate() const {
  return OptionCheck("face choice options")
      .in_range("sharpness_weight", sharpness_weight, 0, 100)
      .in_range("centrality_weight", centrality_weight, 0, 100)
      .in_range("position_weight", position_weight, 0, 100)
      .in_range("size_weight", size_weight, 0, 100)
      .in_range("appearance_weight", appearance_weight, 0, 100)
      .in_range("hold_s", hold_s, 0, 60)
      .at_least("switch_area_ratio", switch_area_ratio, 1)
      .in_range("switch_checks", switch_checks, 1, 1000)
      .above_up_to("switch_interval_s", switch_interval_s, 0, 60)
      .result();
}

}  // namespace guise::track
