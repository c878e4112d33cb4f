#include "track/failure_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <dlib/svm.h>
#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/model_text.hpp"
#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/pts.hpp"

namespace guise::track {

namespace {
constexpr float kPatchIod = 16.f;         // outer-eye-corner distance in the patch, px
constexpr float kFlatStd = 3.f;           // grey levels: below this the patch is flat
constexpr float kInnerFlatStd = 6.f;      // grey levels, inner face (eyes, nose, mouth)
constexpr float kNegativeNme = 0.15f;     // a converged fit this far off is a failure
constexpr float kPositiveNme = 0.04f;     // a perturbed fit this close is still aligned
constexpr int kPositivePerturb = 4;       // per image (and per mirror)
constexpr int kNegativePerturb = 12;
constexpr int kNegativePerAugmentation = 3;
constexpr int kOcclusionsPerImage = 2;
constexpr double kSvmC = 10.0;
constexpr float kHeldOutPositiveAccept = 0.98f;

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

Shape2D failure_reference_shape(const Shape3D& mean) {
  Shape2D r = mean.leftCols<2>();
  const float iod = (r.row(45) - r.row(36)).norm();
  r *= kPatchIod / iod;
  const Eigen::RowVector2f lo = r.colwise().minCoeff(), hi = r.colwise().maxCoeff();
  const Eigen::RowVector2f c = (lo + hi) / 2.f;
  r.rowwise() -= c - Eigen::RowVector2f(kFailurePatch / 2.f, kFailurePatch / 2.f);
  return r;
}

bool failure_features(const cv::Mat& gray, const Shape2D& points, const Shape2D& reference,
                      FailureFeature& out, cv::Mat& scratch) {
  if (gray.empty() || gray.type() != CV_8UC1) return false;
  // Least-squares affine map image -> patch.
  Eigen::Matrix<float, kNumPoints, 3> a;
  a << points, Eigen::Matrix<float, kNumPoints, 1>::Ones();
  const Eigen::Matrix<float, 3, 2> m = (a.transpose() * a).ldlt().solve(a.transpose() * reference);
  if (!m.allFinite()) return false;
  const cv::Matx23f warp(m(0, 0), m(1, 0), m(2, 0), m(0, 1), m(1, 1), m(2, 1));
  cv::warpAffine(gray, scratch, warp, cv::Size(kFailurePatch, kFailurePatch), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  double sum = 0, sq = 0;
  for (int y = 0; y < kFailurePatch; ++y) {
    const unsigned char* row = scratch.ptr<unsigned char>(y);
    for (int x = 0; x < kFailurePatch; ++x) {
      out(y * kFailurePatch + x) = row[x];
      sum += row[x];
      sq += static_cast<double>(row[x]) * row[x];
    }
  }
  const double mean = sum / kFailureDims;
  const double var = sq / kFailureDims - mean * mean;
  if (var < kFlatStd * kFlatStd) return false;
  // The inner face (outer eye corners to the lower lip, brows down) must have texture:
  // an occluder (a flat box, a uniform card) can leave the outline around it textured.
  const int x0 = std::clamp(static_cast<int>(reference(36, 0)), 0, kFailurePatch - 1);
  const int x1 = std::clamp(static_cast<int>(reference(45, 0)) + 1, x0 + 1, kFailurePatch);
  const int y0 = std::clamp(static_cast<int>(reference(19, 1)), 0, kFailurePatch - 1);
  const int y1 = std::clamp(static_cast<int>(reference(57, 1)) + 1, y0 + 1, kFailurePatch);
  double is = 0, isq = 0;
  for (int y = y0; y < y1; ++y) {
    const unsigned char* row = scratch.ptr<unsigned char>(y);
    for (int x = x0; x < x1; ++x) {
      is += row[x];
      isq += static_cast<double>(row[x]) * row[x];
    }
  }
  const double in = static_cast<double>((x1 - x0) * (y1 - y0));
  const double ivar = isq / in - (is / in) * (is / in);
  if (ivar < kInnerFlatStd * kInnerFlatStd) return false;
  out.array() -= static_cast<float>(mean);
  out /= out.norm();
  return true;
}

std::string serialize_failure_model(const FailureModel& m) {
  std::string s;
  char buf[96];
  s += "# guise failure detector (seed IV-C): linear SVM over normalised raw pixels of the\n";
  s += "# shape-normalised face; built by models/train_failure_detector, see docs/models.md\n";
  std::snprintf(buf, sizeof buf, "guise-failure-svm 1\npatch %d\nthreshold %.6f\nbias %.6f\n",
                kFailurePatch, m.threshold, m.bias);
  s += buf;
  s += "reference\n";
  for (int i = 0; i < kNumPoints; ++i) {
    std::snprintf(buf, sizeof buf, "%.4f %.4f\n", m.reference(i, 0), m.reference(i, 1));
    s += buf;
  }
  s += "weights\n";
  for (int y = 0; y < kFailurePatch; ++y) {
    for (int x = 0; x < kFailurePatch; ++x) {
      std::snprintf(buf, sizeof buf, x + 1 < kFailurePatch ? "%.6f " : "%.6f\n",
                    m.w(y * kFailurePatch + x));
      s += buf;
    }
  }
  return s;
}

Result<FailureModel> parse_failure_model(const std::string& text, const std::string& origin) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) {
    return make_error(Errc::kCorrupt, origin + ":" + std::to_string(line_no) + ": " + what +
                                          "; rebuild it with models/train_failure_detector");
  };
  auto next = [&] { return next_model_line(in, line, line_no); };
  FailureModel m;
  int patch = 0;
  if (!next() || line != "guise-failure-svm 1") return fail("expected \"guise-failure-svm 1\"");
  if (!next() || std::sscanf(line.c_str(), "patch %d", &patch) != 1 || patch != kFailurePatch)
    return fail("expected \"patch " + std::to_string(kFailurePatch) + "\"");
  if (!next() || std::sscanf(line.c_str(), "threshold %f", &m.threshold) != 1)
    return fail("expected \"threshold T\"");
  if (!next() || std::sscanf(line.c_str(), "bias %f", &m.bias) != 1) return fail("expected \"bias B\"");
  if (!next() || line != "reference") return fail("expected \"reference\"");
  for (int i = 0; i < kNumPoints; ++i) {
    if (!next() || std::sscanf(line.c_str(), "%f %f", &m.reference(i, 0), &m.reference(i, 1)) != 2)
      return fail("expected 68 rows \"x y\"");
  }
  if (!next() || line != "weights") return fail("expected \"weights\"");
  for (int y = 0; y < kFailurePatch; ++y) {
    if (!next()) return fail("expected 32 rows of weights");
    std::istringstream ls(line);
    for (int x = 0; x < kFailurePatch; ++x) {
      if (!(ls >> m.w(y * kFailurePatch + x))) return fail("expected 32 weights per row");
    }
  }
  return m;
}

Result<FailureModel> load_failure_model(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return make_error(Errc::kNotFound, "failure detector " + path.string() +
                                           " not found: set GUISE_MODEL_DIR or rebuild it "
                                           "with models/train_failure_detector");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_failure_model(ss.str(), path.string());
}

FailureModel train_failure_detector(const std::vector<FailureTrainingImage>& images,
                                    const Shape2D& reference, const Aligner& aligner,
                                    Detector& detector, std::uint32_t seed,
                                    FailureTrainingReport* report) {
  using Sample = dlib::matrix<double, 0, 1>;
  std::vector<Sample> train;
  std::vector<double> labels;
  std::vector<std::pair<FailureFeature, bool>> held;
  FailureTrainingReport rep;
  Rng rng{seed ? seed : 1u};
  cv::theRNG().state = seed;
  cv::Mat scratch, flipped;
  FailureFeature f;

  auto add = [&](const cv::Mat& g, const Shape2D& s, bool positive, bool is_held) {
    if (!failure_features(g, s, reference, f, scratch)) return;
    if (is_held) {
      held.emplace_back(f, positive);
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

  cv::Mat aug, noise;
  for (const auto& img : images) {
    ++rep.images;
    for (int mirror = 0; mirror < 2; ++mirror) {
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
        const float gain = rng.range(0.6f, 1.3f), offset = rng.range(-30.f, 30.f);
        aug.convertTo(aug, CV_8UC1, gain, offset + 128.f * (1.f - gain));
        const float blur = rng.range(0.f, 1.5f);
        if (blur > 0.5f) cv::GaussianBlur(aug, aug, cv::Size(0, 0), blur);
        noise.create(aug.size(), CV_16SC1);
        cv::randn(noise, 0, rng.range(0.f, 6.f));  // OpenCV's RNG: seeded below, deterministic
        cv::add(aug, noise, aug, cv::noArray(), CV_8UC1);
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
  // their aligned fits (losing a face costs a re-detection; a missed failure costs a
  // wrong avatar pose for a frame until the next check).
  std::vector<float> pos_scores;
  for (const auto& [hf, pos] : held) {
    if (pos) pos_scores.push_back(m.decision(hf));
  }
  std::sort(pos_scores.begin(), pos_scores.end());
  if (!pos_scores.empty()) {
    const auto k = static_cast<std::size_t>(
        std::floor((1.f - kHeldOutPositiveAccept) * static_cast<float>(pos_scores.size())));
    const float t = pos_scores[std::min(k, pos_scores.size() - 1)];
    m.threshold = k > 0 ? 0.5f * (t + pos_scores[k - 1]) : t - 1e-3f;
  }
  m.threshold = std::round(m.threshold * 1e6f) / 1e6f;
  m.w = (m.w * 1e6f).array().round() / 1e6f;
  m.bias = std::round(m.bias * 1e6f) / 1e6f;
  int tp = 0, tn = 0;
  for (const auto& [hf, pos] : held) {
    const bool acc = m.decision(hf) >= m.threshold;
    tp += pos && acc;
    tn += !pos && !acc;
  }
  rep.held_pos_accept = rep.held_pos ? static_cast<float>(tp) / rep.held_pos : 0.f;
  rep.held_neg_reject = rep.held_neg ? static_cast<float>(tn) / rep.held_neg : 0.f;
  if (report) *report = rep;
  return m;
}

}  // namespace guise::track
