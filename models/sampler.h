// The per-row denoising updates, shared by the batched Workspace, the reference path and the
// sampler tests (which drive them with an analytic noise predictor). Normalised units.
//   DDPM (paper eq. 3): x_{t-1} = (x_t - beta_t / sqrt(1 - abar_t) eps) / sqrt(alpha_t) + sigma_t z,
//                       sigma_t = sqrt(beta_t), no noise at t = 0. With an x0 clip (schedule
//                       x0_clip > 0) the same mean is computed as the posterior mean of a
//                       clipped x0: x0 = clip((x_t - sqrt(1 - abar_t) eps) / sqrt(abar_t)),
//                       mean = sqrt(abar_{t-1}) beta_t / (1 - abar_t) x0
//                            + sqrt(alpha_t) (1 - abar_{t-1}) / (1 - abar_t) x_t
//                       (identical to eq. 3 whenever nothing is clipped).
//   DDIM (Song et al.): x0 = (x_t - sqrt(1 - abar_t) eps) / sqrt(abar_t)  (optionally clipped),
//                       x_prev = sqrt(abar_prev) x0 + sqrt(1 - abar_prev - s^2) eps + s z,
//                       s = eta sqrt((1 - abar_prev)/(1 - abar_t)) sqrt(1 - abar_t/abar_prev).
//   A denoiser that predicts x0 (schedule predicts_sample()): `out` is x0 itself (clipped when
//   the clip is on). DDPM takes the posterior mean above of that x0; DDIM uses that x0 and the
//   noise it implies, eps = (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t). With the x0 and noise
//   that match each other, both forms give the same step (tested).
// Pure functions; no allocation.
#pragma once

#include <algorithm>
#include <cmath>

#include "models/rng.h"
#include "models/schedule.h"

namespace morphd::models {

struct DdpmCoeffs {
  float inv_sqrt_alpha, eps_scale, sigma;
  float clip;                  // 0: the eps form above; else the clipped-x0 posterior form
  float sqrt_ab, sqrt_1mab;    // x0 = (x_t - sqrt_1mab eps) / sqrt_ab
  float c_x0, c_xt;            // mean = c_x0 x0 + c_xt x_t
  bool sample;                 // the network's output is x0, not the noise
};
inline DdpmCoeffs MakeDdpmCoeffs(const Schedule& s, int t) {
  const double ab = s.alpha_bar(t), abp = s.alpha_bar_or_one(t - 1);
  return {static_cast<float>(1.0 / std::sqrt(s.alpha(t))),
          static_cast<float>(s.beta(t) / std::sqrt(1.0 - ab)),
          t > 0 ? static_cast<float>(std::sqrt(s.beta(t))) : 0.f,
          static_cast<float>(s.x0_clip()),
          static_cast<float>(std::sqrt(ab)),
          static_cast<float>(std::sqrt(1.0 - ab)),
          static_cast<float>(std::sqrt(abp) * s.beta(t) / (1.0 - ab)),
          static_cast<float>(std::sqrt(s.alpha(t)) * (1.0 - abp) / (1.0 - ab)),
          s.predicts_sample()};
}
// x <- DDPM step from the network's output `eps` (the noise, or x0 when c.sample); draws one
// normal per value from rng when sigma > 0.
inline void DdpmUpdate(const DdpmCoeffs& c, float* x, const float* eps, int n, Rng& rng) {
  for (int i = 0; i < n; ++i) {
    float v;
    if (c.sample) {
      const float x0 = c.clip > 0.f ? std::clamp(eps[i], -c.clip, c.clip) : eps[i];
      v = c.c_x0 * x0 + c.c_xt * x[i];
    } else if (c.clip > 0.f) {
      const float x0 = std::clamp((x[i] - c.sqrt_1mab * eps[i]) / c.sqrt_ab, -c.clip, c.clip);
      v = c.c_x0 * x0 + c.c_xt * x[i];
    } else {
      v = c.inv_sqrt_alpha * (x[i] - c.eps_scale * eps[i]);
    }
    if (c.sigma > 0.f) v += c.sigma * static_cast<float>(rng.Normal());
    x[i] = v;
  }
}

struct DdimCoeffs {
  float sqrt_ab, sqrt_1mab, sqrt_ab_prev, dir, sigma, clip;
  bool sample;  // the network's output is x0, not the noise
};
inline DdimCoeffs MakeDdimCoeffs(const Schedule& s, int t, int t_prev, float eta) {
  const double ab = s.alpha_bar(t), abp = s.alpha_bar_or_one(t_prev);
  const double sigma =
      eta == 0.f ? 0.0 : eta * std::sqrt((1 - abp) / (1 - ab)) * std::sqrt(1 - ab / abp);
  return {static_cast<float>(std::sqrt(ab)), static_cast<float>(std::sqrt(1 - ab)),
          static_cast<float>(std::sqrt(abp)),
          static_cast<float>(std::sqrt(std::max(0.0, 1 - abp - sigma * sigma))),
          static_cast<float>(sigma), static_cast<float>(s.x0_clip()), s.predicts_sample()};
}
inline void DdimUpdate(const DdimCoeffs& c, float* x, const float* out, int n, Rng& rng) {
  for (int i = 0; i < n; ++i) {
    float x0 = c.sample ? out[i] : (x[i] - c.sqrt_1mab * out[i]) / c.sqrt_ab;
    if (c.clip > 0.f) x0 = std::clamp(x0, -c.clip, c.clip);
    const float eps = c.sample ? (x[i] - c.sqrt_ab * x0) / c.sqrt_1mab : out[i];
    float v = c.sqrt_ab_prev * x0 + c.dir * eps;
    if (c.sigma > 0.f) v += c.sigma * static_cast<float>(rng.Normal());
    x[i] = v;
  }
}

}  // namespace morphd::models
