#include "sim/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/log_checked_test.h"

namespace morphd::eval {
namespace {

using MetricsTest = testing::LogCheckedTest;

// A synthetic episode: `seconds` at 50 Hz whose contacts follow `gait`'s schedule at `f` Hz
// shifted by `contact_shift` cycles, moving at `vx`.
std::vector<TickRecord> Episode(Gait gait, double f, double seconds, double contact_shift,
                                double vx, bool controller_clock = true) {
  std::vector<TickRecord> ticks;
  const double dt = 0.02;
  double g = 0;
  for (int i = 0; i * dt < seconds; ++i) {
    TickRecord t;
    t.time = i * dt;
    t.command = {0.5f, 0.f, 0.f};
    t.gait = gait;
    t.theta = GaitTheta(gait);
    t.gait_frequency = f;
    t.clock = g;
    t.clock_from_controller = controller_clock;
    t.lin_vel_body = Eigen::Vector3d(vx, 0.0, 0.0);
    for (int leg = 0; leg < kNumLegs; ++leg)
      t.contact[leg] = ScheduledStance(t.theta, g, contact_shift, leg, 0.5);
    ticks.push_back(t);
    g += dt * f;
    g -= std::floor(g);
  }
  return ticks;
}

TEST_F(MetricsTest, PerfectEpisodeMatchesFullyAndTracksExactly) {
  const auto ticks = Episode(Gait::kTrot, 2.5, 20, 0.0, 0.5);
  const EpisodeMetrics m = ComputeMetrics(ticks);
  EXPECT_TRUE(m.survived);
  EXPECT_DOUBLE_EQ(m.gait_match, 1.0);
  EXPECT_FALSE(m.gait_match_aligned);
  EXPECT_NEAR(m.mean_velocity[0], 0.5, 1e-12);
  EXPECT_NEAR(m.mean_error[0], 0.0, 1e-6);
  EXPECT_NEAR(m.rms_error[1], 0.0, 1e-12);
  EXPECT_EQ(m.settle_cycles, -1);
  EXPECT_EQ(m.n_steady_ticks, 850);  // 20 s - 3 s at 50 Hz
}

TEST_F(MetricsTest, AQuarterCyclePhaseErrorHalvesTheMatchUnlessAligned) {
  const auto strict = ComputeMetrics(Episode(Gait::kTrot, 2.5, 20, 0.25, 0.5, true));
  EXPECT_NEAR(strict.gait_match, 0.5, 0.03);
  // A controller without its own clock: the metric aligns the phase per window.
  const auto aligned = ComputeMetrics(Episode(Gait::kTrot, 2.5, 20, 0.25, 0.5, false));
  EXPECT_TRUE(aligned.gait_match_aligned);
  EXPECT_GT(aligned.gait_match, 0.97);
}

TEST_F(MetricsTest, WrongGaitScoresLowEvenWhenAligned) {
  // Contacts of a pronk judged against the trot schedule: two legs of four always disagree.
  auto ticks = Episode(Gait::kPronk, 3, 20, 0.0, 0.5, false);
  for (auto& t : ticks) {
    t.gait = Gait::kTrot;
    t.theta = GaitTheta(Gait::kTrot);
  }
  EXPECT_NEAR(ComputeMetrics(ticks).gait_match, 0.5, 0.02);
}

TEST_F(MetricsTest, VelocityErrorIsMeanAndRmsOverTheSteadyPart) {
  auto ticks = Episode(Gait::kTrot, 3, 10, 0.0, 0.0);
  for (size_t i = 0; i < ticks.size(); ++i)
    ticks[i].lin_vel_body.x() = ticks[i].time < 3.0 ? -5.0 : (i % 2 ? 0.6 : 0.2);  // mean 0.4
  const EpisodeMetrics m = ComputeMetrics(ticks);
  EXPECT_NEAR(m.mean_velocity[0], 0.4, 1e-6);
  EXPECT_NEAR(m.mean_error[0], -0.1, 1e-6);
  EXPECT_NEAR(m.rms_error[0], std::sqrt((0.01 + 0.09) / 2), 1e-6);
}

TEST_F(MetricsTest, AFallEndsSurvivalAndTheSteadyPart) {
  auto ticks = Episode(Gait::kTrot, 3, 10, 0.0, 0.5);
  ticks[400].fallen = true;  // t = 8 s
  for (size_t i = 400; i < ticks.size(); ++i) ticks[i].lin_vel_body.x() = 100;
  const EpisodeMetrics m = ComputeMetrics(ticks);
  EXPECT_FALSE(m.survived);
  EXPECT_NEAR(m.fall_time, 8.0, 1e-9);
  EXPECT_NEAR(m.mean_velocity[0], 0.5, 1e-9);
  EXPECT_EQ(m.n_steady_ticks, 250);
}

TEST_F(MetricsTest, SlipAveragesFootSpeedWhileInContact) {
  auto ticks = Episode(Gait::kPronk, 3, 10, 0.0, 0.5);
  for (auto& t : ticks)
    for (int leg = 0; leg < kNumLegs; ++leg) t.foot_slip[leg] = t.contact[leg] ? 0.02 : 5.0;
  EXPECT_NEAR(ComputeMetrics(ticks).foot_slip, 0.02, 1e-12);
}

TEST_F(MetricsTest, SettlingCountsCyclesUntilContactsFollowTheNewGait) {
  // Trot for 8 s, then the command says bound but the contacts keep trotting for 1 s (3 cycles
  // at 3 Hz) before they bound.
  auto ticks = Episode(Gait::kTrot, 3, 8, 0.0, 0.5);
  auto bound = Episode(Gait::kBound, 3, 8, 0.0, 0.5);
  for (size_t i = 0; i < bound.size(); ++i) {
    TickRecord t = bound[i];
    t.time += 8.0;
    t.clock = std::fmod(ticks.back().clock + (i + 1) * 0.02 * 3, 1.0);
    for (int leg = 0; leg < kNumLegs; ++leg)
      t.contact[leg] = ScheduledStance(i < 50 ? GaitTheta(Gait::kTrot) : t.theta, t.clock, 0.0,
                                       leg, 0.5);
    ticks.push_back(t);
  }
  const EpisodeMetrics m = ComputeMetrics(ticks);
  EXPECT_GT(m.settle_cycles, 2.0);
  EXPECT_LT(m.settle_cycles, 3.5);
  // Never settling is +inf.
  for (size_t i = 400; i < ticks.size(); ++i)
    for (int leg = 0; leg < kNumLegs; ++leg)
      ticks[i].contact[leg] = ScheduledStance(GaitTheta(Gait::kTrot), ticks[i].clock, 0, leg, 0.5);
  EXPECT_TRUE(std::isinf(ComputeMetrics(ticks).settle_cycles));
}

}  // namespace
}  // namespace morphd::eval
