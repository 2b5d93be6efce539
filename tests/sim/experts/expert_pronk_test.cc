#include <gtest/gtest.h>

#include "sim/eval/runner.h"
#include "sim/experts/expert_controller.h"
#include "sim/world/world.h"
#include "tests/sim/experts/uphill_episode.h"
#include "tests/support/log_checked_test.h"

namespace morphd::experts {
namespace {

using ExpertPronkTest = testing::LogCheckedTest;

// Uphill pronk on Stoch 4 (randomised seed 1002, 15 degrees): at 4.206 Hz (11.9 control ticks
// a cycle) its touch-downs drifted 0-5 ticks late and the contact match over 3-6 s was 0.77; on
// a cycle of exactly 12 ticks every hop is the same and it holds the schedule (0.96 measured).
TEST_F(ExpertPronkTest, Stoch4PronksUpFifteenDegreesOnTheSchedule) {
  eval::EpisodeSpec spec = UphillSpec("stoch4", Gait::kPronk, 6.0, 1002);
  ExpertController expert;
  sim::World world(spec.world);
  expert.Reset(spec.world, world.reading());
  const double ticks = 1.0 / (expert.Frequency(Gait::kPronk) * spec.world.options.control_dt);
  EXPECT_NEAR(ticks, 12.0, 1e-6);
  spec.commands[0].gait_frequency = expert.Frequency(Gait::kPronk);
  const eval::EpisodeResult r = eval::RunEpisode(world, expert, spec);
  EXPECT_TRUE(r.metrics.survived) << r.fall_reason << " at " << r.metrics.fall_time << " s";
  EXPECT_NEAR(r.metrics.mean_velocity[0], 0.5, 0.1);
  EXPECT_GT(r.metrics.gait_match, 0.9);
}

}  // namespace
}  // namespace morphd::experts
