#include "app/eval_cli.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "proto/logging.h"
#include "proto/textproto.h"
#include "sim/eval/labelled_execution.h"
#include "sim/eval/plot.h"
#include "sim/eval/runner.h"
#include "sim/experts/expert_controller.h"
#include "sim/world/world.h"

namespace morphd::app {

using namespace eval;  // NOLINT: this file is the eval verbs' front end

namespace {

proto::ExpertConfig LoadExpertConfig(const std::string& path) {
  // The file is merged over the built-in config (its overrides apply after the built-in ones).
  proto::ExpertConfig c = experts::DefaultExpertConfig();
  if (!path.empty()) LoadTextProtoFile(path, &c);
  return c;
}

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return static_cast<bool>(f);
}

int RunEval(const std::vector<std::string>& args) {
  proto::EvalConfig config;
  const cli::VerbUsage usage{"eval", "[--config file.txtpb] [flags]",
                             "  Runs the evaluation table (robot x gait x case, randomised seeds) "
                             "and prints it;\n  --json writes it too.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &config)) return *rc;
  try {
    const auto factory =
        MakeControllerFactory(config.controller(), config.expert_config(), PolicyOptions(config),
                              config.action_error(), ExecutionOf(config));
    TableResult t = EvaluateTable(config, factory, MakeFrequencyFn(config.expert_config()));
    if (config.controller() == "policy" || config.action_error())
      t.model = LoadPolicyForEval(PolicyOptions(config))->identity();  // named in the JSON
    std::printf("%s", TableText(t, config).c_str());
    if (!config.json().empty()) {
      if (!WriteFile(config.json(), TableJson(t, config))) {
        std::fprintf(stderr, "morphd eval: cannot write %s\n", config.json().c_str());
        return 1;
      }
      std::printf("wrote %s\n", config.json().c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd eval: %s\n", e.what());
    return 1;
  }
  return 0;
}

int RunPlot(const std::vector<std::string>& args) {
  proto::PlotConfig config;
  const cli::VerbUsage usage{"plot", "[flags]",
                             "  Runs one episode and writes <out>_velocity.svg (velocity tracking) "
                             "and\n  <out>_contacts.svg (foot contacts).\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &config)) return *rc;
  try {
    const EpisodeSpec spec = PlotEpisodeSpec(config);
    auto controller = MakeControllerFactory(config.controller(), config.expert_config(),
                                            PolicyOptions(config))();
    sim::World world(spec.world);
    const EpisodeResult r = RunEpisode(world, *controller, spec);
    const auto& m = r.metrics;
    const std::string title = fmt::format(
        "{} {} {} slope {:.0f} deg, seed {}: vx {:.2f} vy {:.2f} wz {:.2f}, match {:.2f}{}",
        config.controller(), config.robot(), config.gaits(), config.slope(), config.seed(),
        m.mean_velocity[0], m.mean_velocity[1], m.mean_velocity[2], m.gait_match,
        m.survived ? "" : fmt::format(", FELL at {:.1f} s", m.fall_time));
    const std::string v = config.out() + "_velocity.svg", c = config.out() + "_contacts.svg";
    if (!WriteFile(v, VelocitySvg(r.ticks, title)) || !WriteFile(c, ContactSvg(r.ticks, title))) {
      std::fprintf(stderr, "morphd plot: cannot write %s\n", v.c_str());
      return 1;
    }
    std::printf("%s\nwrote %s and %s\n", title.c_str(), v.c_str(), c.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd plot: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

template <typename Config>
PolicyControllerOptions PolicyOptions(const Config& c) {
  PolicyControllerOptions o;
  o.model_path = c.model();
  o.sampler = SamplerFromName(c.sampler());
  o.steps = c.steps();
  o.eta = static_cast<float>(c.eta());
  o.warm_start_steps = c.warm_start_steps();
  return o;
}
template PolicyControllerOptions PolicyOptions(const proto::EvalConfig&);
template PolicyControllerOptions PolicyOptions(const proto::PlotConfig&);

ExecutionOptions ExecutionOf(const proto::EvalConfig& config) {
  ExecutionOptions o;
  o.noise_std = config.action_noise();
  o.hold_probability = config.hold_probability();
  o.seed = config.seed();
  return o;
}

EpisodeSpec PlotEpisodeSpec(const proto::PlotConfig& config) {
  EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot(config.robot());
  spec.world.slope_deg = config.slope();
  spec.world.seed = config.seed();
  spec.world.randomize = config.randomize();
  if (!config.pushes()) spec.world.ranges.push_probability = 0.0;  // as morphd eval
  spec.duration_s = config.duration();
  const auto frequency = MakeFrequencyFn(config.expert_config());
  double start = 0;
  for (const std::string& name : cli::SplitList(config.gaits())) {
    const auto g = GaitFromName(name);
    if (!g) throw ConfigError("--gaits: unknown gait '" + name + "'");
    CommandSegment s;
    s.start_s = start;
    s.command.gait = *g;
    s.command.theta = GaitTheta(*g);
    s.command.velocity = {static_cast<float>(config.vx()), static_cast<float>(config.vy()),
                          static_cast<float>(config.wz())};
    s.gait_frequency = frequency(config.robot(), *g, config.slope());
    spec.commands.push_back(s);
    start += config.switch_s();
  }
  if (spec.commands.empty()) throw ConfigError("--gaits is empty");
  return spec;
}

ControllerFactory MakeControllerFactory(const std::string& name, const std::string& expert_config,
                                        const PolicyControllerOptions& policy, bool action_error,
                                        const ExecutionOptions& execution) {
  const bool perturbed = execution.noise_std != 0 || execution.hold_probability != 0;
  if (!(execution.noise_std >= 0 && execution.noise_std <= 1))
    throw ConfigError(fmt::format("--action_noise must be in [0, 1] rad, not {}", execution.noise_std));
  if (!(execution.hold_probability >= 0 && execution.hold_probability < 1))
    throw ConfigError(
        fmt::format("--hold_probability must be in [0, 1), not {}", execution.hold_probability));
  if (action_error || perturbed) {
    // The expert labels every tick (its clock and integral advancing as if in control); the
    // world executes the policy (controller policy) or the expert, perturbed as `execution` says.
    // With a policy present its action error against the label is measured too.
    if (name != "expert" && name != "policy")
      throw ConfigError("--controller: unknown controller '" + name + "' (known: expert, policy)");
    const proto::ExpertConfig c = LoadExpertConfig(expert_config);
    std::shared_ptr<const models::Policy> loaded;
    if (action_error || name == "policy") loaded = LoadPolicyForEval(policy);
    ExecutionOptions exec = execution;
    exec.learner_fraction = name == "policy" ? 1.0 : 0.0;
    return [c, loaded, policy, exec] {
      return std::make_unique<LabelledExecution>(
          std::make_unique<experts::ExpertController>(c),
          loaded ? std::make_unique<PolicyController>(loaded, policy) : nullptr, exec);
    };
  }
  if (name == "expert") {
    const proto::ExpertConfig c = LoadExpertConfig(expert_config);
    return [c] { return std::make_unique<experts::ExpertController>(c); };
  }
  if (name == "policy") {
    auto loaded = LoadPolicyForEval(policy);
    return [loaded, policy] { return std::make_unique<PolicyController>(loaded, policy); };
  }
  throw ConfigError("--controller: unknown controller '" + name + "' (known: expert, policy)");
}

FrequencyFn MakeFrequencyFn(const std::string& expert_config) {
  const proto::ExpertConfig c = LoadExpertConfig(expert_config);
  return [c](const std::string& robot, Gait g, double slope) {
    return experts::ResolveParams(c, robot, g, slope).frequency();
  };
}

std::vector<cli::Verb> EvalVerbs() {
  return {{"eval", "evaluate a controller: the robot x gait x terrain table (morphd eval --help)", RunEval},
          {"plot", "SVG velocity-tracking and foot-contact plots of one episode", RunPlot}};
}

}  // namespace morphd::app
