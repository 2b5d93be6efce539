#include "app/eval_cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/textproto.h"
#include "sim/world/world.h"
#include "tests/support/log_checked_test.h"

namespace morphd::app {
namespace {

using ::testing::HasSubstr;

class EvalCliTest : public testing::LogCheckedTest {};

TEST_F(EvalCliTest, RefusesAnUnknownControllerNamingTheKnownOnes) {
  EXPECT_THAT([] { MakeControllerFactory("oracle", ""); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("known: expert, policy")));
}

TEST_F(EvalCliTest, TheExpertFactoryMakesAFreshControllerEachCall) {
  const auto factory = MakeControllerFactory("expert", "");
  const auto a = factory();
  const auto b = factory();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  EXPECT_NE(a.get(), b.get());
  EXPECT_EQ(a->name(), "expert");
}

// --action_noise / --hold_probability: the expert's executed actions perturbed as `morphd
// collect` perturbs them, labelled by the clean expert; out-of-range values are refused.
TEST_F(EvalCliTest, TheExpertRunsPerturbedUnderActionNoise) {
  proto::PlotConfig plot;
  plot.set_duration(3);
  eval::EpisodeSpec spec = PlotEpisodeSpec(plot);  // Go1 trot, 0.5 m/s, seed 1
  spec.metrics.steady_after_s = 1;
  auto run = [&](double noise, double hold) {
    eval::ExecutionOptions exec;
    exec.noise_std = noise;
    exec.hold_probability = hold;
    const auto controller = MakeControllerFactory("expert", "", {}, false, exec)();
    sim::World world(spec.world);
    return eval::RunEpisode(world, *controller, spec).metrics;
  };
  const auto clean = run(0, 0), again = run(0, 0), noisy = run(0.05, 0), held = run(0, 0.3);
  EXPECT_GT(clean.mean_velocity[0], 0.2);
  EXPECT_EQ(clean.mean_velocity[0], again.mean_velocity[0]);  // deterministic
  EXPECT_NE(noisy.mean_velocity[0], clean.mean_velocity[0]);
  EXPECT_NE(held.mean_velocity[0], clean.mean_velocity[0]);
  EXPECT_NE(noisy.mean_velocity[0], held.mean_velocity[0]);

  eval::ExecutionOptions bad;
  bad.hold_probability = 1.0;
  EXPECT_THAT([&] { MakeControllerFactory("expert", "", {}, false, bad); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("--hold_probability must be in [0, 1)")));
  bad = {};
  bad.noise_std = -0.1;
  EXPECT_THAT([&] { MakeControllerFactory("expert", "", {}, false, bad); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("--action_noise must be in [0, 1]")));
}

}  // namespace
}  // namespace morphd::app
