#include "sim/eval/labelled_execution.h"

#include <cmath>
#include <stdexcept>

namespace morphd::eval {

LabelledExecution::LabelledExecution(std::unique_ptr<Controller> labeller,
                                     std::unique_ptr<Controller> learner,
                                     const ExecutionOptions& options)
    : labeller_(std::move(labeller)), learner_(std::move(learner)), options_(options) {
  if (!labeller_) throw std::invalid_argument("LabelledExecution: no labeller");
  if (!(options.learner_fraction >= 0 && options.learner_fraction <= 1))
    throw std::invalid_argument("learner fraction must be in [0, 1]");
  if (options.learner_fraction > 0 && !learner_)
    throw std::invalid_argument("a learner fraction > 0 needs a learner (a model)");
  if (!(options.hold_probability >= 0 && options.hold_probability < 1))
    throw std::invalid_argument("hold probability must be in [0, 1)");
  if (!(options.noise_std >= 0 && options.noise_std <= 1))
    throw std::invalid_argument("action noise std must be in [0, 1] rad");
}

std::string LabelledExecution::name() const {
  return labeller_->name() + (learner_ ? "+" + learner_->name() : "");
}

void LabelledExecution::Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) {
  labeller_->Reset(config, first);
  if (learner_) learner_->Reset(config, first);
  rng_.seed(options_.seed * 0x9E3779B97F4A7C15ull ^ (config.seed + 0x632BE59BD9B4E019ull));
  have_executed_ = false;
  executed_learner_ = false;
  held_ = false;
  error_ = {};
}

obs::Action LabelledExecution::Act(const sim::SensorReading& reading, const obs::PolicyInput& input,
                                   const Command& command) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  label_ = labeller_->Act(reading, input, command);
  obs::Action out = label_;
  executed_learner_ = false;
  if (learner_) {
    const obs::Action learned = learner_->Act(reading, input, command);
    for (int j = 0; j < obs::kActionDim; ++j) {
      const double d = double(learned[j]) - double(label_[j]);
      error_.sum_sq += d * d;
      error_.sum_abs += std::abs(d);
    }
    ++error_.ticks;
    if (options_.learner_fraction > 0 && U(rng_) < options_.learner_fraction) {
      out = learned;
      executed_learner_ = true;
    }
  }
  held_ = have_executed_ && options_.hold_probability > 0 && U(rng_) < options_.hold_probability;
  if (held_) out = executed_;
  if (!held_ && options_.noise_std > 0) {  // a held tick repeats exactly what was applied
    std::normal_distribution<double> N(0.0, options_.noise_std);
    for (float& v : out) v = static_cast<float>(v + N(rng_));
  }
  executed_ = out;
  have_executed_ = true;
  return out;
}

bool LabelledExecution::PdGains(JointArray* kp, JointArray* kd) const {
  if (options_.learner_fraction > 0) return false;
  return labeller_->PdGains(kp, kd);
}

}  // namespace morphd::eval
