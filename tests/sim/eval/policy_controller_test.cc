#include "sim/eval/policy_controller.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "models/model_file.h"
#include "models/trainer.h"
#include "proto/textproto.h"
#include "sim/eval/runner.h"
#include "sim/world/world.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd::eval {
namespace {

using ::testing::HasSubstr;
using PolicyControllerTest = testing::LogCheckedTest;

// A tiny model trained for two steps on synthetic data, written to a file: the same path a
// shipped model takes (file -> LoadFile -> controller), at a test's cost.
std::string TinyModelFile(bool diffusion) {
  proto::ModelArchitecture a;
  a.set_diffusion(diffusion);
  a.set_gru_hidden(16);
  a.set_mlp_width(64);
  a.set_mlp_layers(4);
  proto::TrainConfig c;
  c.set_batch(64);
  c.set_steps(2);
  c.set_log_every(0);
  models::Trainer t(a, {}, c, models::SyntheticData(300, 1, false));
  t.Run();
  const std::string path =
      morphd::testing::TempPath(diffusion ? "eval_tiny_ddpm.model" : "eval_tiny_bc.model");
  models::SaveModelFile(path, t.Export());
  return path;
}

EpisodeSpec Trot(double seconds) {
  EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot("go1");
  spec.world.seed = 5;
  spec.duration_s = seconds;
  CommandSegment s;
  s.command.velocity = {0.5f, 0.f, 0.f};
  spec.commands = {s};
  return spec;
}

std::vector<obs::Action> RunAndRecord(Controller& c, const EpisodeSpec& spec) {
  sim::World world(spec.world);
  std::vector<obs::Action> actions;
  RunEpisode(world, c, spec,
             [&](const sim::SensorReading&, const obs::PolicyInput&, const Command&,
                 const obs::Action& a, int) {
               actions.push_back(a);
               return true;
             });
  return actions;
}

TEST_F(PolicyControllerTest, DrivesAnEpisodeRepeatablyFromAModelFile) {
  PolicyControllerOptions o;
  o.model_path = TinyModelFile(true);
  o.sampler = models::SamplerKind::kDdim;
  o.steps = 5;
  auto policy = LoadPolicyForEval(o);
  PolicyController a(policy, o), b(policy, o);
  EXPECT_EQ(a.name(), "ddim5");
  const EpisodeSpec spec = Trot(0.4);
  const auto xs = RunAndRecord(a, spec), ys = RunAndRecord(b, spec);
  // An untrained network may tip the robot over within a few ticks; the episode then ends.
  ASSERT_GE(xs.size(), 3u);
  EXPECT_EQ(xs, ys);  // same episode seed, same samples
  EXPECT_EQ(a.non_finite_samples(), 0);
  bool varies = false;
  for (const auto& x : xs)
    for (float v : x) {
      EXPECT_TRUE(std::isfinite(v));
      varies |= v != xs[0][0];
    }
  EXPECT_TRUE(varies);  // actions come from the network, not a constant
  // Another episode seed draws other noise.
  EpisodeSpec other = spec;
  other.world.seed = 6;
  EXPECT_NE(RunAndRecord(a, other), xs);
}

TEST_F(PolicyControllerTest, BehaviourCloningModelIgnoresTheSampler) {
  PolicyControllerOptions o;
  o.model_path = TinyModelFile(false);
  PolicyController c(LoadPolicyForEval(o), o);
  EXPECT_EQ(c.name(), "bc");
  EXPECT_GE(RunAndRecord(c, Trot(0.2)).size(), 1u);
}

TEST_F(PolicyControllerTest, RefusesBadOptionsWithClearErrors) {
  PolicyControllerOptions o;
  EXPECT_THAT([&] { LoadPolicyForEval(o); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("needs --model")));
  o.model_path = morphd::testing::TempPath("no_such.model");
  EXPECT_THAT([&] { LoadPolicyForEval(o); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("no_such.model")));
  o.model_path = TinyModelFile(true);
  o.steps = 10;  // DDPM must run all K = 60 steps
  EXPECT_THAT([&] { LoadPolicyForEval(o); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("--steps: ddpm runs the model's K = 60 steps, got 10")));
  o.sampler = models::SamplerKind::kDdim;
  o.steps = 61;
  EXPECT_THAT([&] { LoadPolicyForEval(o); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("--steps: ddim takes 1..60 steps, got 61")));
  EXPECT_THAT([] { SamplerFromName("euler"); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("unknown sampler 'euler'")));
}

}  // namespace
}  // namespace morphd::eval
