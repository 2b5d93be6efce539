#include "sim/world/realtime_runner.h"

#include <gtest/gtest.h>

#include <thread>

#include "tests/support/log_checked_test.h"

namespace morphd::sim {
namespace {

using RealTimeRunnerTest = testing::LogCheckedTest;


// At 5x speed, 0.5 s of simulated time takes at least ~0.1 s of wall time: the runner paces
// instead of running as fast as it can.
TEST_F(RealTimeRunnerTest, PacesOnTheWallClock) {
  EpisodeConfig ep;
  ep.robot = LoadRobot("go1");
  World w(ep);
  RealTimeRunner runner(&w, 5.0);
  const auto st = runner.Run(0.5, [](const SensorReading&) { return obs::Action{}; });
  EXPECT_EQ(st.ticks, 25);
  EXPECT_NEAR(st.sim_s, 0.5, 1e-9);
  EXPECT_GE(st.wall_s, 0.5 / 5.0 - 0.021);  // the last tick's period need not be waited out
  EXPECT_GT(st.mean_tick_s, 0);
}

// A controller that takes longer than the period causes overruns, which are counted, and the
// schedule skips the lost periods instead of bursting.
TEST_F(RealTimeRunnerTest, CountsOverrunsAndSkips) {
  EpisodeConfig ep;
  ep.robot = LoadRobot("go1");
  World w(ep);
  RealTimeRunner runner(&w, 1.0);
  int k = 0;
  const auto st = runner.Run(0.2, [&](const SensorReading&) {
    if (k++ == 3) std::this_thread::sleep_for(std::chrono::milliseconds(65));
    return obs::Action{};
  });
  EXPECT_EQ(st.ticks, 10);
  EXPECT_GE(st.overruns, 1);
  EXPECT_GE(st.skipped, 3);  // 65 ms + a step lose at least three 20 ms periods
  EXPECT_GE(st.max_tick_s, 0.065);
  EXPECT_GE(st.wall_s, 0.2 + 0.06 - 0.021);
}

TEST_F(RealTimeRunnerTest, StopsOnRequestAndRefusesBadSpeed) {
  EpisodeConfig ep;
  ep.robot = LoadRobot("go1");
  World w(ep);
  RealTimeRunner runner(&w, 4.0);
  const auto st = runner.Run(10.0, [&](const SensorReading& r) {
    if (r.time >= 0.1 - 1e-9) runner.stop();
    return obs::Action{};
  });
  EXPECT_LE(st.ticks, 7);
  EXPECT_THROW(RealTimeRunner(&w, 0.0), std::invalid_argument);
  EXPECT_THROW(RealTimeRunner(nullptr, 1.0), std::invalid_argument);
}

}  // namespace
}  // namespace morphd::sim
