#include "sim/eval/policy_controller.h"

#include <cmath>
#include <utility>

#include "models/model_file.h"
#include "proto/textproto.h"

namespace morphd::eval {

models::SamplerKind SamplerFromName(const std::string& name) {
  if (const auto kind = models::SamplerFromName(name)) return *kind;
  throw ConfigError("--sampler: unknown sampler '" + name + "' (known: ddpm, ddim)");
}

namespace {

models::SampleOptions CheckedOptions(const models::Policy& policy,
                                     const PolicyControllerOptions& o) {
  try {
    return models::ResolveSampleOptions(policy, o.sampler, o.steps, o.eta, o.warm_start_steps);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(std::string("--") + e.what());
  }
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
  if (options_.warm_start_steps > 0)
    return models::SamplerName(options_.kind) + std::to_string(options_.steps) + "_warm" +
           std::to_string(options_.warm_start_steps);
  return models::SamplerName(options_.kind) + std::to_string(options_.steps);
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
