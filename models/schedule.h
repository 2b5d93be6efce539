// The DDPM noise schedule (paper eq. 1-3): K betas, alphas and cumulative products, and the
// DDIM timestep subsets. Timesteps are 0-based: k = 0..K-1; the noisy action at timestep k is
//   x_k = sqrt(alphabar_k) x_0 + sqrt(1 - alphabar_k) eps,   alphabar_k = prod_{i<=k} (1 - beta_i)
// and one DDPM step from timestep k gives x_{k-1} (x_{-1} is the clean action).
// Beta schedules (proto/model.proto DiffusionSchedule):
//   LINEAR: beta_k = beta_start + (beta_end - beta_start) k / (K - 1)
//   COSINE: f(t) = cos^2((t/K + s)/(1 + s) pi/2), beta_k = min(1 - f(k+1)/f(k), max_beta)
// Immutable; no allocation after construction.
#pragma once

#include <vector>

#include "proto/model.pb.h"

namespace morphd::models {

class Schedule {
 public:
  Schedule() = default;
  // Throws std::invalid_argument naming the bad field (steps < 1, betas outside (0, 1), ...).
  explicit Schedule(const proto::DiffusionSchedule& config);

  int steps() const { return static_cast<int>(beta_.size()); }  // K
  double beta(int k) const { return beta_[k]; }
  double alpha(int k) const { return 1.0 - beta_[k]; }
  double alpha_bar(int k) const { return alpha_bar_[k]; }      // k = -1 gives 1
  double alpha_bar_or_one(int k) const { return k < 0 ? 1.0 : alpha_bar_[k]; }
  double x0_clip() const { return x0_clip_; }  // 0 = off
  // The denoiser predicts x0 (DiffusionSchedule.prediction SAMPLE), not the noise.
  bool predicts_sample() const { return predicts_sample_; }

  // The S timesteps a DDIM sampler with S steps visits, descending (first K-1, evenly spaced:
  // t_i = floor((i + 1) K / S) - 1 for i = S-1 .. 0). 1 <= S <= K; writes S values.
  static void DdimTimesteps(int K, int S, int* out);
  // S timesteps evenly spaced from t_now down to 0 (t_now first), S <= t_now + 1.
  static void ShortenedTimesteps(int t_now, int S, int* out);

 private:
  std::vector<double> beta_;
  std::vector<double> alpha_bar_;
  double x0_clip_ = 0.0;
  bool predicts_sample_ = false;
};

}  // namespace morphd::models
