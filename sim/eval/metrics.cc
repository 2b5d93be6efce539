#include "sim/eval/metrics.h"

#include <cmath>
#include <limits>

namespace morphd::eval {
namespace {

// Agreements and comparisons of ticks[begin, end) against the schedule shifted by `shift`.
std::pair<int, int> Agree(const std::vector<TickRecord>& ticks, size_t begin, size_t end,
                          double shift, double duty) {
  int agree = 0, total = 0;
  for (size_t i = begin; i < end; ++i) {
    const TickRecord& t = ticks[i];
    for (int leg = 0; leg < kNumLegs; ++leg) {
      agree += ScheduledStance(t.theta, t.clock, shift, leg, duty) == t.contact[leg];
      ++total;
    }
  }
  return {agree, total};
}

std::pair<int, int> BestAgree(const std::vector<TickRecord>& ticks, size_t begin, size_t end,
                              bool align, double duty) {
  if (!align) return Agree(ticks, begin, end, 0.0, duty);
  std::pair<int, int> best{-1, 0};
  constexpr int kShifts = 50;
  for (int k = 0; k < kShifts; ++k) {
    auto a = Agree(ticks, begin, end, static_cast<double>(k) / kShifts, duty);
    if (a.first > best.first) best = a;
  }
  return best;
}

}  // namespace

bool ScheduledStance(const std::array<float, 3>& theta, double clock, double shift, int leg,
                     double duty) {
  const auto off = LegPhaseOffsets(theta);
  double p = clock + shift + off[leg];
  p -= std::floor(p);
  return p < duty;
}

double GaitMatch(const std::vector<TickRecord>& ticks, size_t begin, size_t end, bool align,
                 double window_s, double duty) {
  if (end > ticks.size()) end = ticks.size();
  if (begin >= end) return 0.0;
  int agree = 0, total = 0;
  size_t w0 = begin;
  while (w0 < end) {
    size_t w1 = w0;
    while (w1 < end && ticks[w1].time - ticks[w0].time < window_s - 1e-9) ++w1;
    if (w1 == w0) w1 = w0 + 1;
    const auto a = BestAgree(ticks, w0, w1, align, duty);
    agree += a.first;
    total += a.second;
    w0 = w1;
  }
  return total ? static_cast<double>(agree) / total : 0.0;
}

EpisodeMetrics ComputeMetrics(const std::vector<TickRecord>& ticks, const MetricsOptions& o) {
  EpisodeMetrics m;
  if (ticks.empty()) return m;
  m.duration = ticks.back().time;
  m.survived = true;
  size_t end = ticks.size();
  for (size_t i = 0; i < ticks.size(); ++i)
    if (ticks[i].fallen) {
      m.survived = false;
      m.fall_time = ticks[i].time;
      end = i;
      break;
    }
  size_t begin = 0;
  while (begin < end && ticks[begin].time < o.steady_after_s - 1e-9) ++begin;
  m.n_steady_ticks = static_cast<int>(end - begin);

  // Velocity tracking and slip over the steady part.
  std::array<double, 3> sum_v{}, sum_c{}, sum_e2{};
  double slip_sum = 0;
  int slip_n = 0;
  for (size_t i = begin; i < end; ++i) {
    const TickRecord& t = ticks[i];
    const double v[3] = {t.lin_vel_body.x(), t.lin_vel_body.y(), t.ang_vel_body.z()};
    for (int a = 0; a < 3; ++a) {
      sum_v[a] += v[a];
      sum_c[a] += t.command[a];
      sum_e2[a] += (v[a] - t.command[a]) * (v[a] - t.command[a]);
    }
    for (int leg = 0; leg < kNumLegs; ++leg)
      if (t.contact[leg] && i > 0 && ticks[i - 1].contact[leg]) {
        slip_sum += t.foot_slip[leg];
        ++slip_n;
      }
  }
  const double n = std::max<double>(1.0, static_cast<double>(end - begin));
  for (int a = 0; a < 3; ++a) {
    m.mean_velocity[a] = sum_v[a] / n;
    m.mean_command[a] = sum_c[a] / n;
    m.mean_error[a] = m.mean_velocity[a] - m.mean_command[a];
    m.rms_error[a] = std::sqrt(sum_e2[a] / n);
  }
  m.foot_slip = slip_n ? slip_sum / slip_n : 0.0;

  // Gait match.
  m.gait_match_aligned = !ticks.front().clock_from_controller;
  m.gait_match = GaitMatch(ticks, begin, end, m.gait_match_aligned, o.align_window_s, o.duty);

  // Settling after each gait change: cycles (of the new gait) until `settle_cycles`
  // consecutive one-cycle windows match it at >= settle_threshold.
  double settle_sum = 0;
  for (size_t change = 1; change < end; ++change) {
    if (ticks[change].gait == ticks[change - 1].gait) continue;
    const double f = ticks[change].gait_frequency;
    const double dt = ticks[change].time - ticks[change - 1].time;
    const size_t n_cycle = std::max<size_t>(1, static_cast<size_t>(std::lround(1.0 / (f * dt))));
    size_t seg_end = change + 1;
    while (seg_end < end && ticks[seg_end].gait == ticks[change].gait) ++seg_end;
    double cycles = std::numeric_limits<double>::infinity();
    for (size_t s = change; s + o.settle_cycles * n_cycle <= seg_end; ++s) {
      bool ok = true;
      for (int c = 0; c < o.settle_cycles && ok; ++c) {
        const auto a = BestAgree(ticks, s + c * n_cycle, s + (c + 1) * n_cycle,
                                 m.gait_match_aligned, o.duty);
        ok = a.second > 0 && static_cast<double>(a.first) / a.second >= o.settle_threshold;
      }
      if (ok) {
        cycles = (ticks[s].time - ticks[change].time) * f;
        break;
      }
    }
    m.settle_each.push_back(cycles);
    settle_sum += cycles;
  }
  if (!m.settle_each.empty()) m.settle_cycles = settle_sum / m.settle_each.size();
  return m;
}

}  // namespace morphd::eval
