#include "server/scheduler_rule.h"

#include <algorithm>
#include <cmath>

namespace morphd::server {

int IterationCost::Bucket(int rows) {
  int k = 0;
  for (int cap = 1; cap < rows; cap *= 2) ++k;
  return k;
}

void IterationCost::Reset(std::vector<double> base_us) {
  if (base_us.size() < 2) base_us = {0.0, 1.0};
  for (size_t b = 1; b < base_us.size(); ++b) base_us[b] = std::max(base_us[b], 1e-3);
  base_ = std::move(base_us);
  const size_t buckets = static_cast<size_t>(Bucket(max_rows())) + 1;
  scale_.assign(buckets, 1.0);
  seen_.assign(buckets, 0);
  global_scale_ = 1.0;
  overhead_us_ = 0.0;
  stalls_ = 0;
}

double IterationCost::scale(int rows) const {
  rows = std::clamp(rows, 1, max_rows());
  const int k = Bucket(rows);
  return seen_[k] ? scale_[k] : global_scale_;
}

double IterationCost::StepUs(int rows) const {
  rows = std::clamp(rows, 1, max_rows());
  return base_[rows] * scale(rows);
}

bool IterationCost::Observe(int rows, double step_us, double other_us) {
  rows = std::clamp(rows, 1, max_rows());
  const double predicted = StepUs(rows);
  if (!(step_us >= 0) || !(other_us >= 0)) return false;
  if (step_us > kStallRatio * predicted) {
    ++stalls_;
    return true;
  }
  const int k = Bucket(rows);
  const double ratio = step_us / base_[rows];
  // The first sample of a bucket replaces the guess (from calibration or other batch sizes).
  scale_[k] = seen_[k] ? (1 - kAlpha) * scale_[k] + kAlpha * ratio : ratio;
  seen_[k] = 1;
  global_scale_ = (1 - kAlpha) * global_scale_ + kAlpha * ratio;
  // The overhead has its own stalls (a reply's sendto may block): capped at 3x, then learnt.
  const double cap = overhead_us_ > 0 ? kStallRatio * overhead_us_ + 20.0 : other_us;
  overhead_us_ = (1 - kAlpha) * overhead_us_ + kAlpha * std::min(other_us, cap);
  return false;
}

int FitSteps(double left_us, int remaining, double iter_us, const RuleParams& p) {
  if (remaining <= 1 || !p.degrade) return remaining;
  const double per = iter_us * p.safety;
  if (remaining * per + p.reserve_us <= left_us) return remaining;
  const double fit = std::floor((left_us - p.reserve_us) / per);
  return static_cast<int>(std::clamp(fit, 1.0, static_cast<double>(remaining)));
}

bool ShorteningCanWait(int remaining, int fit, const RuleParams& p) {
  // The next boundary comes after about iter x safety, and then fit - 1 steps still fit, so the
  // row loses no step by waiting; it may even finish whole.
  return fit >= 2 && remaining - 1 <= p.late_stride * (fit - 1);
}

int PlanRow(double left_us, int remaining, double iter_us, const RuleParams& p,
            bool full_schedule) {
  const int fit = FitSteps(left_us, remaining, iter_us, p);
  if (fit >= remaining) return remaining;
  if (full_schedule && ShorteningCanWait(remaining, fit, p)) return remaining;
  return fit;
}

void Tolerance::Add(double left_us, int remaining) {
  if (remaining <= 0) return;
  tol_ = std::min(tol_, (left_us - p_.reserve_us) / (remaining * p_.safety));
}

AdmitDecision DecideAdmit(double left_us, int full_steps, double begin_us, double iter_now_us,
                          double iter_joined_us, const Tolerance& in_flight, const RuleParams& p) {
  const double per = iter_joined_us * p.safety;
  const double need_full = begin_us + full_steps * per + p.reserve_us;
  if (need_full <= left_us) {
    if (iter_joined_us <= in_flight.per_iteration_us()) return {Admission::kJoin, full_steps};
    // Joining now would push a row in flight past its deadline. Wait for the next boundary
    // (rows finish, the batch shrinks) if that still leaves this one its full steps.
    if (need_full <= left_us - iter_now_us * p.safety) return {Admission::kWait, 0};
    return {Admission::kJoin, full_steps};
  }
  // It cannot get its full steps. Refuse only if not even min_steps fit without the reserve.
  const double bare = std::floor((left_us - begin_us) / per);
  if (bare < p.min_steps) return {Admission::kRefuse, 0};
  if (!p.degrade) return {Admission::kJoin, full_steps};
  const double fit = std::floor((left_us - begin_us - p.reserve_us) / per);
  const int steps = static_cast<int>(
      std::clamp(fit, static_cast<double>(p.min_steps), static_cast<double>(full_steps)));
  // As PlanRow: join on the full schedule while its shortening can wait (the prediction is
  // cautious; it may finish whole). fit < full_steps here: the full steps did not fit.
  if (ShorteningCanWait(full_steps, static_cast<int>(std::max(fit, 0.0)), p))
    return {Admission::kJoin, full_steps, steps};
  return {Admission::kJoinShortened, steps};
}

}  // namespace morphd::server
