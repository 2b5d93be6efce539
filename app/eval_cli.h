// `morphd eval` (the figures table) and `morphd plot` (SVG plots of one episode).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "proto/cli.h"
#include "proto/expert.pb.h"
#include "sim/eval/labelled_execution.h"
#include "sim/eval/policy_controller.h"
#include "sim/eval/runner.h"
#include "sim/eval/table.h"

namespace morphd::app {

std::vector<cli::Verb> EvalVerbs();

// Controllers by name for eval and plot: "expert" (with an optional ExpertConfig text file) or
// "policy" (the model file in `policy`, loaded once and shared by the episodes). Throws
// ConfigError for an unknown name, a missing or bad model file, or a bad sampler choice.
// With `action_error` the controller also measures the policy's action error against the expert
// (sim/eval/labelled_execution.h): "policy" executes the policy, "expert" the expert.
// `execution`'s noise_std and hold_probability perturb the executed action as `morphd collect`
// does (a policy then runs with the expert in shadow, as under action_error); its
// learner_fraction is ignored (set by `name`). Throws ConfigError for values out of range.
eval::ControllerFactory MakeControllerFactory(const std::string& name,
                                              const std::string& expert_config,
                                              const eval::PolicyControllerOptions& policy = {},
                                              bool action_error = false,
                                              const eval::ExecutionOptions& execution = {});
eval::FrequencyFn MakeFrequencyFn(const std::string& expert_config);

// An EvalConfig's execution perturbation (action_noise, hold_probability; seeded by its seed).
eval::ExecutionOptions ExecutionOf(const proto::EvalConfig& config);

// The policy options of an EvalConfig or PlotConfig (model, sampler, steps, eta). Throws
// ConfigError for an unknown sampler.
template <typename Config>
eval::PolicyControllerOptions PolicyOptions(const Config& config);

// The episode `morphd plot` runs for `config`: its robot, slope, seed, randomisation, duration
// and the gait sequence (each gait `switch_s` long, all with the same velocity command). Throws
// ConfigError for an unknown robot or gait or an empty sequence.
eval::EpisodeSpec PlotEpisodeSpec(const proto::PlotConfig& config);

}  // namespace morphd::app
