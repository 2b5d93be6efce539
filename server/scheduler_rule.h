// The scheduler's decision rule, apart from its thread, clock and workspace so that tests can
// drive it with a fake step cost (tests/server/scheduler_rule_test.cc). server/README.md
// ("The decision rule") states it in words; server/scheduler.cc applies it at every step
// boundary.
//
//   IterationCost  the predicted duration of one iteration at b rows: a per-batch-size table
//                  calibrated at start-up, scaled online per batch-size bucket by the measured
//                  StepRows times, plus the measured per-iteration overhead (admissions,
//                  replies). A measurement far above the prediction is a stall (the thread lost
//                  its CPU): it is counted, not learnt, because a preemption is paid once, not by
//                  every remaining step of every row.
//   FitSteps       how many steps a row in flight can have: all its remaining steps unless
//                  remaining x per-step x safety + reserve overruns its deadline.
//   PlanRow        what a row does at this boundary: keep its schedule, or be shortened to
//                  FitSteps now. A row predicted to miss is shortened at the last boundary
//                  where that costs it no step and keeps its DDIM stride bounded (the
//                  prediction carries the safety factor and the reserve, so many such rows
//                  finish in time with every step).
//   DecideAdmit    whether the oldest waiting request joins the batch at this boundary, waits
//                  for the next one, joins shortened, or is refused.
//
// Units: microseconds throughout. Not thread-safe (the scheduler thread owns it).
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

namespace morphd::server {

class IterationCost {
 public:
  // A measured StepRows time above kStallRatio x its prediction is a stall.
  static constexpr double kStallRatio = 3.0;
  // EWMA weight of one measurement (about 50 iterations, a few ms of batching, to follow).
  static constexpr double kAlpha = 0.02;

  // base_us[b], b = 1..max_rows (base_us[0] ignored): calibrated StepRows time with b rows.
  // Forgets what was learnt online.
  void Reset(std::vector<double> base_us);
  int max_rows() const { return static_cast<int>(base_.size()) - 1; }
  // StepRows time with `rows` rows (clamped to 1..max_rows), after the online scaling.
  double StepUs(int rows) const;
  // One whole iteration (StepRows + the overhead around it) with `rows` rows.
  double IterationUs(int rows) const { return StepUs(rows) + overhead_us_; }
  double overhead_us() const { return overhead_us_; }
  double scale(int rows) const;  // measured / calibrated at this batch size (1 before any)
  // One iteration with `rows` rows: StepRows took `step_us`, the rest of the iteration (admit,
  // plan, replies) `other_us`. Returns true when the step counted as a stall (not learnt).
  bool Observe(int rows, double step_us, double other_us);
  uint64_t stalls() const { return stalls_; }

 private:
  static int Bucket(int rows);  // 0: 1 row, 1: 2, 2: 3-4, 3: 5-8, ...
  std::vector<double> base_ = {0.0, 1.0};
  std::vector<double> scale_;   // per bucket
  std::vector<uint8_t> seen_;   // per bucket: learnt from at least one sample
  double global_scale_ = 1.0;   // for buckets not seen yet
  double overhead_us_ = 0.0;
  uint64_t stalls_ = 0;
};

struct RuleParams {
  double safety = 1.1;      // multiplies the predicted per-step cost
  double reserve_us = 1000; // slack a row keeps in hand for one stall before its deadline
  int min_steps = 1;        // the fewest steps a shortened row or a late joiner gets
  bool degrade = true;      // false: never shorten (rows may then answer late)
  // A row predicted to miss keeps its full schedule while, shortened at the next boundary
  // instead, it would cover its timesteps left at a DDIM stride of at most this; 1 = shorten
  // at the first boundary that predicts a miss (the rule before 2026-12-18).
  double late_stride = 2.0;
};

// Steps a row in flight can have at this boundary: `remaining` when
//   remaining x iter_us x safety + reserve <= left_us,
// else the most that fit, at least 1. left_us: time to its deadline.
int FitSteps(double left_us, int remaining, double iter_us, const RuleParams& p);

// Whether a row on its full schedule with `remaining` steps (= timesteps) left, of which only
// `fit` fit (FitSteps), can wait for a later boundary to be shortened: one more iteration at the
// predicted cost still leaves fit - 1 steps for its remaining - 1 timesteps (fit >= 2), at a
// DDIM stride (remaining - 1) / (fit - 1) <= late_stride. PlanRow and DecideAdmit both use it.
bool ShorteningCanWait(int remaining, int fit, const RuleParams& p);

// Steps a row in flight keeps at this boundary; fewer than `remaining` = shorten it now to that
// many (DDIM over its timesteps left; answered DEGRADED). A row on its full schedule
// (`full_schedule`: not shortened before, so `remaining` = its timesteps left) whose FitSteps
// falls short is left alone while ShorteningCanWait; otherwise it is shortened to FitSteps now.
int PlanRow(double left_us, int remaining, double iter_us, const RuleParams& p,
            bool full_schedule = true);

// The largest per-iteration time a set of rows in flight tolerates and still all finish in
// time: min over rows of (left_us - reserve) / (remaining x safety); +inf with no rows.
class Tolerance {
 public:
  explicit Tolerance(const RuleParams& p) : p_(p) {}
  void Add(double left_us, int remaining);
  double per_iteration_us() const { return tol_; }

 private:
  RuleParams p_;
  double tol_ = std::numeric_limits<double>::infinity();
};

enum class Admission {
  kJoin,           // begin it now with its full steps
  kWait,           // leave it queued to the next boundary: joining now would push a row in
                   // flight past its deadline, and waiting one iteration still leaves it its
                   // full steps
  kJoinShortened,  // it cannot get its full steps any more: begin it with `steps` DDIM steps
  kRefuse,         // not even min_steps fit: ACTION_DEADLINE_EXCEEDED now, not a late reply
};
struct AdmitDecision {
  Admission what;
  int steps;  // steps it joins with (kJoin: full_steps)
  // kJoin only: > 0 when its full steps are predicted not to fit but it joins with its full
  // schedule anyway (late_stride, as PlanRow defers), sure of this many; PlanRow may shorten it.
  int deferred_to = 0;
};

// The oldest waiting request, `left_us` before its deadline, wants `full_steps` steps (its full
// schedule: as many timesteps as steps); beginning
// a row costs `begin_us`; one iteration costs `iter_now_us` with the rows in flight and
// `iter_joined_us` with it joined; `in_flight` is the Tolerance of the rows in flight.
AdmitDecision DecideAdmit(double left_us, int full_steps, double begin_us, double iter_now_us,
                          double iter_joined_us, const Tolerance& in_flight, const RuleParams& p);

}  // namespace morphd::server
