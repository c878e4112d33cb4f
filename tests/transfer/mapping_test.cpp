#include "transfer/mapping.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include <Eigen/SVD>

#include <gtest/gtest.h>

namespace guise::transfer {
namespace {

constexpr float kIdentityTol = 1e-6f;
constexpr float kSemanticTol = 2e-2f;   // relative ||R p - q|| / ||q|| at alpha = 1e-3
constexpr float kOrthogonalTol = 1e-4f;

using Cols = Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>;

void random_pq(int n, Cols& p, Cols& q, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, 5.f);  // millimetre-sized coefficients
  p.resize(kBasisModes, n);
  q.resize(kBasisModes, n);
  for (int c = 0; c < n; ++c) {
    for (int k = 0; k < kBasisModes; ++k) {
      p(k, c) = g(rng);
      q(k, c) = g(rng);
    }
  }
}

// A vector orthogonal to the columns of p.
Coeffs orthogonal_to(const Cols& p, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g;
  Coeffs v;
  for (int k = 0; k < kBasisModes; ++k) v(k) = g(rng);
  const Eigen::MatrixXd pd = p.cast<double>();
  Eigen::VectorXd vd = v.cast<double>();
  vd -= pd * pd.colPivHouseholderQr().solve(vd);
  return vd.cast<float>();
}

TEST(Mapping, AlphaOneIsTheIdentity) {
  Cols p, q;
  random_pq(6, p, q, 1);
  const Mapping r = solve_mapping(p, q, 1.f);
  EXPECT_LT((r - Mapping::Identity()).cwiseAbs().maxCoeff(), kIdentityTol);
}

TEST(Mapping, SmallAlphaMapsPToQAndKeepsTheOrthogonalComplement) {
  Cols p, q;
  random_pq(6, p, q, 2);
  const Mapping r = solve_mapping(p, q, 1e-3f);
  for (int c = 0; c < 6; ++c) {
    EXPECT_LT((r * p.col(c) - q.col(c)).norm() / q.col(c).norm(), kSemanticTol) << c;
  }
  const Coeffs v = orthogonal_to(p, 3);
  EXPECT_LT((r * v - v).norm() / v.norm(), kOrthogonalTol);
}

TEST(Mapping, AlphaZeroIsTheTruncatedSvdSolution) {
  Cols p, q;
  random_pq(6, p, q, 4);
  const Mapping r = solve_mapping(p, q, 0.f);
  for (int c = 0; c < 6; ++c) {
    EXPECT_LT((r * p.col(c) - q.col(c)).norm() / q.col(c).norm(), kOrthogonalTol) << c;
  }
  // rank(R) <= |E|: directions outside span(P) are dropped (eq. 14-15).
  const Coeffs v = orthogonal_to(p, 5);
  EXPECT_LT((r * v).norm() / v.norm(), kOrthogonalTol);
  Eigen::JacobiSVD<Eigen::MatrixXf> svd(r);
  EXPECT_LT(svd.singularValues()(6), 1e-3f * svd.singularValues()(0));
}

TEST(Mapping, IsDeterministic) {
  Cols p, q;
  random_pq(7, p, q, 6);
  const Mapping a = solve_mapping(p, q, 1e-3f), b = solve_mapping(p, q, 1e-3f);
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), sizeof(float) * a.size()));
}

// Eq. 20's blocks: an expression pair that opens the mouth and narrows the lids must not
// make a mouth-only user movement move the avatar's lids.
TEST(Mapping, ByBlockKeepsTheBlocksApart) {
  Cols p, q;
  random_pq(6, p, q, 21);
  const Mapping r = solve_mapping_by_block(p, q, 1e-3f);
  for (int i = 0; i < kBasisModes; ++i) {
    for (int j = 0; j < kBasisModes; ++j) {
      if (fap_table()[i].block != fap_table()[j].block) {
        ASSERT_EQ(r(i, j), 0.f) << i << " " << j;
      }
    }
  }
  Coeffs mouth = Coeffs::Zero();
  mouth(12) = 10.f;  // open_jaw
  const Coeffs out = r * mouth;
  for (int k = 0; k < kBasisModes; ++k) {
    if (fap_table()[k].block != Block::kMouth) {
      EXPECT_EQ(out(k), 0.f) << k;
    }
  }
  // The single R of solve_mapping() leaks the same movement into the other blocks.
  const Coeffs leak = solve_mapping(p, q, 1e-3f) * mouth;
  float other = 0;
  for (int k = 0; k < kBasisModes; ++k) {
    if (fap_table()[k].block != Block::kMouth) other = std::max(other, std::abs(leak(k)));
  }
  EXPECT_GT(other, 0.1f);
}

// Within a block, pairs that live in that block only are reproduced as by solve_mapping().
TEST(Mapping, ByBlockMatchesTheWholeSolveForPairsInsideOneBlock) {
  Cols p, q;
  random_pq(4, p, q, 22);
  for (int k = 0; k < kBasisModes; ++k) {
    if (fap_table()[k].block != Block::kMouth) p.row(k).setZero(), q.row(k).setZero();
  }
  const Mapping a = solve_mapping_by_block(p, q, 1e-3f), b = solve_mapping(p, q, 1e-3f);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-4f);
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((a * p.col(c) - q.col(c)).norm(), kSemanticTol * q.col(c).norm()) << c;
  }
}

// Two pairs whose user changes point almost the same way but ask for different avatar
// changes (a recorded expression beside a synthetic one) make eq. 9 stretch the small
// difference between them enormously; max_gain bounds every singular value of R, and
// leaves an R already within the bound bit for bit as it was.
TEST(Mapping, MaxGainBoundsHowMuchRStretchesOrShrinks) {
  Cols p(kBasisModes, 2), q(kBasisModes, 2);
  p.setZero();
  q.setZero();
  p(12, 0) = 10.f;                  // open_jaw, 10 mm
  p(12, 1) = 10.f, p(13, 1) = 0.3f;  // the same and a little of the next mode
  q(12, 0) = 10.f;
  q(12, 1) = 10.f, q(13, 1) = 6.f;  // ... which the avatar turns into a large change
  auto extreme = [](const Mapping& r) {
    Eigen::JacobiSVD<Eigen::MatrixXf> svd(r);
    return std::pair(svd.singularValues().maxCoeff(), svd.singularValues().minCoeff());
  };
  EXPECT_GT(extreme(solve_mapping(p, q, 1e-3f)).first, 10.f) << "the conflict stretches R unbounded";
  for (float g : {2.f, 3.f}) {
    const auto [bhi, blo] = extreme(solve_mapping(p, q, 1e-3f, g));
    EXPECT_LE(bhi, g * (1.f + 1e-5f)) << g;
    EXPECT_GE(blo, (1.f / g) * (1.f - 1e-5f)) << g;
    const auto [chi, clo] = extreme(solve_mapping_by_block(p, q, 1e-3f, g));
    EXPECT_LE(chi, g * (1.f + 1e-5f)) << g;
    EXPECT_GE(clo, (1.f / g) * (1.f - 1e-5f)) << g;
  }
  // Consistent pairs (the avatar's change 1.5 times the user's) stay within the bound.
  Cols pc, qc;
  random_pq(6, pc, qc, 23);
  qc = 1.5f * pc;
  const Mapping a = solve_mapping(pc, qc, 1e-3f), b = solve_mapping(pc, qc, 1e-3f, 3.f);
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), sizeof(float) * a.size()));
}

// The same conflict, seen as what it is: the second pair differs from the first by 0.3 mm
// in mode 13, the tracker's jitter rather than an expression. With a noise floor of 1 mm
// that direction leaves the fit: R neither stretches nor shrinks anything (unbounded,
// max_gain 0), maps the jaw as both pairs agree, and keeps mode 13 as it is. Pairs whose
// changes all lie well above the floor (and null directions) give R bit for bit as without
// the floor.
TEST(Mapping, NoiseFloorLeavesDirectionsThePairsBarelyMoveOutOfTheFit) {
  Cols p(kBasisModes, 2), q(kBasisModes, 2);
  p.setZero();
  q.setZero();
  p(12, 0) = 10.f;
  p(12, 1) = 10.f, p(13, 1) = 0.3f;
  q(12, 0) = 10.f;
  q(12, 1) = 10.f, q(13, 1) = 6.f;
  for (bool by_block : {false, true}) {
    const Mapping r = by_block ? solve_mapping_by_block(p, q, 1e-3f, 0.f, 1.f)
                               : solve_mapping(p, q, 1e-3f, 0.f, 1.f);
    Eigen::JacobiSVD<Eigen::MatrixXf> svd(r);
    EXPECT_LT(svd.singularValues().maxCoeff(), 1.5f) << by_block;
    EXPECT_GT(svd.singularValues().minCoeff(), 1.f / 1.5f) << by_block;
    EXPECT_NEAR(r(12, 12), 1.f, 2e-2f) << by_block;
    EXPECT_NEAR(r(13, 13), 1.f, 2e-2f) << by_block;
    const Mapping unfloored = by_block ? solve_mapping_by_block(p, q, 1e-3f, 0.f, 0.f)
                                       : solve_mapping(p, q, 1e-3f, 0.f, 0.f);
    EXPECT_GT(Eigen::JacobiSVD<Eigen::MatrixXf>(unfloored).singularValues().maxCoeff(), 10.f);
  }
  Cols pc, qc;
  random_pq(6, pc, qc, 29);  // singular values of P around 5 sqrt(35): all above the floor
  pc.row(0).setZero();       // and a null direction, left alone either way
  for (bool by_block : {false, true}) {
    const Mapping a = by_block ? solve_mapping_by_block(pc, qc, 1e-3f, 3.f, 0.f)
                               : solve_mapping(pc, qc, 1e-3f, 3.f, 0.f);
    const Mapping b = by_block ? solve_mapping_by_block(pc, qc, 1e-3f, 3.f, 1.f)
                               : solve_mapping(pc, qc, 1e-3f, 3.f, 1.f);
    EXPECT_EQ(0, std::memcmp(a.data(), b.data(), sizeof(float) * a.size())) << by_block;
  }
}

}  // namespace
}  // namespace guise::transfer
