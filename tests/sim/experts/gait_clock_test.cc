#include "sim/experts/gait_clock.h"

#include <gtest/gtest.h>

#include "tests/support/log_checked_test.h"

namespace morphd::experts {
namespace {

using GaitClockTest = testing::LogCheckedTest;

// Stance pattern of the four legs over one cycle sampled at n points.
std::vector<std::array<bool, 4>> Pattern(Gait g, int n = 40) {
  GaitClock c(GaitTheta(g), 2.0);
  std::vector<std::array<bool, 4>> out;
  for (int i = 0; i < n; ++i) {
    const auto legs = c.Legs();
    out.push_back({legs[0].stance, legs[1].stance, legs[2].stance, legs[3].stance});
    c.Advance(0.5 / n);  // one cycle at 2 Hz
  }
  return out;
}

TEST_F(GaitClockTest, EachGaitPairsTheRightLegs) {
  for (const auto& s : Pattern(Gait::kTrot)) {  // diagonals together, opposite to each other
    EXPECT_EQ(s[0], s[3]);
    EXPECT_EQ(s[1], s[2]);
    EXPECT_NE(s[0], s[1]);
  }
  for (const auto& s : Pattern(Gait::kPronk)) EXPECT_TRUE(s[0] == s[1] && s[1] == s[2] && s[2] == s[3]);
  for (const auto& s : Pattern(Gait::kBound)) {  // front pair vs rear pair
    EXPECT_EQ(s[0], s[1]);
    EXPECT_EQ(s[2], s[3]);
    EXPECT_NE(s[0], s[2]);
  }
  for (const auto& s : Pattern(Gait::kPace)) {  // left pair vs right pair
    EXPECT_EQ(s[0], s[2]);
    EXPECT_EQ(s[1], s[3]);
    EXPECT_NE(s[0], s[1]);
  }
}

TEST_F(GaitClockTest, DutyIsTheStanceFractionAndProgressRunsThroughEachHalf) {
  GaitClock c(GaitTheta(Gait::kPronk), 1.0, 0.5);
  int stance = 0;
  const int n = 1000;
  for (int i = 0; i < n; ++i) {
    const auto legs = c.Legs();
    stance += legs[0].stance;
    EXPECT_GE(legs[0].progress, 0.0);
    EXPECT_LT(legs[0].progress, 1.0);
    c.Advance(1.0 / n);
  }
  EXPECT_NEAR(static_cast<double>(stance) / n, 0.5, 0.002);
  const LegPhase p = PhaseOf(0.25, 0.5);
  EXPECT_TRUE(p.stance);
  EXPECT_DOUBLE_EQ(p.progress, 0.5);
  const LegPhase s = PhaseOf(0.875, 0.5);
  EXPECT_FALSE(s.stance);
  EXPECT_DOUBLE_EQ(s.progress, 0.75);
}

TEST_F(GaitClockTest, AdvanceWrapsAndLeadLooksAhead) {
  GaitClock c(GaitTheta(Gait::kTrot), 3.0);
  c.Reset(0.9);
  c.Advance(0.05);  // + 0.15 cycles
  EXPECT_NEAR(c.value(), 0.05, 1e-12);
  // 20 ms ahead at 3 Hz = 0.06 cycles.
  EXPECT_NEAR(c.Legs(0.02)[1].phase, 0.11, 1e-12);
  // A gait change keeps the clock (continuity in time).
  c.SetGait(GaitTheta(Gait::kBound), 5.0);
  EXPECT_NEAR(c.value(), 0.05, 1e-12);
  EXPECT_NEAR(c.Legs()[0].phase, 0.55, 1e-12);
}

}  // namespace
}  // namespace morphd::experts
