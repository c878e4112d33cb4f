#include "track/aligner.hpp"

#include <cmath>
#include <exception>
#include <system_error>

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/serialize.h>

#include <opencv2/imgproc.hpp>

#include "track/dlib_view.hpp"
#include "track/pts.hpp"

namespace guise::track {

BoxRelation default_box_relation() {
  // Measured by BoxRelation.MatchesRegistryData (tests/track/aligner_test.cpp).
  return BoxRelation{0.002f, -0.198f, 2.576f};
}

void shape_centre_radius(const Shape2D& s, Eigen::Vector2f& centre, float& radius) {
  centre = s.colwise().mean().transpose();
  radius = std::sqrt((s.rowwise() - centre.transpose()).rowwise().squaredNorm().mean());
}

cv::Rect2f box_from_shape(const Shape2D& s, const BoxRelation& rel) {
  Eigen::Vector2f c;
  float r = 0.f;
  shape_centre_radius(s, c, r);
  const float side = rel.side * r;
  const float cx = c.x() + rel.dx * r;
  const float cy = c.y() + rel.dy * r;
  return {cx - side / 2, cy - side / 2, side, side};
}

struct Aligner::Impl {
  dlib::shape_predictor predictor;
};

Aligner::Aligner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Aligner::~Aligner() = default;

Result<std::shared_ptr<const Aligner>> Aligner::load(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return make_error(Errc::kNotFound,
                      "face landmark model " + path.string() +
                          " not found: install it with `apt-get install libdlib-data`");
  }
  auto impl = std::make_unique<Impl>();
  try {
    dlib::deserialize(path.string()) >> impl->predictor;
  } catch (const std::exception& e) {
    return make_error(Errc::kCorrupt, "face landmark model " + path.string() +
                                          " cannot be read (" + e.what() +
                                          "): reinstall it with `apt-get install --reinstall "
                                          "libdlib-data`");
  }
  if (impl->predictor.num_parts() != kNumPoints) {
    return make_error(Errc::kCorrupt, "face landmark model " + path.string() + " has " +
                                          std::to_string(impl->predictor.num_parts()) +
                                          " points, expected 68 (iBUG layout)");
  }
  return std::shared_ptr<const Aligner>(new Aligner(std::move(impl)));
}

namespace {
constexpr float kCropMargin = 0.5f;  // of the box side, on each side of the canonical crop
}  // namespace

Shape2D Aligner::fit(const cv::Mat& gray, const cv::Rect2f& box, bool mirror_average) const {
  Shape2D s = Shape2D::Zero();
  if (gray.empty() || gray.type() != CV_8UC1 || !(box.width > 1.f)) return s;
  // Per-thread buffers: fit() stays const and reentrant and allocates once per thread.
  thread_local cv::Mat crop, flipped;
  const float k = kCanonicalSide / box.width;
  const float side = kCanonicalSide * (1.f + 2.f * kCropMargin);
  const int n = static_cast<int>(std::lround(side));
  const float ox = box.x - kCropMargin * box.width;  // crop origin, image pixels
  const float oy = box.y - kCropMargin * box.height;
  const cv::Matx23f m(k, 0.f, -ox * k, 0.f, k, -oy * k);
  cv::warpAffine(gray, crop, m, cv::Size(n, n), k < 1.f ? cv::INTER_AREA : cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  const long b0 = std::lround(kCropMargin * kCanonicalSide);
  const long b1 = b0 + static_cast<long>(kCanonicalSide) - 1;
  const dlib::rectangle r(b0, b0, b1, static_cast<long>(b0 + box.height * k) - 1);
  auto run = [&](const cv::Mat& img, bool mirrored) {
    const detail::GrayView view(img);
    const dlib::full_object_detection det =
        impl_->predictor(view, mirrored ? dlib::rectangle(n - 1 - r.right(), r.top(), n - 1 - r.left(), r.bottom()) : r);
    Shape2D c;
    for (int i = 0; i < kNumPoints; ++i) {
      c(i, 0) = static_cast<float>(det.part(i).x());
      c(i, 1) = static_cast<float>(det.part(i).y());
    }
    return c;
  };
  Shape2D c = run(crop, false);
  if (mirror_average) {
    cv::flip(crop, flipped, 1);
    const Shape2D cm = mirror_shape(run(flipped, true), n);
    c = 0.5f * (c + cm);
  }
  // Back to image pixels (warpAffine maps pixel centres: x_img = x_crop / k + ox).
  s.col(0) = c.col(0).array() / k + ox;
  s.col(1) = c.col(1).array() / k + oy;
  return s;
}

}  // namespace guise::track
