#include "track/aligner.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <fstream>
#include <system_error>
#include <vector>

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/serialize.h>

#include <opencv2/imgproc.hpp>

#include "core/similarity.hpp"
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

// dlib's 68-point model is an ensemble of regression trees (Kazemi & Sullivan 2014):
// 15 cascades of 500 depth-4 trees, each leaf a 136-float shape increment. dlib's own
// evaluation reads 4 MB of float leaves per fit and rounds the result to whole pixels.
// This is the same model evaluated from a compact copy: leaves as int16 with one scale per
// cascade (2 MB per fit, the model 33 MB instead of 95 MB: about half the time, and much
// less when other work has evicted it from cache), features sampled bilinearly, the
// result kept in sub-pixel floats. The model file itself is dlib's, read with dlib's
// deserialisers.
struct Aligner::Impl {
  struct Cascade {
    std::vector<std::uint16_t> anchor;  // per feature: the landmark it is placed from
    std::vector<float> dx, dy;          // per feature: offset in the mean shape's frame
    std::vector<std::uint16_t> idx1, idx2;  // per split node, tree after tree
    std::vector<float> thresh;
    std::vector<std::int16_t> leaves;   // per leaf, tree after tree: 136 increments
    float leaf_scale = 1.f;
    int trees = 0, splits = 0, leaves_per_tree = 0;
  };
  std::array<float, 2 * kNumPoints> mean{};  // box-normalised: [0,1] spans the box
  std::vector<Cascade> cascades;

  // Runs the cascades on \p img for the box (left, top, right, bottom), dlib's convention:
  // normalised (0,0) is (left, top), (1,1) is (right, bottom).
  Shape2D predict(const cv::Mat& img, float left, float top, float right, float bottom) const;
};

namespace {

// Largest |leaf increment| in a forest sets its int16 step; the rounding error (below
// 1e-5 of the box side per tree) is far under a pixel even summed over 500 trees.
constexpr float kInt16Max = 32767.f;

Result<std::unique_ptr<Aligner::Impl>> read_ert(std::istream& in, const std::string& path) {
  int version = 0;
  dlib::matrix<float, 0, 1> initial;
  std::vector<std::vector<dlib::impl::regression_tree>> forests;
  std::vector<std::vector<unsigned long>> anchors;
  std::vector<std::vector<dlib::vector<float, 2>>> deltas;
  dlib::deserialize(version, in);
  dlib::deserialize(initial, in);
  dlib::deserialize(forests, in);
  dlib::deserialize(anchors, in);
  dlib::deserialize(deltas, in);
  auto corrupt = [&](const std::string& what) {
    return make_error(Errc::kCorrupt, "face landmark model " + path + " " + what +
                                          ": reinstall it with `apt-get install --reinstall "
                                          "libdlib-data`");
  };
  if (version != 1) return corrupt("has format version " + std::to_string(version) + ", expected 1");
  if (initial.size() != 2 * kNumPoints) {
    return corrupt("has " + std::to_string(initial.size() / 2) + " points, expected 68 (iBUG layout)");
  }
  if (forests.empty() || anchors.size() != forests.size() || deltas.size() != forests.size()) {
    return corrupt("has inconsistent cascades");
  }
  auto impl = std::make_unique<Aligner::Impl>();
  for (int i = 0; i < 2 * kNumPoints; ++i) impl->mean[i] = initial(i);
  for (std::size_t k = 0; k < forests.size(); ++k) {
    Aligner::Impl::Cascade c;
    const auto& forest = forests[k];
    if (forest.empty() || anchors[k].size() != deltas[k].size() || deltas[k].size() > 65535) {
      return corrupt("has a malformed cascade");
    }
    for (std::size_t i = 0; i < anchors[k].size(); ++i) {
      if (anchors[k][i] >= static_cast<unsigned long>(kNumPoints)) return corrupt("has a bad anchor");
      c.anchor.push_back(static_cast<std::uint16_t>(anchors[k][i]));
      c.dx.push_back(deltas[k][i].x());
      c.dy.push_back(deltas[k][i].y());
    }
    c.trees = static_cast<int>(forest.size());
    c.splits = static_cast<int>(forest[0].splits.size());
    c.leaves_per_tree = static_cast<int>(forest[0].leaf_values.size());
    float largest = 0.f;
    for (const auto& tree : forest) {
      if (static_cast<int>(tree.splits.size()) != c.splits ||
          static_cast<int>(tree.leaf_values.size()) != c.splits + 1) {
        return corrupt("has trees of different depths");
      }
      for (const auto& leaf : tree.leaf_values) {
        if (leaf.size() != 2 * kNumPoints) return corrupt("has a leaf of the wrong size");
        for (float v : leaf) largest = std::max(largest, std::abs(v));
      }
    }
    c.leaf_scale = largest > 0.f ? largest / kInt16Max : 1.f;
    for (const auto& tree : forest) {
      for (const auto& split : tree.splits) {
        if (split.idx1 >= c.anchor.size() || split.idx2 >= c.anchor.size()) {
          return corrupt("has a split on a missing feature");
        }
        c.idx1.push_back(static_cast<std::uint16_t>(split.idx1));
        c.idx2.push_back(static_cast<std::uint16_t>(split.idx2));
        c.thresh.push_back(split.thresh);
      }
      for (const auto& leaf : tree.leaf_values) {
        for (float v : leaf) c.leaves.push_back(static_cast<std::int16_t>(std::lround(v / c.leaf_scale)));
      }
    }
    impl->cascades.push_back(std::move(c));
  }
  return impl;
}

inline float sample_bilinear(const cv::Mat& img, float x, float y) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
  // Outside the image a feature reads 0, as in dlib's training.
  if (ix < 0 || iy < 0 || ix + 1 >= img.cols || iy + 1 >= img.rows) return 0.f;
  const float wx = x - fx, wy = y - fy;
  const unsigned char* p = img.ptr<unsigned char>(iy) + ix;
  const unsigned char* q = p + img.step[0];
  return (1.f - wy) * ((1.f - wx) * p[0] + wx * p[1]) + wy * ((1.f - wx) * q[0] + wx * q[1]);
}

}  // namespace

Shape2D Aligner::Impl::predict(const cv::Mat& img, float left, float top, float right,
                               float bottom) const {
  std::array<float, 2 * kNumPoints> s = mean;
  const float sx = right - left, sy = bottom - top;
  thread_local std::vector<float> feature;
  std::array<std::int32_t, 2 * kNumPoints> sum{};
  for (const Cascade& c : cascades) {
    // Least-squares similarity from the mean shape to the current one, of which the scale
    // and rotation are used: the features move with the face.
    const Similarity2<float> fit = fit_similarity<float>(
        kNumPoints, [&](std::size_t i, int k) { return mean[2 * i + k]; },
        [&](std::size_t i, int k) { return s[2 * i + k]; });
    const float a = fit.a, b = fit.b;
    const std::size_t nf = c.anchor.size();
    feature.resize(nf);
    for (std::size_t i = 0; i < nf; ++i) {
      const int k = c.anchor[i];
      const float qx = a * c.dx[i] - b * c.dy[i] + s[2 * k];
      const float qy = b * c.dx[i] + a * c.dy[i] + s[2 * k + 1];
      feature[i] = sample_bilinear(img, left + qx * sx, top + qy * sy);
    }
    sum.fill(0);
    const std::size_t leaf_size = 2 * kNumPoints;
    for (int t = 0; t < c.trees; ++t) {
      const std::size_t base = static_cast<std::size_t>(t) * c.splits;
      int n = 0;
      while (n < c.splits) {
        const std::size_t j = base + n;
        n = feature[c.idx1[j]] - feature[c.idx2[j]] > c.thresh[j] ? 2 * n + 1 : 2 * n + 2;
      }
      const std::int16_t* leaf =
          &c.leaves[(static_cast<std::size_t>(t) * c.leaves_per_tree + (n - c.splits)) * leaf_size];
      for (std::size_t j = 0; j < leaf_size; ++j) sum[j] += leaf[j];
    }
    for (std::size_t j = 0; j < leaf_size; ++j) s[j] += static_cast<float>(sum[j]) * c.leaf_scale;
  }
  Shape2D out;
  for (int i = 0; i < kNumPoints; ++i) {
    out(i, 0) = left + s[2 * i] * sx;
    out(i, 1) = top + s[2 * i + 1] * sy;
  }
  return out;
}

Aligner::Aligner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Aligner::~Aligner() = default;

Result<std::shared_ptr<const Aligner>> Aligner::load(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return make_error(Errc::kNotFound,
                      "face landmark model " + path.string() +
                          " not found: install it with `apt-get install libdlib-data`");
  }
  std::ifstream in(path, std::ios::binary);
  try {
    auto impl = read_ert(in, path.string());
    if (!impl) return impl.error();
    return std::shared_ptr<const Aligner>(new Aligner(std::move(impl.value())));
  } catch (const std::exception& e) {
    return make_error(Errc::kCorrupt, "face landmark model " + path.string() +
                                          " cannot be read (" + e.what() +
                                          "): reinstall it with `apt-get install --reinstall "
                                          "libdlib-data`");
  }
}

namespace {
// Of the box side, on each side of the canonical crop: the model's features all lie within
// its mean shape's extent, so this leaves room for rotated and offset faces.
constexpr float kCropMargin = 0.3f;
}  // namespace

Shape2D Aligner::fit(const cv::Mat& gray, const cv::Rect2f& box, bool mirror_average) const {
  Shape2D s = Shape2D::Zero();
  if (gray.empty() || gray.type() != CV_8UC1 || !(box.width > 1.f) || !(box.height > 1.f)) return s;
  // Per-thread buffers: fit() stays const and reentrant and allocates once per thread.
  thread_local cv::Mat crop, flipped;
  const float k = kCanonicalSide / box.width;
  const int n = static_cast<int>(std::lround(kCanonicalSide * (1.f + 2.f * kCropMargin)));
  const float ox = box.x - kCropMargin * box.width;  // crop origin, image pixels
  const float oy = box.y - kCropMargin * box.height;
  const cv::Matx23f m(k, 0.f, -ox * k, 0.f, k, -oy * k);
  cv::warpAffine(gray, crop, m, cv::Size(n, n), k < 1.f ? cv::INTER_AREA : cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  // The box in the crop, with dlib's inclusive right/bottom edges.
  const float left = kCropMargin * kCanonicalSide;
  const float right = left + kCanonicalSide - 1.f;
  const float bottom = left + box.height * k - 1.f;
  Shape2D c = impl_->predict(crop, left, left, right, bottom);
  if (mirror_average) {
    cv::flip(crop, flipped, 1);
    const float w = static_cast<float>(n - 1);
    const Shape2D cm = mirror_shape(impl_->predict(flipped, w - right, left, w - left, bottom), n);
    c = 0.5f * (c + cm);
  }
  // Back to image pixels (warpAffine maps pixel centres: x_img = x_crop / k + ox).
  s.col(0) = c.col(0).array() / k + ox;
  s.col(1) = c.col(1).array() / k + oy;
  return s;
}

}  // namespace guise::track
