#include "transfer/mapping.hpp"

#include <algorithm>

#include <Eigen/Dense>

namespace guise::transfer {

Mapping solve_mapping(const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& p,
                      const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& q, float alpha) {
  using Mat = Eigen::Matrix<double, kBasisModes, kBasisModes>;
  const Eigen::MatrixXd pd = p.cast<double>(), qd = q.cast<double>();
  const Mat ppt = pd * pd.transpose();
  const Mat qpt = qd * pd.transpose();
  const double a = std::clamp(static_cast<double>(alpha), 0.0, 1.0);
  if (a > 0.0) {
    const Mat lhs = a * Mat::Identity() + (1.0 - a) * ppt;  // SPD, smallest eigenvalue >= a
    const Mat rhs = a * Mat::Identity() + (1.0 - a) * qpt;
    // R lhs = rhs  <=>  lhs R^T = rhs^T (lhs symmetric).
    const Mat rt = lhs.ldlt().solve(rhs.transpose());
    return rt.transpose().cast<float>();
  }
  // Eq. 14-15: pseudo-inverse of P P^T truncated to its non-zero singular values.
  Eigen::JacobiSVD<Mat> svd(ppt, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& s = svd.singularValues();
  const double tol = std::max(s(0), 1e-300) * 1e-9;
  Mat inv = Mat::Zero();
  for (int k = 0; k < kBasisModes; ++k) {
    if (s(k) > tol) inv += svd.matrixV().col(k) * (1.0 / s(k)) * svd.matrixU().col(k).transpose();
  }
  return (qpt * inv).cast<float>();
}

}  // namespace guise::transfer
