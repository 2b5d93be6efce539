// The learned MorphDLoco policy (models/policy.h) as an evaluation controller, so the
// diffusion policy, the behaviour-cloning baseline and the experts are measured by the same
// runner and metrics (sim/eval/runner.h). It sees only what a robot's client sends the server:
// the 4-step history, the robot's profile, the velocity command and the gait command; none of
// the simulator's privileged state.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "models/policy.h"
#include "sim/eval/controller.h"

namespace morphd::eval {

struct PolicyControllerOptions {
  std::string model_path;            // a model file (models/model_file.h)
  models::SamplerKind sampler = models::SamplerKind::kDdpm;
  int steps = 0;                     // 0 = the model's K (DDPM must use K)
  float eta = 0.f;                   // DDIM only
  int warm_start_steps = 0;          // 0 = off; else start from a_{t-1} at timestep k - 1 (1..K)
};

// "ddpm" or "ddim"; throws ConfigError (proto/textproto.h) for anything else.
models::SamplerKind SamplerFromName(const std::string& name);

// Not thread-safe (one per episode runner); the loaded Policy is shared and immutable.
class PolicyController : public Controller {
 public:
  // Validates the options against the policy; throws ConfigError naming what is wrong.
  PolicyController(std::shared_ptr<const models::Policy> policy,
                   const PolicyControllerOptions& options);
  std::string name() const override;
  void Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) override;
  obs::Action Act(const sim::SensorReading& reading, const obs::PolicyInput& input,
                  const Command& command) override;
  int64_t non_finite_samples() const { return non_finite_; }

 private:
  std::shared_ptr<const models::Policy> policy_;
  models::Workspace workspace_;
  models::SampleOptions options_;
  uint64_t episode_seed_ = 0;
  uint64_t tick_ = 0;
  int64_t non_finite_ = 0;
  obs::Action last_{};
};

// Loads the model file once and returns options checked against it; throws ConfigError
// (a missing or corrupt file, a sampler the model cannot run).
std::shared_ptr<const models::Policy> LoadPolicyForEval(const PolicyControllerOptions& options);

}  // namespace morphd::eval
