#include "sim/eval/labelled_execution.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/log_checked_test.h"

namespace morphd::eval {
namespace {

using LabelledExecutionTest = morphd::testing::LogCheckedTest;

// A controller that answers `value + tick * slope` on every joint.
class Ramp : public Controller {
 public:
  Ramp(float value, float slope) : value_(value), slope_(slope) {}
  std::string name() const override { return "ramp"; }
  void Reset(const sim::EpisodeConfig&, const sim::SensorReading&) override { tick_ = 0; }
  obs::Action Act(const sim::SensorReading&, const obs::PolicyInput&, const Command&) override {
    obs::Action a;
    a.fill(value_ + slope_ * static_cast<float>(tick_++));
    return a;
  }

 private:
  float value_, slope_;
  int tick_ = 0;
};

struct Trace {
  std::vector<obs::Action> executed, labels;
  std::vector<bool> held, learner;
};

Trace Drive(LabelledExecution& c, int ticks) {
  sim::EpisodeConfig config;
  config.seed = 7;
  sim::SensorReading reading;
  obs::PolicyInput input;
  c.Reset(config, reading);
  Trace r;
  for (int t = 0; t < ticks; ++t) {
    r.executed.push_back(c.Act(reading, input, Command{}));
    r.labels.push_back(c.label());
    r.held.push_back(c.held());
    r.learner.push_back(c.executed_learner());
  }
  return r;
}

TEST_F(LabelledExecutionTest, PlainExpertExecutesItsOwnLabel) {
  LabelledExecution c(std::make_unique<Ramp>(0.1f, 0.01f), nullptr, {});
  const Trace r = Drive(c, 20);
  for (size_t t = 0; t < r.executed.size(); ++t) EXPECT_EQ(r.executed[t], r.labels[t]);
  EXPECT_EQ(c.action_error_rms(), std::nullopt);
}

TEST_F(LabelledExecutionTest, DaggerExecutesTheLearnerAndLabelsWithTheExpert) {
  ExecutionOptions o;
  o.learner_fraction = 1;
  LabelledExecution c(std::make_unique<Ramp>(0.1f, 0.01f), std::make_unique<Ramp>(0.3f, 0.f), o);
  const Trace r = Drive(c, 20);
  for (size_t t = 0; t < r.executed.size(); ++t) {
    EXPECT_FLOAT_EQ(r.executed[t][0], 0.3f);
    EXPECT_FLOAT_EQ(r.labels[t][0], 0.1f + 0.01f * t);  // the expert's clock ran on
    EXPECT_TRUE(r.learner[t]);
  }
  // RMS of (0.3 - (0.1 + 0.01 t)) over t = 0..19.
  double sq = 0;
  for (int t = 0; t < 20; ++t) sq += std::pow(0.3 - (0.1 + 0.01 * t), 2);
  ASSERT_TRUE(c.action_error_rms().has_value());
  EXPECT_EQ(c.gait_clock(), std::nullopt);  // the learner's gait is its own, not the expert's clock
  EXPECT_NEAR(*c.action_error_rms(), std::sqrt(sq / 20), 1e-6);
}

TEST_F(LabelledExecutionTest, ShadowLearnerMeasuresOpenLoopErrorWithoutActing) {
  LabelledExecution c(std::make_unique<Ramp>(0.1f, 0.f), std::make_unique<Ramp>(0.15f, 0.f), {});
  const Trace r = Drive(c, 10);
  for (size_t t = 0; t < r.executed.size(); ++t) EXPECT_EQ(r.executed[t], r.labels[t]);
  EXPECT_NEAR(*c.action_error_rms(), 0.05, 1e-6);
}

TEST_F(LabelledExecutionTest, HeldTicksRepeatThePreviousExecutedAction) {
  ExecutionOptions o;
  o.hold_probability = 0.3;
  LabelledExecution c(std::make_unique<Ramp>(0.f, 0.01f), nullptr, o);
  const Trace r = Drive(c, 400);
  int holds = 0;
  for (size_t t = 1; t < r.executed.size(); ++t) {
    if (r.held[t]) {
      ++holds;
      EXPECT_EQ(r.executed[t], r.executed[t - 1]);
      EXPECT_NE(r.executed[t], r.labels[t]);  // the label is still the expert's new action
    } else {
      EXPECT_EQ(r.executed[t], r.labels[t]);
    }
  }
  EXPECT_FALSE(r.held[0]);  // nothing to hold yet
  EXPECT_NEAR(holds / 399.0, 0.3, 0.07);
}

TEST_F(LabelledExecutionTest, DartNoiseHasTheRequestedSpreadAndCleanLabels) {
  ExecutionOptions o;
  o.noise_std = 0.05;
  LabelledExecution c(std::make_unique<Ramp>(0.2f, 0.f), nullptr, o);
  const Trace r = Drive(c, 500);
  double sum = 0, sq = 0;
  int n = 0;
  for (size_t t = 0; t < r.executed.size(); ++t) {
    EXPECT_FLOAT_EQ(r.labels[t][3], 0.2f);
    for (float v : r.executed[t]) {
      sum += v - 0.2;
      sq += (v - 0.2) * (v - 0.2);
      ++n;
    }
  }
  EXPECT_NEAR(sum / n, 0.0, 0.005);
  EXPECT_NEAR(std::sqrt(sq / n), 0.05, 0.004);
}

TEST_F(LabelledExecutionTest, RefusesOptionsOutOfRange) {
  ExecutionOptions o;
  o.learner_fraction = 0.5;
  EXPECT_THROW(LabelledExecution(std::make_unique<Ramp>(0.f, 0.f), nullptr, o), std::invalid_argument);
  o = {};
  o.hold_probability = 1;
  EXPECT_THROW(LabelledExecution(std::make_unique<Ramp>(0.f, 0.f), nullptr, o), std::invalid_argument);
  o = {};
  o.noise_std = -0.1;
  EXPECT_THROW(LabelledExecution(std::make_unique<Ramp>(0.f, 0.f), nullptr, o), std::invalid_argument);
}

}  // namespace
}  // namespace morphd::eval
