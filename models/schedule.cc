#include "models/schedule.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace morphd::models {

Schedule::Schedule(const proto::DiffusionSchedule& c) {
  const int K = c.steps();
  if (K < 1 || K > 10000)
    throw std::invalid_argument("schedule.steps must be in 1..10000, got " + std::to_string(K));
  beta_.resize(K);
  if (c.beta_schedule() == proto::DiffusionSchedule::LINEAR) {
    if (!(c.beta_start() > 0 && c.beta_start() < 1 && c.beta_end() > 0 && c.beta_end() < 1))
      throw std::invalid_argument("schedule.beta_start and beta_end must be in (0, 1), got " +
                                  std::to_string(c.beta_start()) + ", " +
                                  std::to_string(c.beta_end()));
    for (int k = 0; k < K; ++k)
      beta_[k] = K == 1 ? c.beta_end()
                        : c.beta_start() + (c.beta_end() - c.beta_start()) * k / (K - 1.0);
  } else {
    if (!(c.max_beta() > 0 && c.max_beta() < 1))
      throw std::invalid_argument("schedule.max_beta must be in (0, 1), got " +
                                  std::to_string(c.max_beta()));
    if (!(c.cosine_s() >= 0 && c.cosine_s() < 1))
      throw std::invalid_argument("schedule.cosine_s must be in [0, 1), got " +
                                  std::to_string(c.cosine_s()));
    const double s = c.cosine_s();
    auto f = [&](double t) {
      const double v = std::cos((t / K + s) / (1 + s) * M_PI / 2);
      return v * v;
    };
    for (int k = 0; k < K; ++k) beta_[k] = std::min(1.0 - f(k + 1) / f(k), c.max_beta());
  }
  alpha_bar_.resize(K);
  double prod = 1.0;
  for (int k = 0; k < K; ++k) {
    prod *= 1.0 - beta_[k];
    alpha_bar_[k] = prod;
  }
  if (!(c.x0_clip() >= 0))
    throw std::invalid_argument("schedule.x0_clip must be >= 0, got " +
                                std::to_string(c.x0_clip()));
  x0_clip_ = c.x0_clip();
  predicts_sample_ = c.prediction() == proto::DiffusionSchedule::SAMPLE;
}

void Schedule::DdimTimesteps(int K, int S, int* out) {
  for (int i = 0; i < S; ++i) out[S - 1 - i] = static_cast<int>((int64_t{i + 1} * K) / S) - 1;
}

void Schedule::ShortenedTimesteps(int t_now, int S, int* out) {
  // j = 0 .. S-1: t_now * (S - j) / S, rounded down; distinct because S <= t_now + 1.
  for (int j = 0; j < S; ++j)
    out[j] = static_cast<int>((int64_t{t_now + 1} * (S - j)) / S) - 1;
}

}  // namespace morphd::models
