// The scheduler's decision rule (server/scheduler_rule.h) with a fake step cost and a fake
// clock: no real time is measured, so these tests do not depend on the machine's load.
#include "server/scheduler_rule.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <vector>

namespace morphd::server {
namespace {

std::vector<double> Linear(int max_rows, double a, double beta) {
  std::vector<double> t(max_rows + 1, 0.0);
  for (int b = 1; b <= max_rows; ++b) t[b] = a + beta * b;
  return t;
}

TEST(IterationCost, LearnsTheMeasuredCostPerBatchSizeAndLeavesStallsOut) {
  IterationCost c;
  c.Reset(Linear(64, 20, 5));
  EXPECT_DOUBLE_EQ(c.StepUs(1), 25);
  EXPECT_DOUBLE_EQ(c.StepUs(64), 340);
  EXPECT_DOUBLE_EQ(c.StepUs(100), 340);  // clamped to max_rows
  // The first measurement of a bucket replaces the calibrated guess.
  EXPECT_FALSE(c.Observe(1, 50, 0));
  EXPECT_DOUBLE_EQ(c.StepUs(1), 50);
  // A stall (the thread lost its CPU for 4 ms) is counted, not learnt.
  EXPECT_TRUE(c.Observe(1, 4000, 0));
  EXPECT_EQ(c.stalls(), 1u);
  EXPECT_DOUBLE_EQ(c.StepUs(1), 50);
  // Ordinary measurements move the estimate a little at a time (EWMA).
  EXPECT_FALSE(c.Observe(1, 60, 0));
  EXPECT_NEAR(c.StepUs(1), 50 + IterationCost::kAlpha * 10, 1e-9);
  // A batch size never measured follows the global scale, not its bucket's (unseen) one.
  EXPECT_GT(c.scale(40), 1.0);
  EXPECT_LT(c.scale(40), 1.1);
  // The overhead around the step converges to what is measured.
  for (int i = 0; i < 1000; ++i) c.Observe(8, 60, 30);
  EXPECT_NEAR(c.overhead_us(), 30, 0.5);
  EXPECT_NEAR(c.IterationUs(8), c.StepUs(8) + c.overhead_us(), 1e-9);
  EXPECT_NEAR(c.StepUs(8), 60, 0.5);
}

TEST(PlanRow, KeepsEveryStepThatFitsAndShortensOnlyARowPredictedToMiss) {
  RuleParams p;
  p.safety = 1.1;
  p.reserve_us = 500;
  p.late_stride = 1;  // shorten at the first boundary that predicts a miss
  // 60 x 100 x 1.1 + 500 = 7100 us <= 8000: untouched.
  EXPECT_EQ(PlanRow(8000, 60, 100, p), 60);
  EXPECT_EQ(PlanRow(7101, 60, 100, p), 60);
  EXPECT_EQ(PlanRow(7000, 60, 100, p), 59);  // 59 x 110 + 500 = 6990
  // 5000 us left: (5000 - 500) / 110 = 40 steps fit.
  EXPECT_EQ(PlanRow(5000, 60, 100, p), 40);
  // Past its deadline already: one step, answered as soon as possible.
  EXPECT_EQ(PlanRow(-100, 60, 100, p), 1);
  EXPECT_EQ(PlanRow(100, 1, 100, p), 1);
  EXPECT_EQ(FitSteps(5000, 60, 100, p), 40);
  p.degrade = false;
  EXPECT_EQ(PlanRow(5000, 60, 100, p), 60);
}

TEST(PlanRow, DefersShorteningWhileItCostsNoStepAndTheStrideStaysWithinBound) {
  RuleParams p;
  p.safety = 1.1;
  p.reserve_us = 500;
  p.late_stride = 2;
  // 59 of 60 steps fit: deferring leaves 58 for the 59 timesteps after the next iteration.
  EXPECT_EQ(FitSteps(7000, 60, 100, p), 59);
  EXPECT_EQ(PlanRow(7000, 60, 100, p), 60);
  // 40 fit: the next boundary could give 39 steps to 59 timesteps, stride 1.51 <= 2: defer.
  EXPECT_EQ(PlanRow(5000, 60, 100, p), 60);
  // 25 fit ((3300 - 500) / 110): 59 timesteps over 24 steps would be a stride of 2.46: now.
  EXPECT_EQ(PlanRow(3300, 60, 100, p), 25);
  // A row already shortened (a DDIM schedule) is shortened again at once.
  EXPECT_EQ(PlanRow(5000, 50, 100, p, /*full_schedule=*/false), 40);
  // One step left to fit: nothing to defer to.
  EXPECT_EQ(PlanRow(700, 3, 100, p), 1);
  // Deferring, step by step, with iterations 10 % faster than predicted (the safety factor):
  // a row predicted to miss by 3 steps at the start finishes all 60 in time.
  double left = 60 * 110 + 500 - 2.5 * 110;  // 57 of 60 steps fit at the first boundary
  int remaining = 60;
  bool shortened = false;
  while (remaining > 0) {
    const int keep = PlanRow(left, remaining, 100, p);
    if (keep < remaining) {
      shortened = true;
      remaining = keep;
    }
    left -= 100;
    --remaining;
  }
  EXPECT_FALSE(shortened);
  EXPECT_GE(left, 0);
  // The same row under the rule before is shortened at the first boundary.
  p.late_stride = 1;
  EXPECT_EQ(PlanRow(60 * 110 + 500 - 2.5 * 110, 60, 100, p), 57);
}

TEST(DecideAdmit, JoinsWaitsShortensOrRefusesByTheStatedRule) {
  RuleParams p;
  p.safety = 1.0;
  p.reserve_us = 500;
  p.min_steps = 2;
  Tolerance none(p);
  // Plenty of time, nothing in flight: join with all 60 steps.
  auto d = DecideAdmit(8000, 60, 50, 100, 100, none, p);
  EXPECT_EQ(d.what, Admission::kJoin);
  EXPECT_EQ(d.steps, 60);
  // A row in flight with 10 steps and 2000 us left tolerates (2000 - 500) / 10 = 150 us per
  // iteration; joining makes it 160: the newcomer, with time to spare, waits one boundary.
  Tolerance tight(p);
  tight.Add(2000, 10);
  EXPECT_DOUBLE_EQ(tight.per_iteration_us(), 150);
  d = DecideAdmit(8000, 40, 50, 140, 160, tight, p);
  EXPECT_EQ(d.what, Admission::kWait);
  // Same, but waiting one more iteration would cost the newcomer its full steps: it joins.
  // need = 50 + 40 x 160 + 500 = 6950; 6960 - 140 < 6950.
  d = DecideAdmit(6960, 40, 50, 140, 160, tight, p);
  EXPECT_EQ(d.what, Admission::kJoin);
  EXPECT_EQ(d.steps, 40);
  // Its full steps no longer fit: it joins with the DDIM steps that do (reserve kept).
  d = DecideAdmit(3000, 60, 50, 100, 100, none, p);
  EXPECT_EQ(d.what, Admission::kJoinShortened);
  EXPECT_EQ(d.steps, 24);  // (3000 - 50 - 500) / 100
  // 54 of its 60 steps fit (6000 - 50 - 500 = 5450 us): it joins on its full schedule, sure of
  // 54 (shortening it at a later boundary costs no step, stride 59 / 53 <= late_stride 2) ...
  d = DecideAdmit(6000, 60, 50, 100, 100, none, p);
  EXPECT_EQ(d.what, Admission::kJoin);
  EXPECT_EQ(d.steps, 60);
  EXPECT_EQ(d.deferred_to, 54);
  // ... and under the rule before (late_stride 1) it joins shortened to those 54.
  {
    RuleParams eager = p;
    eager.late_stride = 1;
    d = DecideAdmit(6000, 60, 50, 100, 100, none, eager);
    EXPECT_EQ(d.what, Admission::kJoinShortened);
    EXPECT_EQ(d.steps, 54);
    EXPECT_EQ(d.deferred_to, 0);
  }
  // Not even min_steps (2) fit, reserve or not: refused now rather than answered late.
  d = DecideAdmit(240, 60, 50, 100, 100, none, p);
  EXPECT_EQ(d.what, Admission::kRefuse);
  // With degradation off a late joiner keeps its full steps (it may answer late).
  p.degrade = false;
  d = DecideAdmit(3000, 60, 50, 100, 100, none, p);
  EXPECT_EQ(d.what, Admission::kJoin);
  EXPECT_EQ(d.steps, 60);
}

// A discrete-event model of the scheduler loop on a fake clock: N robots at 50 Hz (evenly
// phased), an iteration with b rows costs a + beta b us plus begin_us per row begun in it, and
// `stall_every` iterations one of them stalls for stall_us. Admission, planning and the cost
// model are the real ones; only time is fake.
struct SimResult {
  int requests = 0, ok = 0, degraded = 0, refused = 0, late = 0;
  int unanswered = 0;  // in flight or queued when the simulation ends
  double max_latency_us = 0;
};

SimResult Simulate(int robots, double a, double beta, int max_batch, double seconds,
                   int stall_every = 0, double stall_us = 0, double late_stride = 2.0) {
  const double deadline_us = 8000, period_us = 20000, begin_us = 30;
  RuleParams p;  // the defaults of proto/server.proto
  p.safety = 1.1;
  p.reserve_us = 500;
  p.late_stride = late_stride;
  IterationCost cost;
  cost.Reset(Linear(max_batch, a, beta));
  struct Row {
    double received, deadline;
    int remaining;
    bool degraded;
  };
  std::vector<Row> rows;
  std::deque<double> queue;  // receipt times
  std::vector<double> next_send(robots);
  for (int i = 0; i < robots; ++i) next_send[i] = period_us * i / robots;
  SimResult out;
  double now = 0;
  int iteration = 0;
  while (now < seconds * 1e6) {
    for (int i = 0; i < robots; ++i)
      while (next_send[i] <= now) {
        queue.push_back(next_send[i]);
        next_send[i] += period_us;
        ++out.requests;
      }
    if (rows.empty() && queue.empty()) {
      now = *std::min_element(next_send.begin(), next_send.end());
      continue;
    }
    Tolerance tol(p);  // as server/scheduler.cc: deferred rows count with the steps that fit
    const double iter_now = cost.IterationUs(std::max(static_cast<int>(rows.size()), 1));
    for (const Row& r : rows)
      tol.Add(r.deadline - now, p.late_stride > 1
                                    ? FitSteps(r.deadline - now, r.remaining, iter_now, p)
                                    : r.remaining);
    int begun = 0;
    while (static_cast<int>(rows.size()) < max_batch && !queue.empty()) {
      const double rec = queue.front();
      const int b = static_cast<int>(rows.size());
      const auto d = DecideAdmit(rec + deadline_us - now, 60, begin_us,
                                 cost.IterationUs(std::max(b, 1)), cost.IterationUs(b + 1), tol, p);
      if (d.what == Admission::kWait) break;
      queue.pop_front();
      if (d.what == Admission::kRefuse) {
        ++out.refused;
        continue;
      }
      rows.push_back({rec, rec + deadline_us, d.steps, d.what == Admission::kJoinShortened});
      tol.Add(rec + deadline_us - now, d.deferred_to > 0 ? d.deferred_to : d.steps);
      ++begun;
    }
    if (rows.empty()) continue;
    const double iter = cost.IterationUs(static_cast<int>(rows.size()));
    for (Row& r : rows) {
      const int keep = PlanRow(r.deadline - now, r.remaining, iter, p, !r.degraded);
      if (keep < r.remaining) r.remaining = keep, r.degraded = true;
    }
    const int b = static_cast<int>(rows.size());
    double step = a + beta * b;
    if (stall_every > 0 && ++iteration % stall_every == 0) step += stall_us;
    const double other = begin_us * begun;
    cost.Observe(b, step, other);
    now += step + other;
    for (size_t i = 0; i < rows.size();) {
      if (--rows[i].remaining > 0) {
        ++i;
        continue;
      }
      const double latency = now - rows[i].received;
      out.max_latency_us = std::max(out.max_latency_us, latency);
      if (now > rows[i].deadline) ++out.late;
      rows[i].degraded ? ++out.degraded : ++out.ok;
      rows[i] = rows.back();
      rows.pop_back();
    }
  }
  out.unanswered = static_cast<int>(rows.size() + queue.size());
  return out;
}

TEST(SchedulerRuleSimulation, BelowTheRooflineEveryReplyIsFullQualityAndInTime) {
  // a = 20 us, beta = 5 us per row: 64 rows -> 340 us, 188 k row-steps/s, 62.7 robots of
  // 60-step DDPM at 50 Hz. At a fraction u of that the batch settles where an iteration takes
  // about a / (1 - u), so a reply takes 60 a / (1 - u): 4.8 ms at u = 0.75 (47 robots), inside
  // the 8 ms deadline with the safety factor and reserve; at u = 0.85 it would be 8 ms.
  const SimResult r = Simulate(47, 20, 5, 64, 2.0);
  ASSERT_GT(r.requests, 4600);
  EXPECT_EQ(r.degraded, 0);
  EXPECT_EQ(r.refused, 0);
  EXPECT_EQ(r.late, 0);
  EXPECT_EQ(r.ok + r.unanswered, r.requests);
  EXPECT_LT(r.unanswered, 47);
}

TEST(SchedulerRuleSimulation, OneStallDoesNotShortenRowsThatStillHaveTime) {
  // Every 500th iteration the thread loses its CPU for 2 ms. Rows that still fit after the
  // stall keep their full steps; the cost model does not learn the stall.
  const SimResult r = Simulate(30, 20, 5, 64, 2.0, 500, 2000);
  ASSERT_GT(r.requests, 2900);
  EXPECT_EQ(r.late, 0);
  EXPECT_LT(r.degraded, r.requests / 100) << "degraded " << r.degraded << " of " << r.requests;
}

TEST(SchedulerRuleSimulation, OverloadDegradesOrRefusesButNeverAnswersLate) {
  // 80 robots: 126 % of the roofline. Replies are degraded or refused, but none is late, and
  // every request is accounted for.
  const SimResult r = Simulate(80, 20, 5, 64, 2.0);
  EXPECT_GT(r.degraded + r.refused, 0);
  EXPECT_EQ(r.late, 0);
  EXPECT_LE(r.max_latency_us, 8000);
  EXPECT_EQ(r.ok + r.degraded + r.refused + r.unanswered, r.requests);
}

TEST(SchedulerRuleSimulation, DeferringShortensNoRowTheCautiousPredictionGaveUpOnNeedlessly) {
  // 50 robots = 80 % of the roofline: a full reply takes about 6.7 ms here, which the cautious
  // prediction (x 1.1 + 0.5 ms reserve) calls a miss of the 8 ms deadline. Shortened at the
  // first boundary that predicts a miss (late_stride 1, the rule before), most replies are
  // degraded; deferred (late_stride 2, the default), they all finish whole and in time.
  const SimResult eager = Simulate(50, 20, 5, 64, 2.0, 0, 0, 1.0);
  const SimResult lazy = Simulate(50, 20, 5, 64, 2.0, 0, 0, 2.0);
  ASSERT_GT(eager.requests, 4900);
  EXPECT_GT(eager.degraded, eager.requests / 2);
  EXPECT_EQ(eager.late, 0);
  EXPECT_EQ(lazy.degraded, 0);
  EXPECT_EQ(lazy.late, 0);
  EXPECT_EQ(lazy.refused, 0);
  EXPECT_EQ(lazy.ok + lazy.unanswered, lazy.requests);
  // With a 2 ms stall every 500 iterations at 44 robots (70 %), the rule before degrades about
  // one reply in nine (every row caught by a stall, and the ones queued behind it); deferring
  // leaves fewer than one in a hundred, none late.
  const SimResult eager_s = Simulate(44, 20, 5, 64, 2.0, 500, 2000, 1.0);
  const SimResult lazy_s = Simulate(44, 20, 5, 64, 2.0, 500, 2000, 2.0);
  EXPECT_GT(eager_s.degraded, eager_s.requests / 20);
  EXPECT_LT(lazy_s.degraded, lazy_s.requests / 100);
  EXPECT_LT(lazy_s.degraded * 5, eager_s.degraded);
  EXPECT_EQ(lazy_s.late, 0);
}

}  // namespace
}  // namespace morphd::server
