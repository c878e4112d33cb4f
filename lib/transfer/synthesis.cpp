#include "transfer/synthesis.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "core/model_text.hpp"
#include "core/option_check.hpp"
#include "track/pts.hpp"

namespace guise::transfer {
namespace {

constexpr int kIn = 2 * track::kNumPoints;

Eigen::VectorXd as_vec(const Eigen::Matrix<double, kNumPoints, 2>& s) {
  Eigen::VectorXd v(kIn);
  for (int i = 0; i < kNumPoints; ++i) v.segment<2>(2 * i) = s.row(i).transpose();
  return v;
}

double kernel(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double width) {
  return std::exp(-(a - b).squaredNorm() / (2.0 * width * width));
}

}  // namespace

Eigen::VectorXd normalise_shape2d(const Eigen::Matrix<double, kNumPoints, 2>& s, double& scale,
                                  Eigen::Matrix2d& rotation, Eigen::Vector2d& centroid) {
  centroid = s.colwise().mean().transpose();
  Eigen::Matrix<double, kNumPoints, 2> c = s.rowwise() - centroid.transpose();
  const double rms = std::sqrt(c.squaredNorm() / kNumPoints);
  scale = rms > 0 ? 1.0 / rms : 1.0;
  const Eigen::Vector2d er = c.block<6, 2>(landmark::kRightEye.first, 0).colwise().mean().transpose();
  const Eigen::Vector2d el = c.block<6, 2>(landmark::kLeftEye.first, 0).colwise().mean().transpose();
  const double ang = std::atan2(el.y() - er.y(), el.x() - er.x());
  rotation << std::cos(-ang), -std::sin(-ang), std::sin(-ang), std::cos(-ang);
  return as_vec((c * rotation.transpose()) * scale);
}

Result<std::vector<SubjectShapes>> read_expression_database(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return make_error(Errc::kNotFound,
                      fmt::format("expression database {}: not a folder; give a folder with "
                                  "one sub-folder per subject", dir.string()));
  }
  std::vector<std::filesystem::path> subjects;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    if (e.is_directory()) subjects.push_back(e.path());
  }
  std::sort(subjects.begin(), subjects.end());
  std::vector<SubjectShapes> out;
  for (const auto& sd : subjects) {
    SubjectShapes s;
    s.name = sd.filename().string();
    auto n = track::read_pts(sd / "neutral.pts");
    if (!n) {
      return make_error(n.error().code,
                        fmt::format("expression database: subject {}: {}; each subject needs "
                                    "neutral.pts and {{anger,disgust,fear,joy,sadness,"
                                    "surprise}}.pts", s.name, n.error().message));
    }
    s.neutral = *n;
    for (int e = 0; e < 6; ++e) {
      auto x = track::read_pts(sd / (std::string(kExpressions[e]) + ".pts"));
      if (!x) {
        return make_error(x.error().code,
                          fmt::format("expression database: subject {}: {}", s.name,
                                      x.error().message));
      }
      s.expressions[e] = *x;
    }
    out.push_back(std::move(s));
  }
  if (out.size() < 3) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("expression database {}: {} subjects found, at least 3 "
                                  "needed", dir.string(), out.size()));
  }
  return out;
}

Result<KrrSynthesis> KrrSynthesis::train(const std::vector<SubjectShapes>& subjects,
                                         const KrrOptions& options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  const int n = static_cast<int>(subjects.size());
  if (n < 3) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("expression synthesis: {} subjects, at least 3 needed", n));
  }
  KrrSynthesis m;
  m.inputs_.resize(n, kIn);
  std::vector<Eigen::MatrixXd> targets(6, Eigen::MatrixXd(n, kIn));
  for (int i = 0; i < n; ++i) {
    double sc;
    Eigen::Matrix2d rot;
    Eigen::Vector2d c;
    const Eigen::Matrix<double, kNumPoints, 2> neu = subjects[i].neutral.cast<double>();
    if (!neu.allFinite()) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("expression synthesis: subject {}: non-finite landmarks",
                                    subjects[i].name));
    }
    m.inputs_.row(i) = normalise_shape2d(neu, sc, rot, c).transpose();
    for (int e = 0; e < 6; ++e) {
      const Eigen::Matrix<double, kNumPoints, 2> ex = subjects[i].expressions[e].cast<double>();
      const Eigen::Matrix<double, kNumPoints, 2> d = ((ex - neu) * rot.transpose()) * sc;
      targets[e].row(i) = as_vec(d).transpose();
    }
  }
  // Median pairwise distance sets the scale of the kernel widths tried.
  std::vector<double> dists;
  Eigen::MatrixXd d2(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      d2(i, j) = (m.inputs_.row(i) - m.inputs_.row(j)).squaredNorm();
      if (j > i) dists.push_back(std::sqrt(d2(i, j)));
    }
  }
  std::nth_element(dists.begin(), dists.begin() + dists.size() / 2, dists.end());
  const double median = std::max(dists[dists.size() / 2], 1e-9);

  for (int e = 0; e < 6; ++e) {
    Expert best;
    best.loo_rms = std::numeric_limits<double>::infinity();
    const Eigen::RowVectorXd mean = targets[e].colwise().mean();
    const Eigen::MatrixXd y = targets[e].rowwise() - mean;
    for (double f : options.width_factors) {
      const double w = f * median;
      const Eigen::MatrixXd k = (-d2 / (2.0 * w * w)).array().exp().matrix();
      for (double lam : options.lambdas) {
        const Eigen::MatrixXd a = k + lam * Eigen::MatrixXd::Identity(n, n);
        const Eigen::MatrixXd ainv = a.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
        const Eigen::MatrixXd alpha = ainv * y;
        // Leave-one-out residual of KRR in closed form: alpha_i / (A^-1)_ii.
        double sq = 0;
        for (int i = 0; i < n; ++i) sq += (alpha.row(i) / ainv(i, i)).squaredNorm();
        const double loo = std::sqrt(sq / (n * kNumPoints));
        if (loo < best.loo_rms) {
          best.loo_rms = loo;
          best.width = w;
          best.lambda = lam;
          best.alpha = alpha;
          best.mean = mean.transpose();
        }
      }
    }
    m.experts_[e] = std::move(best);
  }
  return m;
}

track::Shape3D KrrSynthesis::synthesize(const track::Shape3D& neutral, int e) const {
  const Expert& ex = experts_[e];
  double sc;
  Eigen::Matrix2d rot;
  Eigen::Vector2d c;
  const Eigen::Matrix<double, kNumPoints, 2> xy = neutral.leftCols<2>().cast<double>();
  const Eigen::VectorXd x = normalise_shape2d(xy, sc, rot, c);
  Eigen::VectorXd d = ex.mean;
  for (int i = 0; i < inputs_.rows(); ++i) {
    d += kernel(x, inputs_.row(i).transpose(), ex.width) * ex.alpha.row(i).transpose();
  }
  track::Shape3D out = neutral;
  for (int i = 0; i < kNumPoints; ++i) {
    const Eigen::Vector2d di = rot.transpose() * d.segment<2>(2 * i) / sc;
    out(i, 0) += static_cast<float>(di.x());
    out(i, 1) += static_cast<float>(di.y());
  }
  return out;
}

std::string KrrSynthesis::serialize() const {
  std::string out = "# guise expression synthesis (eq. 8, kernel ridge regression), written by "
                    "models/train_expression_synthesis; see docs/transfer.md\n";
  char buf[96];
  std::snprintf(buf, sizeof buf, "guise-expression-krr 1\nsubjects %d\n",
                static_cast<int>(inputs_.rows()));
  out += buf;
  auto row = [&](const Eigen::VectorXd& v) {
    for (int j = 0; j < v.size(); ++j) {
      std::snprintf(buf, sizeof buf, j + 1 < v.size() ? "%.17g " : "%.17g\n", v(j));
      out += buf;
    }
  };
  out += "inputs\n";
  for (int i = 0; i < inputs_.rows(); ++i) row(inputs_.row(i).transpose());
  for (int e = 0; e < 6; ++e) {
    const Expert& x = experts_[e];
    std::snprintf(buf, sizeof buf, "expression %s %.17g %.17g %.17g\n",
                  std::string(kExpressions[e]).c_str(), x.width, x.lambda, x.loo_rms);
    out += buf;
    row(x.mean);
    for (int i = 0; i < x.alpha.rows(); ++i) row(x.alpha.row(i).transpose());
  }
  return out;
}

Result<KrrSynthesis> KrrSynthesis::parse(const std::string& text, const std::string& origin) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) {
    return make_error(Errc::kCorrupt,
                      fmt::format("{}:{}: {}; retrain it with models/train_expression_synthesis",
                                  origin, line_no, what));
  };
  auto next = [&] { return next_model_line(in, line, line_no); };
  auto read_row = [&](Eigen::VectorXd& v) -> bool {
    if (!next()) return false;
    std::istringstream ls(line);
    v.resize(kIn);
    for (int j = 0; j < kIn; ++j) {
      if (!(ls >> v(j)) || !std::isfinite(v(j))) return false;
    }
    return true;
  };
  int n = 0;
  if (!next() || line != "guise-expression-krr 1") return fail("expected \"guise-expression-krr 1\"");
  if (!next() || std::sscanf(line.c_str(), "subjects %d", &n) != 1 || n < 3 || n > 100000)
    return fail("expected \"subjects N\" with N >= 3");
  if (!next() || line != "inputs") return fail("expected \"inputs\"");
  KrrSynthesis m;
  m.inputs_.resize(n, kIn);
  Eigen::VectorXd v;
  for (int i = 0; i < n; ++i) {
    if (!read_row(v)) return fail("expected 136 numbers");
    m.inputs_.row(i) = v.transpose();
  }
  for (int e = 0; e < 6; ++e) {
    char name[32];
    Expert& x = m.experts_[e];
    if (!next() || std::sscanf(line.c_str(), "expression %31s %lf %lf %lf", name, &x.width,
                               &x.lambda, &x.loo_rms) != 4 ||
        kExpressions[e] != name || !(x.width > 0)) {
      return fail(fmt::format("expected \"expression {} WIDTH LAMBDA LOO\"", kExpressions[e]));
    }
    if (!read_row(x.mean)) return fail("expected 136 numbers");
    x.alpha.resize(n, kIn);
    for (int i = 0; i < n; ++i) {
      if (!read_row(v)) return fail("expected 136 numbers");
      x.alpha.row(i) = v.transpose();
    }
  }
  return m;
}

Result<KrrSynthesis> KrrSynthesis::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return make_error(Errc::kNotFound,
                      fmt::format("expression synthesis model {} not found: train one with "
                                  "models/train_expression_synthesis DB OUT", path.string()));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path.string());
}

Result<void> KrrOptions::validate() const {
  OptionCheck check("expression synthesis options");
  check.require(!width_factors.empty(), "width_factors is empty: give at least one kernel width")
      .require(!lambdas.empty(), "lambdas is empty: give at least one ridge constant");
  for (double w : width_factors) check.above("width_factors entry", w, 0);
  for (double l : lambdas) check.above("lambdas entry", l, 0);
  return check.result();
}

}  // namespace guise::transfer
