#include "sim/experts/expert_controller.h"

#include <gtest/gtest.h>

#include <cmath>

#include "proto/textproto.h"
#include "sim/eval/runner.h"
#include "sim/world/world.h"
#include "tests/sim/experts/uphill_episode.h"
#include "tests/support/log_checked_test.h"

namespace morphd::experts {
namespace {

using ExpertControllerTest = testing::LogCheckedTest;

TEST_F(ExpertControllerTest, OverridesApplyByRobotGaitAndTerrainInOrder) {
  proto::ExpertConfig c;
  ParseTextProto(R"pb(
    defaults { frequency: 3 swing_height: 0.1 }
    bound { frequency: 5 }
    overrides { robot: "stoch5" gait: "bound" params { frequency: 4.5 } }
    overrides { robot: "stoch5" gait: "bound" terrain: "slope" params { frequency: 4 } }
    overrides { robot: "" gait: "" terrain: "flat" params { swing_height: 0.2 } }
  )pb", "test", &c);
  EXPECT_EQ(ResolveParams(c, "go1", Gait::kTrot, 0).frequency(), 3);
  EXPECT_EQ(ResolveParams(c, "go1", Gait::kBound, 0).frequency(), 5);
  EXPECT_EQ(ResolveParams(c, "stoch5", Gait::kBound, 0).frequency(), 4.5);
  EXPECT_EQ(ResolveParams(c, "stoch5", Gait::kBound, 15).frequency(), 4);
  EXPECT_EQ(ResolveParams(c, "go1", Gait::kTrot, 0).swing_height(), 0.2);
  EXPECT_EQ(ResolveParams(c, "go1", Gait::kTrot, 15).swing_height(), 0.1);
}

// description_gains: every cell at the description's PD gains, whatever the tuning scales.
TEST_F(ExpertControllerTest, DescriptionGainsOverrideEveryStiffnessScale) {
  proto::ExpertConfig c = DefaultExpertConfig();
  EXPECT_NE(ResolveParams(c, "go1", Gait::kBound, 15).kp_scale(), 1.0);  // the shipped tuning
  EXPECT_NE(ResolveParams(c, "stoch4", Gait::kBound, 15).kp_scale(), 1.0);
  c.set_description_gains(true);
  for (const char* robot : {"go1", "stoch4", "stoch5"})
    for (Gait g : {Gait::kTrot, Gait::kPronk, Gait::kBound, Gait::kPace})
      for (double slope : {0.0, 15.0}) EXPECT_EQ(ResolveParams(c, robot, g, slope).kp_scale(), 1.0);
  ExpertController expert(c);
  sim::EpisodeConfig cfg;
  cfg.robot = sim::LoadRobot("go1");
  cfg.slope_deg = 15;
  sim::World world(cfg);
  expert.Reset(cfg, world.reading());
  eval::Command cmd;
  cmd.gait = Gait::kBound;
  cmd.theta = GaitTheta(Gait::kBound);
  expert.Act(world.reading(), obs::PolicyInput{}, cmd);
  JointArray kp{}, kd{};
  EXPECT_FALSE(expert.PdGains(&kp, &kd));  // the runner keeps the description's gains
}

// gain_equivalent_targets: the joints keep the description's gains, and each target is the one
// that gives, at the tick's measured state, the PD torque the scaled gains would have given.
TEST_F(ExpertControllerTest, GainEquivalentTargetsGiveTheScaledTorqueAtTheDescriptionsGains) {
  for (const char* robot : {"go1", "stoch4"}) {
    proto::ExpertConfig scaled = DefaultExpertConfig();
    EXPECT_TRUE(scaled.gain_equivalent_targets()) << "the shipped expert converts";
    scaled.set_gain_equivalent_targets(false);
    ASSERT_LT(ResolveParams(scaled, robot, Gait::kBound, 15).kp_scale(), 1.0) << robot;
    proto::ExpertConfig equivalent = scaled;
    equivalent.set_gain_equivalent_targets(true);
    sim::EpisodeConfig cfg;
    cfg.robot = sim::LoadRobot(robot);
    cfg.slope_deg = 15;
    sim::World world(cfg);
    ExpertController a(scaled), b(equivalent);
    a.Reset(cfg, world.reading());
    b.Reset(cfg, world.reading());
    eval::Command cmd;
    cmd.velocity = {0.5f, 0.f, 0.f};
    cmd.gait = Gait::kBound;
    cmd.theta = GaitTheta(Gait::kBound);
    JointArray kp_s{}, kd_s{}, kp{}, kd{};
    const JointArray kp_d = JointKp(cfg.robot), kd_d = JointKd(cfg.robot);
    const JointArray q0 = DefaultJointAngles(cfg.robot), lo = JointLower(cfg.robot),
                     hi = JointUpper(cfg.robot);
    int converted = 0;
    // Several ticks of the scaled expert in control, so joints move (dq != 0).
    for (int tick = 0; tick < 25; ++tick) {
      const sim::SensorReading r = world.reading();
      const obs::Action as = a.Act(r, obs::PolicyInput{}, cmd);
      const obs::Action ae = b.Act(r, obs::PolicyInput{}, cmd);
      ASSERT_TRUE(a.PdGains(&kp_s, &kd_s));
      ASSERT_FALSE(b.PdGains(&kp, &kd)) << "the equivalent expert keeps the description's gains";
      for (int j = 0; j < kNumJoints; ++j) {
        const double tau_scaled = kp_s[j] * (q0[j] + as[j] - r.q[j]) - kd_s[j] * r.qd[j];
        const double tau_equiv = kp_d[j] * (q0[j] + ae[j] - r.q[j]) - kd_d[j] * r.qd[j];
        const bool at_limit = q0[j] + ae[j] <= lo[j] + 1e-5 || q0[j] + ae[j] >= hi[j] - 1e-5;
        if (!at_limit) {
          EXPECT_NEAR(tau_equiv, tau_scaled, 1e-3 * (1 + std::abs(tau_scaled)))
              << robot << " joint " << j;
        }
        converted += std::abs(ae[j] - as[j]) > 1e-4;
      }
      world.SetPdGains(kp_s, kd_s);
      world.Step(as);
    }
    EXPECT_GT(converted, 25) << robot << ": the targets were converted";
  }
}

// The observation's trunk-velocity estimate (proto/leg_kinematics.h TrunkVelocityEstimator on the
// simulator's foot loads, in every SensorReading's step; layout 3 puts it in the history) against
// the simulator's true trunk velocity, under the expert walking at 0.5 m/s (no domain
// randomisation: deterministic), from 1.5 s to 5 s: per tick, and averaged over the policy's
// 4-tick history. Measured with the contact rule of 2026-12-18 evening (a foot over 40 % of the
// weight, or a stance of three or four feet over 15 %; 4-tick rms, bias): Go1 trot 0.016, -0.003;
// Go1 bound 0.074, -0.038; Stoch 4 trot up 15 degrees 0.029, -0.009; Stoch 4 pace up 0.030,
// +0.010; Stoch 4 bound up 0.135, -0.062; Stoch 5 pronk 0.065, +0.028; Stoch 5 bound 0.106,
// -0.015. The rule before (every foot over 5 %): 0.016, 0.211, 0.035, 0.061, 0.082, 0.274, 0.240
// (models/policies/README.md, "v10 candidates"). Each case's bound is its measured figure plus
// about a third, so a change that degrades the estimate fails. Stoch 4 pace up moved to 0.041,
// -0.006 (bound 0.040 -> 0.055) with the expert's retune of 2026-12-25 (a trunk 13 % lower, the
// nose 0.9 degrees up: sim/experts/results/stoch4_pace_slope_search/), the estimator unchanged:
// a different motion, not a worse estimate of the same one.
TEST_F(ExpertControllerTest, ObservationVelocityEstimateTracksTheTrueVelocity) {
  struct Case { const char* robot; Gait gait; double slope, bound; };
  for (const Case& c : {Case{"go1", Gait::kTrot, 0, 0.022}, Case{"go1", Gait::kBound, 0, 0.10},
                        Case{"stoch4", Gait::kTrot, 15, 0.039}, Case{"stoch4", Gait::kPace, 15, 0.055},
                        Case{"stoch4", Gait::kBound, 15, 0.18}, Case{"stoch5", Gait::kPronk, 0, 0.087},
                        Case{"stoch5", Gait::kBound, 0, 0.14}}) {
    sim::EpisodeConfig cfg;
    cfg.robot = sim::LoadRobot(c.robot);
    cfg.slope_deg = c.slope;
    sim::World world(cfg);
    ExpertController expert;
    expert.Reset(cfg, world.reading());
    JointArray kp{}, kd{};
    if (expert.PdGains(&kp, &kd)) world.SetPdGains(kp, kd);
    eval::Command cmd;
    cmd.velocity = {0.5f, 0.f, 0.f};
    cmd.gait = c.gait;
    cmd.theta = GaitTheta(c.gait);
    std::vector<double> est, truth;
    for (int tick = 0; tick < 250; ++tick) {
      const sim::SensorReading r = world.reading();
      ASSERT_FALSE(r.fallen) << c.robot;
      if (tick >= 75) {
        est.push_back(r.step.lin_vel[0]);
        truth.push_back(r.base_lin_vel_body.x());
      }
      world.Step(expert.Act(r, obs::PolicyInput{}, cmd));
    }
    double se1 = 0, se4 = 0, mean_err = 0;
    int n4 = 0;
    for (size_t i = 0; i < est.size(); ++i) {
      se1 += (est[i] - truth[i]) * (est[i] - truth[i]);
      mean_err += est[i] - truth[i];
      if (i >= 3) {
        double e = 0, t = 0;
        for (size_t k = i - 3; k <= i; ++k) e += est[k] / 4, t += truth[k] / 4;
        se4 += (e - t) * (e - t);
        ++n4;
      }
    }
    const double rms1 = std::sqrt(se1 / est.size()), rms4 = std::sqrt(se4 / n4);
    std::printf("%s %s %.0f deg: per tick rms %.3f m/s, 4-tick mean rms %.3f, bias %+.3f\n", c.robot,
                std::string(GaitName(c.gait)).c_str(), c.slope, rms1, rms4, mean_err / est.size());
    EXPECT_LT(rms4, c.bound) << c.robot << " " << GaitName(c.gait);
  }
}

TEST_F(ExpertControllerTest, ShippedConfigSetsEveryParameterForEveryCell) {
  const proto::ExpertConfig c = DefaultExpertConfig();
  const auto* d = proto::ExpertGaitParams::descriptor();
  for (const char* robot : {"go1", "stoch4", "stoch5"})
    for (int g = 0; g < kNumGaits; ++g)
      for (double slope : {0.0, 15.0}) {
        const auto p = ResolveParams(c, robot, static_cast<Gait>(g), slope);
        for (int f = 0; f < d->field_count(); ++f)
          EXPECT_TRUE(p.GetReflection()->HasField(p, d->field(f)))
              << robot << " " << GaitName(static_cast<Gait>(g)) << " lacks " << d->field(f)->name();
        EXPECT_GT(p.frequency(), 0.5);
      }
}

// Go1 trotting at 0.5 m/s on flat ground for 4 s (the steady part the last 2 s), at `expert`'s
// trot frequency for Go1 (the expert is reset to that world).
eval::EpisodeSpec Go1FlatTrotSpec(ExpertController& expert) {
  eval::EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot("go1");
  spec.duration_s = 4.0;
  spec.metrics.steady_after_s = 2.0;
  eval::CommandSegment seg;
  seg.command.velocity = {0.5f, 0.f, 0.f};
  seg.command.gait = Gait::kTrot;
  seg.command.theta = GaitTheta(Gait::kTrot);
  expert.Reset(spec.world, sim::World(spec.world).reading());
  seg.gait_frequency = expert.Frequency(Gait::kTrot);
  spec.commands.push_back(seg);
  return spec;
}

// Go1 trotting at 0.5 m/s on flat ground for 4 s: it must stay up, get close to the speed and
// follow the trot schedule most of the time (the full figures are `morphd eval`'s job).
TEST_F(ExpertControllerTest, Go1TrotsForwardOnFlatGround) {
  ExpertController expert;
  eval::EpisodeSpec spec = Go1FlatTrotSpec(expert);
  sim::World world(spec.world);
  const eval::EpisodeResult r = eval::RunEpisode(world, expert, spec);
  EXPECT_TRUE(r.metrics.survived) << r.fall_reason;
  EXPECT_NEAR(r.metrics.mean_velocity[0], 0.5, 0.15);
  EXPECT_GT(r.metrics.gait_match, 0.8);
  EXPECT_FALSE(r.metrics.gait_match_aligned);  // measured against the expert's own clock
  // Standing still is a different behaviour: the same controller with a zero command stays put.
  spec.commands[0].command.velocity = {0.f, 0.f, 0.f};
  const eval::EpisodeResult still = eval::RunEpisode(world, expert, spec);
  EXPECT_TRUE(still.metrics.survived);
  EXPECT_LT(std::abs(still.metrics.mean_velocity[0]), 0.1);
}

// The velocity integral does much of the walking (with it off, Go1 trots at 0.23 m/s for 0.5 on
// flat ground; sim/experts/results/velocity_integral/): velocity_feedforward scales the command
// in the stance sweep, so with the integral off a larger feedforward must walk faster.
TEST_F(ExpertControllerTest, VelocityFeedforwardScalesTheStanceSweep) {
  auto trot = [](double feedforward) {
    proto::ExpertConfig c = DefaultExpertConfig();
    auto* o = c.add_overrides();
    o->set_robot("go1");
    o->mutable_params()->set_velocity_integral_gain(0);
    o->mutable_params()->set_velocity_feedforward(feedforward);
    ExpertController expert(c);
    const eval::EpisodeSpec spec = Go1FlatTrotSpec(expert);
    sim::World world(spec.world);
    const eval::EpisodeResult r = eval::RunEpisode(world, expert, spec);
    EXPECT_TRUE(r.metrics.survived) << "feedforward " << feedforward << ": " << r.fall_reason;
    return r.metrics.mean_velocity[0];
  };
  const double plain = trot(1.0), doubled = trot(2.0);
  EXPECT_LT(plain, 0.4);  // the integral's share is missing
  EXPECT_GT(doubled, plain + 0.1) << "plain " << plain;
}

// A gait change keeps the clock running, except that a gait whose cycle is a whole number of
// control ticks (pace: 10 at 5 Hz) gets its clock snapped onto the tick grid, so its stance and
// swing boundaries fall on ticks as they do when it starts from rest.
TEST_F(ExpertControllerTest, GaitChangeSnapsAWholeTickCycleOntoTheGrid) {
  sim::EpisodeConfig cfg;
  cfg.robot = sim::LoadRobot("go1");
  sim::World world(cfg);
  ExpertController expert;
  expert.Reset(cfg, world.reading());
  ASSERT_NEAR(expert.Frequency(Gait::kPace) * cfg.options.control_dt, 0.1, 1e-12);
  ASSERT_NEAR(expert.Frequency(Gait::kTrot), 3.0, 1e-12);
  ASSERT_GT(std::abs(1.0 / (expert.Frequency(Gait::kPronk) * cfg.options.control_dt) -
                     std::round(1.0 / (expert.Frequency(Gait::kPronk) * cfg.options.control_dt))),
            1e-3);
  obs::PolicyInput in;
  const sim::SensorReading r = world.reading();
  auto act = [&](Gait g) {
    eval::Command cmd;
    cmd.gait = g;
    cmd.theta = GaitTheta(g);
    expert.Act(r, in, cmd);
    return *expert.gait_clock();
  };
  for (int i = 0; i < 7; ++i) act(Gait::kTrot);  // clock 7 x 0.06 = 0.42 now
  // Pronk (12.8 ticks a cycle): the clock just continues.
  EXPECT_NEAR(act(Gait::kPronk), 0.42, 1e-9);
  const double before = *expert.gait_clock() + expert.Frequency(Gait::kPronk) * 0.02;  // 0.498
  // Pace: snapped to the nearest tenth of a cycle (0.5), at most half a tick away.
  const double g = act(Gait::kPace);
  EXPECT_NEAR(g, 0.5, 1e-9);
  EXPECT_LE(std::abs(g - before), 0.05 + 1e-9);
  EXPECT_NEAR(act(Gait::kPace), 0.6, 1e-9);  // and runs on the grid
}

// Uphill trot on Stoch 4 with the randomised world of seed 1007 (friction, masses, COM...): it
// fell at 2.2 s from a growing roll-pitch oscillation before the uphill trot got roll-rate
// damping; it must now stay up and keep walking for 4 s.
TEST_F(ExpertControllerTest, Stoch4TrotsUpFifteenDegreesOnAHardRandomisedSeed) {
  const eval::EpisodeSpec spec = UphillSpec("stoch4", Gait::kTrot, 4.0, 1007);
  ExpertController expert;
  sim::World world(spec.world);
  const eval::EpisodeResult r = eval::RunEpisode(world, expert, spec);
  EXPECT_TRUE(r.metrics.survived) << r.fall_reason << " at " << r.metrics.fall_time << " s";
  EXPECT_NEAR(r.metrics.mean_velocity[0], 0.5, 0.15);
}

// Uphill bound: before its per-robot overrides every robot slid back or crawled (fixed world,
// 10 s: Go1 vx 0.11, Stoch 4 0.22, Stoch 5 -0.27 m/s). Each must now climb at the commanded 0.5.
TEST_F(ExpertControllerTest, EveryRobotBoundsUpFifteenDegrees) {
  for (const char* name : {"go1", "stoch4", "stoch5"}) {
    SCOPED_TRACE(name);
    const eval::EpisodeSpec spec = UphillSpec(name, Gait::kBound, 6.0);
    ExpertController expert;
    sim::World world(spec.world);
    const eval::EpisodeResult r = eval::RunEpisode(world, expert, spec);
    EXPECT_TRUE(r.metrics.survived) << r.fall_reason << " at " << r.metrics.fall_time << " s";
    EXPECT_NEAR(r.metrics.mean_velocity[0], 0.5, 0.1);
    EXPECT_GT(r.metrics.gait_match, 0.8);
  }
}

TEST_F(ExpertControllerTest, ActionsAreFiniteAndWithinJointLimits) {
  sim::EpisodeConfig cfg;
  cfg.robot = sim::LoadRobot("stoch5");
  cfg.slope_deg = 15;
  sim::World world(cfg);
  ExpertController expert;
  expert.Reset(cfg, world.reading());
  const JointArray q0 = DefaultJointAngles(cfg.robot), lo = JointLower(cfg.robot),
                   hi = JointUpper(cfg.robot);
  eval::Command cmd;
  cmd.velocity = {0.5f, 0.f, 0.f};
  cmd.gait = Gait::kBound;
  cmd.theta = GaitTheta(Gait::kBound);
  obs::PolicyInput in;
  sim::SensorReading r = world.reading();
  for (int i = 0; i < 50; ++i) {
    const obs::Action a = expert.Act(r, in, cmd);
    for (int j = 0; j < kNumJoints; ++j) {
      ASSERT_TRUE(std::isfinite(a[j]));
      EXPECT_GE(q0[j] + a[j], lo[j] - 1e-5);
      EXPECT_LE(q0[j] + a[j], hi[j] + 1e-5);
    }
    r = world.Step(a);
  }
}

}  // namespace
}  // namespace morphd::experts
