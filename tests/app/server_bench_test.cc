// The deadline roofline of `morphd bench server` (app/server_bench.h): the choice among batch
// sizes, and the measurement's batch sizes and units.
#include "app/server_bench.h"
#include "app/server_bench_ladder.h"

#include <gtest/gtest.h>

#include "models/policy.h"

namespace morphd::app {
namespace {

// --min_requests stretches the low-count points only: at 50 Hz, 3,000 requests take 30 s for 2
// robots, 3 s from 20 robots on (--seconds 3).
TEST(PointLengthTest, LowRobotCountsAreStretchedToTheMinimumRequests) {
  const PointLength length{3.0, 3000};
  EXPECT_DOUBLE_EQ(length.Seconds(2, 50), 30.0);
  EXPECT_DOUBLE_EQ(length.Seconds(12, 50), 5.0);
  EXPECT_DOUBLE_EQ(length.Seconds(20, 50), 3.0);
  EXPECT_DOUBLE_EQ(length.Seconds(200, 50), 3.0);
  const PointLength off{3.0, 0};
  EXPECT_DOUBLE_EQ(off.Seconds(2, 50), 3.0);
  EXPECT_DOUBLE_EQ(off.Seconds(0, 50), 3.0);
}

TEST(DeadlineRooflineTest, PicksTheMostRobotsAmongTheSizesWhoseActionFitsTheDeadline) {
  // 32 rows would give the most robots, but one action of them takes longer than 8 ms.
  const std::vector<DeadlinePoint> points = {
      {1, 0.6, 33.3}, {8, 2.4, 66.7}, {16, 4.0, 80.0}, {24, 7.9, 60.8}, {32, 8.1, 90.0}};
  const DeadlineRoofline r = PickDeadlineRoofline(points, 8.0);
  EXPECT_EQ(r.rows, 16);
  EXPECT_DOUBLE_EQ(r.robots, 80.0);
  EXPECT_EQ(r.points.size(), points.size());
  const DeadlineRoofline tight = PickDeadlineRoofline(points, 2.0);
  EXPECT_EQ(tight.rows, 1);
  EXPECT_DOUBLE_EQ(tight.robots, 33.3);
  const DeadlineRoofline none = PickDeadlineRoofline(points, 0.5);
  EXPECT_EQ(none.rows, 0);
  EXPECT_EQ(none.robots, 0);
}

TEST(DeadlineRooflineTest, MeasuresEveryBatchSizeUpToTheLargest) {
  proto::ModelArchitecture arch;
  arch.set_mlp_width(32);
  arch.set_mlp_layers(3);
  const auto policy = models::Policy::CreateRandom(arch, 7);
  const models::SampleOptions opts;  // DDPM, every step
  const DeadlineRoofline r = MeasureDeadlineRoofline(*policy, opts, 12, 1e9, 0.02);
  const std::vector<int> want_rows = {1, 2, 3, 4, 6, 8, 12};
  ASSERT_EQ(r.points.size(), want_rows.size());
  double best = 0;
  for (size_t i = 0; i < r.points.size(); ++i) {
    const DeadlinePoint& p = r.points[i];
    EXPECT_EQ(p.rows, want_rows[i]);
    EXPECT_GT(p.action_ms, 0);
    EXPECT_NEAR(p.robots, p.rows / (p.action_ms / 1000.0) / 50.0, 1e-6 * p.robots);  // at 50 Hz
    best = std::max(best, p.robots);
  }
  EXPECT_DOUBLE_EQ(r.robots, best);  // no deadline to speak of: the best size counts
  EXPECT_EQ(MeasureDeadlineRoofline(*policy, opts, 2, 0.0, 0.01).rows, 0);
}

}  // namespace
}  // namespace morphd::app
