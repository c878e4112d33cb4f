#include "transfer/mapping.hpp"

#include <algorithm>
#include <vector>

#include <Eigen/Dense>

namespace guise::transfer {
namespace {

// R with its singular values clamped into [1 / g, g]; R itself (bit for bit) when they
// already lie there or g <= 0.
Eigen::MatrixXd limit_gain(Eigen::MatrixXd r, double g) {
  if (g <= 0.0 || r.size() == 0) return r;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd s = svd.singularValues();
  if (s.maxCoeff() <= g && s.minCoeff() >= 1.0 / g) return r;
  const Eigen::VectorXd clamped = s.cwiseMax(1.0 / g).cwiseMin(g);
  return svd.matrixU() * clamped.asDiagonal() * svd.matrixV().transpose();
}

// Eq. 9 (alpha > 0) or eq. 13-15 (alpha = 0) on rows/columns of any size.
Eigen::MatrixXd solve_unlimited(const Eigen::MatrixXd& pd, const Eigen::MatrixXd& qd, double a) {
  const Eigen::Index n = pd.rows();
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd ppt = pd * pd.transpose();
  const Eigen::MatrixXd qpt = qd * pd.transpose();
  if (a > 0.0) {
    const Eigen::MatrixXd lhs = a * id + (1.0 - a) * ppt;  // SPD, smallest eigenvalue >= a
    const Eigen::MatrixXd rhs = a * id + (1.0 - a) * qpt;
    // R lhs = rhs  <=>  lhs R^T = rhs^T (lhs symmetric).
    return lhs.ldlt().solve(rhs.transpose()).transpose();
  }
  // Eq. 14-15: pseudo-inverse of P P^T truncated to its non-zero singular values.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(ppt, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& s = svd.singularValues();
  const double tol = std::max(s.size() > 0 ? s(0) : 0.0, 1e-300) * 1e-9;
  Eigen::MatrixXd inv = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index k = 0; k < s.size(); ++k) {
    if (s(k) > tol) inv += svd.matrixV().col(k) * (1.0 / s(k)) * svd.matrixU().col(k).transpose();
  }
  return qpt * inv;
}

// The pairs' user changes P without the directions in which they barely move (P's singular
// values in [kNull, floor)): there a pair's change is the tracker's jitter, and eq. 9
// would fit the pairs' disagreement with a gain of 10 or more on it. Projected out, those
// directions join the complement of span(P), where R v = v. P itself (bit for bit) when
// no singular value lies there: directions below kNull are null already.
Eigen::MatrixXd drop_weak_directions(const Eigen::MatrixXd& pd, double floor) {
  constexpr double kNull = 1e-4;
  if (floor <= 0.0 || pd.size() == 0) return pd;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(pd, Eigen::ComputeFullU);
  const Eigen::VectorXd& s = svd.singularValues();
  Eigen::Index strong = 0;
  bool weak = false;
  for (Eigen::Index k = 0; k < s.size(); ++k) {
    strong += s(k) >= floor ? 1 : 0;
    weak = weak || (s(k) >= kNull && s(k) < floor);
  }
  if (!weak) return pd;
  const Eigen::MatrixXd u = svd.matrixU().leftCols(strong);
  return u * (u.transpose() * pd);
}

Eigen::MatrixXd solve(const Eigen::MatrixXd& pd, const Eigen::MatrixXd& qd, double a, double g,
                      double floor) {
  return limit_gain(solve_unlimited(drop_weak_directions(pd, floor), qd, a), g);
}

}  // namespace

Mapping solve_mapping(const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& p,
                      const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& q, float alpha,
                      float max_gain, float noise_floor) {
  const double a = std::clamp(static_cast<double>(alpha), 0.0, 1.0);
  return solve(p.cast<double>(), q.cast<double>(), a, max_gain, noise_floor).cast<float>();
}

Mapping solve_mapping_by_block(const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& p,
                               const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& q,
                               float alpha, float max_gain, float noise_floor) {
  const double a = std::clamp(static_cast<double>(alpha), 0.0, 1.0);
  Mapping r = Mapping::Zero();
  for (Block b : {Block::kEyes, Block::kEyebrows, Block::kMouth}) {
    std::vector<int> modes;
    for (int k = 0; k < kBasisModes; ++k) {
      if (fap_table()[k].block == b) modes.push_back(k);
    }
    const auto n = static_cast<Eigen::Index>(modes.size());
    Eigen::MatrixXd pb(n, p.cols()), qb(n, q.cols());
    for (Eigen::Index i = 0; i < n; ++i) {
      pb.row(i) = p.row(modes[i]).cast<double>();
      qb.row(i) = q.row(modes[i]).cast<double>();
    }
    const Eigen::MatrixXd rb = solve(pb, qb, a, max_gain, noise_floor);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) r(modes[i], modes[j]) = static_cast<float>(rb(i, j));
    }
  }
  return r;
}

}  // namespace guise::transfer
