#include "track/failure_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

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
}  // namespace

Shape2D failure_reference_shape(const Shape3D& mean) {
  Shape2D r = mean.leftCols<2>();
  const float iod = eye_distance(r);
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
  using namespace landmark;
  const int brow_middle = kRightBrow.first + 2;
  const int x0 = std::clamp(static_cast<int>(reference(kRightEyeOuter, 0)), 0, kFailurePatch - 1);
  const int x1 = std::clamp(static_cast<int>(reference(kLeftEyeOuter, 0)) + 1, x0 + 1, kFailurePatch);
  const int y0 = std::clamp(static_cast<int>(reference(brow_middle, 1)), 0, kFailurePatch - 1);
  const int y1 =
      std::clamp(static_cast<int>(reference(kLowerLipBottom, 1)) + 1, y0 + 1, kFailurePatch);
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


}  // namespace guise::track
