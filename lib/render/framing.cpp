#include "render/framing.hpp"

#include <algorithm>

namespace guise::render {

namespace {
constexpr double kPortraitFaceHeight = 1.0 / 3.0;  // of the output height
constexpr double kPortraitFaceCentreY = 0.45;       // of the output height
// A small photo is never enlarged more than this: past it, its pixels become smooth ramps
// that read as smeared; it shows smaller, on the backdrop.
constexpr double kMaxEnlargement = 3.0;
}  // namespace

cv::Mat framing_transform(const avatar::Avatar& avatar, cv::Size output, Framing framing) {
  const double iw = avatar.image.cols, ih = avatar.image.rows;
  const double ow = output.width, oh = output.height;
  cv::Mat m = cv::Mat::zeros(2, 3, CV_64F);
  switch (framing) {
    case Framing::kKeep:
      m.at<double>(0, 0) = ow / iw;
      m.at<double>(1, 1) = oh / ih;
      break;
    case Framing::kLetterbox: {
      const double s = std::min({ow / iw, oh / ih, kMaxEnlargement});
      m.at<double>(0, 0) = m.at<double>(1, 1) = s;
      m.at<double>(0, 2) = (ow - s * iw) / 2;
      m.at<double>(1, 2) = (oh - s * ih) / 2;
      break;
    }
    case Framing::kPortrait: {
      const auto& p = avatar.landmarks;
      const double top = p.col(1).minCoeff(), bottom = p.col(1).maxCoeff();
      const double left = p.col(0).minCoeff(), right = p.col(0).maxCoeff();
      const double face_h = std::max(1.0, bottom - top);
      const double s = std::min(kPortraitFaceHeight * oh / face_h, kMaxEnlargement);
      m.at<double>(0, 0) = m.at<double>(1, 1) = s;
      m.at<double>(0, 2) = ow / 2 - s * (left + right) / 2;
      m.at<double>(1, 2) = kPortraitFaceCentreY * oh - s * (top + bottom) / 2;
      break;
    }
  }
  return m;
}

}  // namespace guise::render
