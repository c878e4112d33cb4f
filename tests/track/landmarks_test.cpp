#include "core/landmarks.hpp"

#include <cstdlib>

#include <gtest/gtest.h>

namespace guise {
namespace {

// The named regions tile the 68 points in order, and the single points lie in theirs.
TEST(LandmarkRanges, TileTheSixtyEightPoints) {
  using namespace landmark;
  const PointRange order[] = {kJaw, kRightBrow, kLeftBrow, kNoseBridge, kNostrils,
                              kRightEye, kLeftEye, kOuterLips, kInnerLips};
  int next = 0;
  for (const PointRange& r : order) {
    EXPECT_EQ(r.first, next);
    next = r.end();
  }
  EXPECT_EQ(next, kNumPoints);
  EXPECT_EQ(kBrows.first, kRightBrow.first);
  EXPECT_EQ(kBrows.end(), kLeftBrow.end());
  EXPECT_EQ(kNose.end(), kNostrils.end());
  EXPECT_EQ(kMouth.end(), kInnerLips.end());
  EXPECT_TRUE(kJaw.contains(kChin));
  for (int e = 0; e < 2; ++e) {
    EXPECT_TRUE(eye(e).contains(eye_outer(e))) << e;
    EXPECT_TRUE(eye(e).contains(eye_inner(e))) << e;
    EXPECT_EQ(std::abs(eye_outer(e) - eye_inner(e)), 3) << "the corners face each other";
  }
  EXPECT_TRUE(kNoseBridge.contains(kNoseTip));
  EXPECT_TRUE(kNostrils.contains(kNoseBase));
  for (int p : {kMouthRight, kMouthLeft, kUpperLipTop, kLowerLipBottom}) EXPECT_TRUE(kOuterLips.contains(p));
  for (int p : {kInnerRight, kInnerLeft, kInnerTop, kInnerBottom}) EXPECT_TRUE(kInnerLips.contains(p));
}

}  // namespace
}  // namespace guise
