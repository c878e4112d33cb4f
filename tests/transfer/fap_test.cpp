#include "transfer/fap.hpp"

#include <set>

#include <gtest/gtest.h>

#include "transfer_support.hpp"

namespace guise::transfer {
namespace {

constexpr float kOrthoTol = 1e-5f;

std::set<int> block_points(Block b) {
  std::set<int> s;
  if (b == Block::kEyes) for (int i = 36; i < 48; ++i) s.insert(i);
  if (b == Block::kEyebrows) for (int i = 17; i < 27; ++i) s.insert(i);
  if (b == Block::kMouth) {
    for (int i = 0; i < 17; ++i) s.insert(i);
    for (int i = 27; i < 36; ++i) s.insert(i);
    for (int i = 48; i < 68; ++i) s.insert(i);
  }
  return s;
}

TEST(GenericBasis, IsOrthonormalAndBlockDiagonal) {
  const Basis& phi = generic_basis();
  ASSERT_EQ(static_cast<int>(fap_table().size()), kBasisModes);
  EXPECT_LT((phi.transpose() * phi - Eigen::MatrixXf::Identity(kBasisModes, kBasisModes))
                .cwiseAbs().maxCoeff(), kOrthoTol);
  int per_block[3] = {0, 0, 0};
  for (int k = 0; k < kBasisModes; ++k) {
    const Fap& f = fap_table()[k];
    ++per_block[static_cast<int>(f.block)];
    const auto pts = block_points(f.block);
    for (int i = 0; i < track::kNumPoints; ++i) {
      if (pts.count(i)) continue;
      EXPECT_EQ((phi.block<3, 1>(3 * i, k).norm()), 0.f) << "FAP " << f.number << " point " << i;
    }
  }
  EXPECT_EQ(per_block[0], 4);
  EXPECT_EQ(per_block[1], 8);
  EXPECT_EQ(per_block[2], 23);
}

TEST(FapUnits, AreMeasuredOnTheNeutralFace) {
  const FapUnits u = measure_fap_units(test::model().mean);
  // Adult proportions in mm / 1024: ES ~ 60-65, IRISD ~ 8-12, MW ~ 45-55.
  EXPECT_GT(u.es * 1024, 50);
  EXPECT_LT(u.es * 1024, 75);
  EXPECT_GT(u.irisd * 1024, 3);
  EXPECT_GT(u.ens * 1024, 20);
  EXPECT_GT(u.mns * 1024, 5);
  EXPECT_GT(u.mw * 1024, 35);
}

TEST(ProfileSynthesis, DependsOnTheFace) {
  const track::Shape3D a = test::model().mean;
  track::Shape3D b = a;
  // A wider mouth and a longer lower face: larger MW and MNS units.
  for (int i = 48; i < 68; ++i) b(i, 0) *= 1.3f;
  for (int i = 48; i < 68; ++i) b(i, 1) += 6.f;
  for (int e = 0; e < 6; ++e) {
    const ShapeVec da = vectorize(synthesize_profile(a, e)) - vectorize(a);
    const ShapeVec db = vectorize(synthesize_profile(b, e)) - vectorize(b);
    EXPECT_GT(da.norm(), 1.f) << kExpressions[e];  // millimetres of motion
    EXPECT_GT((da - db).norm(), 1e-2f) << kExpressions[e];
  }
  // Surprise opens the jaw, joy lifts the lip corners.
  const track::Shape3D s = synthesize_profile(a, 5);
  EXPECT_GT(s(8, 1) - a(8, 1), 3.f);
  const track::Shape3D j = synthesize_profile(a, 3);
  EXPECT_LT(j(48, 1), a(48, 1));
  EXPECT_LT(j(48, 0), a(48, 0));
}

}  // namespace
}  // namespace guise::transfer
