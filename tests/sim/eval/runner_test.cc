#include "sim/eval/runner.h"

#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "sim/eval/table.h"
#include "sim/world/world.h"
#include "tests/support/log_checked_test.h"

namespace morphd::eval {
namespace {

using RunnerTest = testing::LogCheckedTest;

// Holds the default posture and records what it was given.
class Recorder : public Controller {
 public:
  std::string name() const override { return "recorder"; }
  void Reset(const sim::EpisodeConfig& config, const sim::SensorReading&) override {
    ++resets;
    slopes.push_back(config.slope_deg);
  }
  obs::Action Act(const sim::SensorReading& r, const obs::PolicyInput& in,
                  const Command& c) override {
    inputs.push_back(in);
    readings.push_back(r);
    commands.push_back(c);
    obs::Action a{};
    a[0] = 0.001f * static_cast<float>(inputs.size());  // a recognisable action sequence
    return a;
  }
  bool PdGains(JointArray* kp, JointArray* kd) const override {
    if (!stiff) return false;
    kp->fill(200.0);
    kd->fill(4.0);
    return true;
  }
  int resets = 0;
  bool stiff = false;
  std::vector<obs::PolicyInput> inputs;
  std::vector<sim::SensorReading> readings;
  std::vector<Command> commands;
  std::vector<double> slopes;  // of each episode, from Reset
};

EpisodeSpec Standing(double seconds) {
  EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot("go1");
  spec.duration_s = seconds;
  CommandSegment a;
  a.command.velocity = {0.3f, 0.f, 0.f};
  a.command.gait = Gait::kTrot;
  a.command.theta = GaitTheta(Gait::kTrot);
  CommandSegment b = a;
  b.start_s = 0.5;
  b.command.gait = Gait::kPace;
  b.command.theta = GaitTheta(Gait::kPace);
  b.gait_frequency = 4;
  spec.commands = {a, b};
  return spec;
}

TEST_F(RunnerTest, BuildsThePolicyInputFromTheReadingsAndActions) {
  EpisodeSpec spec = Standing(1.0);
  sim::World world(spec.world);
  Recorder c;
  const EpisodeResult r = RunEpisode(world, c, spec);
  EXPECT_EQ(c.resets, 1);
  ASSERT_EQ(r.n_ticks, 50);
  ASSERT_EQ(c.inputs.size(), 50u);
  EXPECT_TRUE(r.metrics.survived);
  EXPECT_TRUE(r.metrics.gait_match_aligned);  // the recorder has no clock of its own
  const auto profile = ProfileVector(spec.world.robot.profile());
  for (size_t t = 0; t < c.inputs.size(); ++t) {
    const auto& in = c.inputs[t];
    EXPECT_EQ(in.profile, profile);
    EXPECT_EQ(in.command, c.commands[t].velocity);
    EXPECT_EQ(in.gait, GaitTheta(t < 25 ? Gait::kTrot : Gait::kPace)) << t;
    // Newest history step = this tick's reading; its last action = the previous tick's action.
    const float* s = in.history.data() + 3 * obs::kStepDim;
    EXPECT_EQ(s[obs::kGravity + 2], c.readings[t].step.gravity[2]);
    EXPECT_EQ(s[obs::kJointPos + 4], c.readings[t].step.joint_pos_rel[4]);
    EXPECT_FLOAT_EQ(s[obs::kLastAction], t == 0 ? 0.f : 0.001f * t);
    EXPECT_FLOAT_EQ(s[obs::kPrevAction], t < 2 ? 0.f : 0.001f * (t - 1));
  }
  EXPECT_EQ(r.ticks[30].gait, Gait::kPace);
  EXPECT_EQ(r.ticks[30].gait_frequency, 4);
}

TEST_F(RunnerTest, AppliesTheControllersPdGainsAndTheCallbackCanStop) {
  EpisodeSpec spec = Standing(1.0);
  sim::World world(spec.world);
  Recorder soft;
  const EpisodeResult a = RunEpisode(world, soft, spec);
  Recorder stiff;
  stiff.stiff = true;
  int calls = 0;
  const EpisodeResult b = RunEpisode(world, stiff, spec, [&](auto&&...) { return ++calls < 40; });
  EXPECT_EQ(calls, 40);
  EXPECT_EQ(b.n_ticks, 40);
  // Stiffer joints hold the trunk higher (less sag) at the same targets.
  EXPECT_GT(b.ticks.back().base_height, a.ticks[39].base_height);
}

TEST_F(RunnerTest, RefusesAnEmptyCommandList) {
  EpisodeSpec spec = Standing(1.0);
  spec.commands.clear();
  sim::World world(spec.world);
  Recorder c;
  EXPECT_THROW(RunEpisode(world, c, spec), std::invalid_argument);
}

TEST_F(RunnerTest, TableRecordsEachEpisodesSeedRandomisationAndOutcome) {
  proto::EvalConfig config;
  config.set_robots("go1");
  config.set_gaits("trot");
  config.set_cases("flat");
  config.set_seeds(3);
  config.set_duration(4);  // the shortest the table accepts
  config.set_workers(2);
  TableResult t = EvaluateTable(
      config, [] { return std::make_unique<Recorder>(); },
      [](const std::string&, Gait, double) { return 2.0; });
  ASSERT_EQ(t.cells.size(), 1u);
  EXPECT_TRUE(t.model.empty());  // the table does not know what it ran; the caller names it
  t.model = "morphdloco-0123456789ab";
  const CellResult& c = t.cells[0];
  ASSERT_EQ(c.episodes.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const EpisodeSummary& e = c.episodes[i];
    EXPECT_EQ(e.seed, config.seed() + i);  // in seed order, whichever worker finished first
    EXPECT_GE(e.ground_friction, 0.4);
    EXPECT_LE(e.ground_friction, 1.0);
    EXPECT_EQ(e.survived, e.fall_reason.empty());
  }
  // Randomised: the seeds drew different worlds.
  EXPECT_NE(c.episodes[0].ground_friction, c.episodes[1].ground_friction);
  int survived = 0;
  for (const auto& e : c.episodes) survived += e.survived;
  EXPECT_EQ(survived, c.survived);
  // The JSON reads back as its schema (proto/results.proto), the episodes in seed order.
  proto::EvalTable back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(TableJson(t, config), &back).ok());
  ASSERT_EQ(back.cells_size(), 1);
  EXPECT_EQ(back.cells(0).case_(), "flat");
  EXPECT_EQ(back.cells(0).survived(), c.survived);
  ASSERT_EQ(back.cells(0).episodes_size(), 3);
  EXPECT_EQ(back.cells(0).episodes(2).seed(), static_cast<double>(config.seed() + 2));
  EXPECT_TRUE(back.cells(0).episodes(2).action_rms().has_null_value());  // not measured
  // The run names its seed block and the model it evaluated (a figure says which model made it).
  EXPECT_EQ(back.first_seed(), static_cast<double>(config.seed()));
  EXPECT_EQ(back.seeds(), 3);
  EXPECT_EQ(back.model(), "morphdloco-0123456789ab");
  EXPECT_EQ(back.sampler(), "");  // not a policy run: no sampler named
  // A policy run names how it sampled, warm start included.
  proto::EvalConfig policy = config;
  policy.set_controller("policy");
  policy.set_sampler("ddim");
  policy.set_steps(10);
  policy.set_warm_start_steps(7);
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(TableJson(t, policy), &back).ok());
  EXPECT_EQ(back.sampler(), "ddim");
  EXPECT_EQ(back.steps(), 10);
  EXPECT_EQ(back.warm_start_steps(), 7);
  EXPECT_EQ(back.action_noise(), 0);
  // A run under the collection's execution says so, in the JSON and the text's header.
  proto::EvalConfig perturbed = config;
  perturbed.set_action_noise(0.02);
  perturbed.set_hold_probability(0.05);
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(TableJson(t, perturbed), &back).ok());
  EXPECT_DOUBLE_EQ(back.action_noise(), 0.02);
  EXPECT_DOUBLE_EQ(back.hold_probability(), 0.05);
  EXPECT_NE(TableText(t, perturbed).find("executed with action noise 0.02 rad and held ticks 0.05"),
            std::string::npos)
      << TableText(t, perturbed);
  EXPECT_EQ(TableText(t, config).find("executed with"), std::string::npos);
}

TEST_F(RunnerTest, DownhillDescendsAndCombinedCommandsEveryAxisAndChecksEach) {
  proto::EvalConfig config;
  config.set_robots("go1");
  config.set_gaits("trot");
  config.set_cases("downhill,combined");
  config.set_seeds(1);
  config.set_duration(4);
  config.set_workers(1);
  config.set_randomize(false);
  // The table owns (and ends) its workers' controllers: each leaves what it saw here.
  struct Keeper : Recorder {
    explicit Keeper(std::vector<Recorder>* out) : out(out) {}
    ~Keeper() override { out->push_back(*this); }
    std::vector<Recorder>* out;
  };
  std::vector<Recorder> made;
  const TableResult t = EvaluateTable(
      config, [&] { return std::make_unique<Keeper>(&made); },
      [](const std::string&, Gait, double) { return 2.0; });
  ASSERT_EQ(t.cells.size(), 2u);
  const CellResult& down = t.cells[0];
  const CellResult& both = t.cells[1];
  EXPECT_EQ(down.case_name, "downhill");
  EXPECT_DOUBLE_EQ(down.slope_deg, -config.slope());
  EXPECT_EQ(CaseLabel(down), "downhill15");
  EXPECT_EQ(both.case_name, "combined");
  EXPECT_DOUBLE_EQ(both.slope_deg, 0.0);
  EXPECT_DOUBLE_EQ(both.command3[0], config.vx());
  EXPECT_DOUBLE_EQ(both.command3[1], config.combined_vy());
  EXPECT_DOUBLE_EQ(both.command3[2], config.wz());
  // One worker ran both episodes: downhill first (a descending world), then the combined command.
  ASSERT_EQ(made.size(), 1u);
  const Recorder& r = made[0];
  ASSERT_EQ(r.slopes.size(), 2u);
  EXPECT_DOUBLE_EQ(r.slopes[0], -config.slope());
  EXPECT_DOUBLE_EQ(r.slopes[1], 0.0);
  const Command& last = r.commands.back();
  EXPECT_FLOAT_EQ(last.velocity[0], static_cast<float>(config.vx()));
  EXPECT_FLOAT_EQ(last.velocity[1], static_cast<float>(config.combined_vy()));
  EXPECT_FLOAT_EQ(last.velocity[2], static_cast<float>(config.wz()));
  EXPECT_FLOAT_EQ(r.commands.front().velocity[1], 0.f);  // downhill commands vx only
  // A controller that stands still tracks none of the three axes: each is named as failing.
  EXPECT_FALSE(both.pass);
  EXPECT_NE(both.why.find("vx error"), std::string::npos) << both.why;
  EXPECT_NE(both.why.find("vy error"), std::string::npos) << both.why;
  EXPECT_NE(both.why.find("wz error"), std::string::npos) << both.why;
  proto::EvalTable back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(TableJson(t, config), &back).ok());
  ASSERT_EQ(back.cells(1).command_xyz_size(), 3);
  EXPECT_DOUBLE_EQ(back.cells(1).command_xyz(1), config.combined_vy());
  ASSERT_EQ(back.cells(1).mean_velocity_xyz_size(), 3);
}

TEST_F(RunnerTest, TableRefusesAnUnknownCaseNamingIt) {
  proto::EvalConfig config;
  config.set_robots("go1");
  config.set_cases("flat,uphil");
  try {
    EvaluateTable(config, [] { return std::make_unique<Recorder>(); },
                  [](const std::string&, Gait, double) { return 2.0; });
    FAIL() << "no error for an unknown case";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("'uphil'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("downhill"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace morphd::eval
