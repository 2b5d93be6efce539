#include "models/schedule.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using ScheduleTest = morphd::testing::LogCheckedTest;

TEST_F(ScheduleTest, LinearMatchesClosedForm) {
  proto::DiffusionSchedule c;
  c.set_beta_schedule(proto::DiffusionSchedule::LINEAR);
  c.set_steps(60);
  const Schedule s(c);
  ASSERT_EQ(s.steps(), 60);
  double prod = 1;
  for (int k = 0; k < 60; ++k) {
    const double beta = c.beta_start() + (c.beta_end() - c.beta_start()) * k / 59.0;
    EXPECT_NEAR(s.beta(k), beta, 1e-15) << k;
    EXPECT_NEAR(s.alpha(k), 1 - beta, 1e-15);
    prod *= 1 - beta;
    EXPECT_NEAR(s.alpha_bar(k), prod, 1e-14) << k;
  }
  EXPECT_NEAR(s.beta(0), 0.0016667, 1e-12);
  EXPECT_NEAR(s.beta(59), 0.33333, 1e-12);
  // x_K is nearly pure noise.
  EXPECT_LT(s.alpha_bar(59), 1e-3);
  EXPECT_EQ(s.alpha_bar_or_one(-1), 1.0);
}

TEST_F(ScheduleTest, CosineMatchesClosedForm) {
  proto::DiffusionSchedule c;  // default: cosine, K = 60
  const Schedule s(c);
  const double sh = 0.008;
  auto f = [&](double t) {
    const double v = std::cos((t / 60 + sh) / (1 + sh) * M_PI / 2);
    return v * v;
  };
  for (int k = 0; k < 60; ++k) {
    const double beta = std::min(1 - f(k + 1) / f(k), 0.999);
    EXPECT_NEAR(s.beta(k), beta, 1e-15) << k;
    // Uncapped steps: alphabar_k = f(k+1) / f(0) (telescoping product).
    if (k < 59) {
      EXPECT_NEAR(s.alpha_bar(k), f(k + 1) / f(0), 1e-12) << k;
    }
  }
  EXPECT_DOUBLE_EQ(s.beta(59), 0.999);  // the cap bites at the last step
  for (int k = 1; k < 60; ++k) EXPECT_LT(s.alpha_bar(k), s.alpha_bar(k - 1));
}

TEST_F(ScheduleTest, DdimTimestepsEvenlySpacedDescending) {
  int ts[60];
  Schedule::DdimTimesteps(60, 10, ts);
  const int want[10] = {59, 53, 47, 41, 35, 29, 23, 17, 11, 5};
  for (int i = 0; i < 10; ++i) EXPECT_EQ(ts[i], want[i]);
  Schedule::DdimTimesteps(60, 60, ts);
  for (int i = 0; i < 60; ++i) EXPECT_EQ(ts[i], 59 - i);
  Schedule::DdimTimesteps(60, 1, ts);
  EXPECT_EQ(ts[0], 59);
  Schedule::DdimTimesteps(60, 7, ts);
  for (int i = 1; i < 7; ++i) EXPECT_LT(ts[i], ts[i - 1]);
  EXPECT_EQ(ts[0], 59);
  EXPECT_GE(ts[6], 0);
}

TEST_F(ScheduleTest, ShortenedTimestepsStartNowEndNearZero) {
  int ts[60];
  Schedule::ShortenedTimesteps(30, 4, ts);
  EXPECT_EQ(ts[0], 30);
  for (int i = 1; i < 4; ++i) EXPECT_LT(ts[i], ts[i - 1]);
  Schedule::ShortenedTimesteps(3, 4, ts);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ts[i], 3 - i);
}

TEST_F(ScheduleTest, RefusesBadConfig) {
  proto::DiffusionSchedule c;
  c.set_steps(0);
  EXPECT_THROW(Schedule{c}, std::invalid_argument);
  c.set_steps(60);
  c.set_beta_schedule(proto::DiffusionSchedule::LINEAR);
  c.set_beta_end(1.5);
  try {
    Schedule s(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("beta_end"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace morphd::models
