#include "proto/gait.h"

#include <gtest/gtest.h>

#include "tests/support/log_checked_test.h"

namespace morphd {
namespace {

using GaitTest = testing::LogCheckedTest;

TEST_F(GaitTest, LegPhasesFollowWalkTheseWays) {
  // Trot: diagonal pairs FL+RR and FR+RL in phase, the pairs half a cycle apart.
  auto trot = LegPhaseOffsets(GaitTheta(Gait::kTrot));
  EXPECT_DOUBLE_EQ(trot[0], 0.5);
  EXPECT_DOUBLE_EQ(trot[1], 0.0);
  EXPECT_DOUBLE_EQ(trot[2], 0.0);
  EXPECT_DOUBLE_EQ(trot[3], 0.5);
  // Bound: front pair against rear pair.
  auto bound = LegPhaseOffsets(GaitTheta(Gait::kBound));
  EXPECT_DOUBLE_EQ(bound[0], 0.5);
  EXPECT_DOUBLE_EQ(bound[1], 0.5);
  EXPECT_DOUBLE_EQ(bound[2], 0.0);
  EXPECT_DOUBLE_EQ(bound[3], 0.0);
  // Pace: left pair against right pair.
  auto pace = LegPhaseOffsets(GaitTheta(Gait::kPace));
  EXPECT_DOUBLE_EQ(pace[0], 0.5);
  EXPECT_DOUBLE_EQ(pace[1], 0.0);
  EXPECT_DOUBLE_EQ(pace[2], 0.5);
  EXPECT_DOUBLE_EQ(pace[3], 0.0);
  // Pronk: all together.
  for (double p : LegPhaseOffsets(GaitTheta(Gait::kPronk))) EXPECT_DOUBLE_EQ(p, 0.0);
}

TEST_F(GaitTest, NamesRoundTrip) {
  for (int i = 0; i < kNumGaits; ++i) {
    const auto g = static_cast<Gait>(i);
    EXPECT_EQ(GaitFromName(GaitName(g)), g);
  }
  EXPECT_FALSE(GaitFromName("gallop").has_value());
}

}  // namespace
}  // namespace morphd
