#include "models/failure_training.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include <dlib/svm.h>
#include <Eigen/Dense>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "track/pts.hpp"

namespace guise::track {

namespace {
constexpr float kNegativeNme = 0.15f;     // a converged fit this far off is a failure
constexpr float kPositiveNme = 0.04f;     // a perturbed fit this close is still aligned
constexpr int kPositivePerturb = 4;       // per image (and per mirror)
constexpr int kNegativePerturb = 12;
constexpr int kNegativePerAugmentation = 3;
constexpr int kOcclusionsPerImage = 2;
constexpr double kSvmC = 10.0;
constexpr float kHeldOutPositiveAccept = 0.98f;
constexpr float kDimFraction = 0.35f;     // of the augmented copies: dark and noisy

// Deterministic uniform in [0,1) from a 32-bit engine, independent of the standard
// library's distribution implementations.
struct Rng {
  std::uint32_t s;
  float uniform() {
    s ^= s << 13; s ^= s >> 17; s ^= s << 5;  // xorshift32
    return static_cast<float>(s >> 8) * (1.f / 16777216.f);
  }
  float range(float a, float b) { return a + (b - a) * uniform(); }
};
}  // namespace

FailureModel train_failure_detector(const std::vector<FailureTrainingImage>& images,
                                    const Shape2D& reference, const Aligner& aligner,
                                    Detector& detector, std::uint32_t seed,
                                    FailureTrainingReport* report) {
  using Sample = dlib::matrix<double, 0, 1>;
  std::vector<Sample> train;
  std::vector<double> labels;
  struct Held {
    FailureFeature f;
    bool positive;
    HeldOutKind kind;
  };
  std::vector<Held> held;
  FailureTrainingReport rep;
  Rng rng{seed ? seed : 1u};
  cv::theRNG().state = seed;
  cv::Mat scratch, flipped;
  FailureFeature f;

  HeldOutKind kind = HeldOutKind::kReal;  // of what add() is given now
  auto add = [&](const cv::Mat& g, const Shape2D& s, bool positive, bool is_held) {
    if (!failure_features(g, s, reference, f, scratch)) return;
    if (is_held) {
      held.push_back({f, positive, kind});
      if (positive) ++rep.held_pos_of[static_cast<int>(kind)];
      (positive ? rep.held_pos : rep.held_neg)++;
      return;
    }
    Sample x(kFailureDims);
    for (int i = 0; i < kFailureDims; ++i) x(i) = f(i);
    train.push_back(std::move(x));
    labels.push_back(positive ? 1.0 : -1.0);
    (positive ? rep.train_pos : rep.train_neg)++;
  };

  // Fits from perturbed boxes around \p truth in \p g: positives that converge back,
  // negatives that converge far away.
  auto perturb = [&](const cv::Mat& g, const Shape2D& truth, int n_pos, int n_neg, bool is_held) {
    const cv::Rect2f seed_box = box_from_shape(truth);
    const float side = seed_box.width;
    for (int k = 0; k < n_pos + n_neg; ++k) {
      const bool want_pos = k < n_pos;
      const float mag = want_pos ? 0.06f : rng.range(0.25f, 0.8f);
      const float ang = rng.range(0.f, 6.2831853f);
      const float sc = want_pos ? rng.range(0.93f, 1.07f) : rng.range(0.6f, 1.5f);
      const float ns = side * sc;
      const cv::Rect2f b(seed_box.x + side / 2 + mag * side * std::cos(ang) - ns / 2,
                         seed_box.y + side / 2 + mag * side * std::sin(ang) - ns / 2, ns, ns);
      Shape2D fit = aligner.fit(g, b);
      fit = aligner.fit(g, box_from_shape(fit));
      const float e = nme(fit, truth);
      if (want_pos && e < kPositiveNme) add(g, fit, true, is_held);
      if (!want_pos && e > kNegativeNme) add(g, fit, false, is_held);
    }
  };

  cv::Mat aug, noise, lut(1, 256, CV_8UC1);
  for (const auto& img : images) {
    ++rep.images;
    const HeldOutKind own = img.drawn ? HeldOutKind::kDrawn : HeldOutKind::kReal;
    for (int mirror = 0; mirror < 2; ++mirror) {
      kind = own;
      const cv::Mat* g = &img.gray;
      if (mirror) {
        cv::flip(img.gray, flipped, 1);
        g = &flipped;
      }
      const auto boxes = detector.detect(*g);
      if (boxes.empty()) {
        if (!mirror) ++rep.images_without_face;
        continue;
      }
      Shape2D truth = aligner.fit(*g, cv::Rect2f(boxes.front()), true);
      truth = aligner.fit(*g, box_from_shape(truth), true);  // the tracker's acquisition
      add(*g, truth, true, img.held_out);
      perturb(*g, truth, kPositivePerturb, kNegativePerturb, img.held_out);
      // Occlusion: a flat box over most of the face, fitted from where the face was. Not
      // in the paper's recipe; without it a grey box with the face's outline around it
      // passes as a face.
      for (int o = 0; o < kOcclusionsPerImage; ++o) {
        g->copyTo(aug);
        const cv::Rect2f fb = box_from_shape(truth);
        const float cover = rng.range(0.7f, 1.1f);
        const float cx = fb.x + fb.width / 2 + rng.range(-0.1f, 0.1f) * fb.width;
        const float cy = fb.y + fb.height / 2 + rng.range(-0.1f, 0.1f) * fb.height;
        const cv::Rect2f ob(cx - cover * fb.width / 2, cy - cover * fb.height / 2,
                            cover * fb.width, cover * fb.height);
        cv::rectangle(aug, cv::Rect(ob), cv::Scalar(rng.range(40.f, 220.f)), cv::FILLED);
        Shape2D fit = aligner.fit(aug, fb);
        fit = aligner.fit(aug, box_from_shape(fit));
        add(aug, fit, false, img.held_out);
      }
      for (int a = 0; a < img.augmentations; ++a) {
        const Eigen::Vector2f c = truth.colwise().mean().transpose();
        const float rot = rng.range(-15.f, 15.f);
        const float sc = rng.range(0.6f, 1.2f);
        const cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(c.x(), c.y()), rot, sc);
        cv::warpAffine(*g, aug, m, g->size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        // Lighting: a tone curve (gamma) and a gain; some copies as in a dim room (dark,
        // crushed shadows, the sensor's noise large against what is left of the face).
        const bool dim = rng.uniform() < kDimFraction;
        const float gamma = dim ? rng.range(1.4f, 2.4f) : rng.range(0.7f, 1.4f);
        const float gain = dim ? rng.range(0.25f, 0.55f) : rng.range(0.6f, 1.3f);
        const float offset = dim ? rng.range(0.f, 10.f) : rng.range(-30.f, 30.f) + 128.f * (1.f - gain);
        for (int v = 0; v < 256; ++v) {
          const float curved = 255.f * std::pow(static_cast<float>(v) / 255.f, gamma);
          lut.at<std::uint8_t>(v) = cv::saturate_cast<std::uint8_t>(gain * curved + offset);
        }
        cv::LUT(aug, lut, aug);
        const float blur = rng.range(0.f, 1.5f);
        if (blur > 0.5f) cv::GaussianBlur(aug, aug, cv::Size(0, 0), blur);
        noise.create(aug.size(), CV_16SC1);
        // OpenCV's RNG: seeded below, deterministic
        cv::randn(noise, 0, dim ? rng.range(2.f, 8.f) : rng.range(0.f, 6.f));
        cv::add(aug, noise, aug, cv::noArray(), CV_8UC1);
        kind = img.drawn ? HeldOutKind::kDrawn : dim ? HeldOutKind::kLowLight : HeldOutKind::kReal;
        Shape2D moved;
        for (int i = 0; i < kNumPoints; ++i) {
          moved(i, 0) = static_cast<float>(m.at<double>(0, 0) * truth(i, 0) + m.at<double>(0, 1) * truth(i, 1) + m.at<double>(0, 2));
          moved(i, 1) = static_cast<float>(m.at<double>(1, 0) * truth(i, 0) + m.at<double>(1, 1) * truth(i, 1) + m.at<double>(1, 2));
        }
        Shape2D fit = aligner.fit(aug, box_from_shape(moved), true);
        if (nme(fit, moved) < kPositiveNme) add(aug, fit, true, img.held_out);
        perturb(aug, moved, 1, kNegativePerAugmentation, img.held_out);
      }
    }
  }

  FailureModel m;
  m.reference = reference;
  if (train.empty()) {
    if (report) *report = rep;
    return m;
  }
  dlib::svm_c_linear_trainer<dlib::linear_kernel<Sample>> trainer;
  // Balanced classes: each class' total weight is the same whatever its count.
  const double n_pos = std::max(1, rep.train_pos), n_neg = std::max(1, rep.train_neg);
  trainer.set_c_class1(kSvmC * (n_pos + n_neg) / (2.0 * n_pos));
  trainer.set_c_class2(kSvmC * (n_pos + n_neg) / (2.0 * n_neg));
  const auto df = trainer.train(train, labels);
  for (int i = 0; i < kFailureDims; ++i) m.w(i) = static_cast<float>(df.basis_vectors(0)(i));
  m.bias = static_cast<float>(-df.b);

  // Threshold on the held-out images: the highest that accepts kHeldOutPositiveAccept of
  // their aligned fits of each kind (losing a face costs a re-detection; a missed failure
  // costs a wrong avatar pose for a frame until the next check). Per kind: pooled, the 30
  // held-out frames of the training video's person would set it for everyone.
  m.w = (m.w * 1e6f).array().round() / 1e6f;
  m.bias = std::round(m.bias * 1e6f) / 1e6f;
  bool have_threshold = false;
  for (int kd = 0; kd < kHeldOutKinds; ++kd) {
    std::vector<float> pos_scores;
    for (const Held& h : held) {
      if (h.positive && static_cast<int>(h.kind) == kd) pos_scores.push_back(m.decision(h.f));
    }
    if (pos_scores.empty()) continue;
    std::sort(pos_scores.begin(), pos_scores.end());
    const auto k = static_cast<std::size_t>(
        std::floor((1.f - kHeldOutPositiveAccept) * static_cast<float>(pos_scores.size())));
    const float t = pos_scores[std::min(k, pos_scores.size() - 1)];
    const float tk = k > 0 ? 0.5f * (t + pos_scores[k - 1]) : t - 1e-3f;
    m.threshold = have_threshold ? std::min(m.threshold, tk) : tk;
    have_threshold = true;
  }
  m.threshold = std::round(m.threshold * 1e6f) / 1e6f;
  int tp = 0, tn = 0;
  int tp_of[kHeldOutKinds] = {};
  for (const Held& h : held) {
    const bool acc = m.decision(h.f) >= m.threshold;
    tp += h.positive && acc;
    tn += !h.positive && !acc;
    if (h.positive && acc) ++tp_of[static_cast<int>(h.kind)];
  }
  for (int kd = 0; kd < kHeldOutKinds; ++kd) {
    rep.held_accept_of[kd] =
        rep.held_pos_of[kd] ? static_cast<float>(tp_of[kd]) / rep.held_pos_of[kd] : 0.f;
  }
  rep.held_pos_accept = rep.held_pos ? static_cast<float>(tp) / rep.held_pos : 0.f;
  rep.held_neg_reject = rep.held_neg ? static_cast<float>(tn) / rep.held_neg : 0.f;
  if (report) *report = rep;
  return m;
}

}  // namespace guise::track
