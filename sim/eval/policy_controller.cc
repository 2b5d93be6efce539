#include "sim/eval/policy_controller.h"

#include <cmath>
#include <utility>

#include "models/model_file.h"
#include "proto/textproto.h"

namespace morphd::eval {

models::SamplerKind SamplerFromName(const std::string& name) {
  if (name == "ddpm") return models::SamplerKind::kDdpm;
  if (name == "ddim") return models::SamplerKind::kDdim;
  throw ConfigError("--sampler: unknown sampler '" + name + "' (known: ddpm, ddim)");
}

namespace {

models::SampleOptions CheckedOptions(const models::Policy& policy,
                                     const PolicyControllerOptions& o) {
  models::SampleOptions s;
  s.kind = o.sampler;
  s.eta = o.eta;
  const int k = policy.diffusion_steps();
  s.steps = o.steps == 0 ? k : o.steps;
  if (!policy.is_diffusion()) return s;  // BC: one forward pass, the options are ignored
  if (s.kind == models::SamplerKind::kDdpm && s.steps != k)
    throw ConfigError("--steps " + std::to_string(s.steps) + ": DDPM runs the model's " +
                      std::to_string(k) + " steps (use --sampler ddim for fewer)");
  if (s.steps < 1 || s.steps > k)
    throw ConfigError("--steps " + std::to_string(s.steps) + " outside 1.." + std::to_string(k));
  if (!(s.eta >= 0.f && s.eta <= 1.f)) throw ConfigError("--eta must be in [0, 1]");
  return s;
}

}  // namespace

std::shared_ptr<const models::Policy> LoadPolicyForEval(const PolicyControllerOptions& options) {
  if (options.model_path.empty())
    throw ConfigError("--controller policy needs --model FILE (a trained model file)");
  try {
    auto policy = models::Policy::LoadFile(options.model_path);
    CheckedOptions(*policy, options);
    return policy;
  } catch (const models::ModelFileError& e) {
    throw ConfigError(std::string("--model: ") + e.what());
  }
}

PolicyController::PolicyController(std::shared_ptr<const models::Policy> policy,
                                   const PolicyControllerOptions& options)
    : policy_(std::move(policy)),
      workspace_(*policy_, 1),
      options_(CheckedOptions(*policy_, options)) {}

std::string PolicyController::name() const {
  if (!policy_->is_diffusion()) return "bc";
  return options_.kind == models::SamplerKind::kDdpm
             ? "ddpm" + std::to_string(options_.steps)
             : "ddim" + std::to_string(options_.steps);
}

void PolicyController::Reset(const sim::EpisodeConfig& config, const sim::SensorReading&) {
  episode_seed_ = config.seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull;
  tick_ = 0;
  last_.fill(0.f);
}

obs::Action PolicyController::Act(const sim::SensorReading&, const obs::PolicyInput& input,
                                  const Command&) {
  models::SampleOptions o = options_;
  o.seed = episode_seed_ + tick_++;
  obs::Action a{};
  if (models::Sample(*policy_, workspace_, input, o, a)) {
    last_ = a;
  } else {
    ++non_finite_;  // a non-finite sample never reaches the joints: hold the last action
  }
  return last_;
}

}  // namespace morphd::eval
