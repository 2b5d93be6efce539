// The DDPM and DDIM updates on Gaussian data, whose optimal noise predictor is analytic:
// for x0 ~ N(mu, s^2), x_t ~ N(sqrt(ab) mu, ab s^2 + 1 - ab) and
// E[eps | x_t] = sqrt(1 - ab) (x_t - sqrt(ab) mu) / (ab s^2 + 1 - ab).
// With this predictor every sampler step is affine in x plus Gaussian noise,
//   x' = a x + b + sigma z,  so  mean' = a mean + b,  var' = a^2 var + sigma^2,
// and the exact moments of the discrete chain follow in closed form (computed here in double
// from the schedule, independently of the float code under test). The sample moments of the
// implementation must match them within statistical tolerances; and 60-step DDPM on the
// default cosine schedule must land on the data's own mean and variance.
#include "models/sampler.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using SamplerTest = morphd::testing::LogCheckedTest;

constexpr double kMu = 0.7, kS = 0.5;
constexpr int kN = 20000;  // samples: standard error of the mean 0.0035, of the variance ~0.0025

float OptimalEps(const Schedule& s, int t, float x) {
  const double ab = s.alpha_bar(t);
  return static_cast<float>(std::sqrt(1 - ab) * (x - std::sqrt(ab) * kMu) /
                            (ab * kS * kS + 1 - ab));
}

struct Moments {
  double mean, var;
};

// Sample moments of the float implementation (kN samples) and the exact chain moments.
void SampleMoments(const Schedule& s, bool ddim, int steps, float eta, Moments* sample,
                   Moments* exact) {
  Rng rng(42);
  const int K = s.steps();
  std::vector<int> ts(steps);
  if (ddim) {
    Schedule::DdimTimesteps(K, steps, ts.data());
  } else {
    for (int i = 0; i < K; ++i) ts[i] = K - 1 - i;
  }
  double sum = 0, sum2 = 0;
  for (int n = 0; n < kN; ++n) {
    float x = static_cast<float>(rng.Normal());
    for (int i = 0; i < steps; ++i) {
      const float eps = OptimalEps(s, ts[i], x);
      if (ddim)
        DdimUpdate(MakeDdimCoeffs(s, ts[i], i + 1 < steps ? ts[i + 1] : -1, eta), &x, &eps, 1, rng);
      else
        DdpmUpdate(MakeDdpmCoeffs(s, ts[i]), &x, &eps, 1, rng);
    }
    sum += x;
    sum2 += double(x) * x;
  }
  sample->mean = sum / kN;
  sample->var = sum2 / kN - sample->mean * sample->mean;
  // Closed form, double precision, straight from the formulas in models/sampler.h.
  double mean = 0, var = 1;
  for (int i = 0; i < steps; ++i) {
    const int t = ts[i];
    const double ab = s.alpha_bar(t);
    const double g = std::sqrt(1 - ab) / (ab * kS * kS + 1 - ab);  // eps = g (x - sqrt(ab) mu)
    double a, b, sigma;
    if (!ddim) {
      const double ca = 1 / std::sqrt(s.alpha(t)), ce = s.beta(t) / std::sqrt(1 - ab);
      a = ca * (1 - ce * g);
      b = ca * ce * g * std::sqrt(ab) * kMu;
      sigma = t > 0 ? std::sqrt(s.beta(t)) : 0;
    } else {
      const double abp = s.alpha_bar_or_one(i + 1 < steps ? ts[i + 1] : -1);
      sigma = eta * std::sqrt((1 - abp) / (1 - ab)) * std::sqrt(1 - ab / abp);
      const double dir = std::sqrt(1 - abp - sigma * sigma);
      const double c = dir - std::sqrt(abp) * std::sqrt(1 - ab) / std::sqrt(ab);
      a = std::sqrt(abp) / std::sqrt(ab) + c * g;
      b = -c * g * std::sqrt(ab) * kMu;
    }
    mean = a * mean + b;
    var = a * a * var + sigma * sigma;
  }
  *exact = {mean, var};
}

TEST_F(SamplerTest, GaussianMomentsMatchTheExactChain) {
  for (auto kind : {proto::DiffusionSchedule::COSINE, proto::DiffusionSchedule::LINEAR}) {
    proto::DiffusionSchedule c;
    c.set_beta_schedule(kind);
    const Schedule s(c);
    struct Case { bool ddim; int steps; float eta; };
    for (const Case& k : {Case{false, 60, 0.f}, Case{true, 60, 1.f}, Case{true, 60, 0.f},
                          Case{true, 10, 0.f}, Case{true, 10, 0.5f}, Case{true, 1, 0.f}}) {
      Moments got, want;
      SampleMoments(s, k.ddim, k.steps, k.eta, &got, &want);
      const std::string what =
          std::string(kind == proto::DiffusionSchedule::COSINE ? "cosine" : "linear") +
          (k.ddim ? " ddim" : " ddpm") + " steps " + std::to_string(k.steps) + " eta " +
          std::to_string(k.eta) + ": exact mean " + std::to_string(want.mean) + " var " +
          std::to_string(want.var);
      // Tolerances: 5 standard errors of the mean, 5 % of the variance (its standard error
      // is sqrt(2/N) = 1 % for Gaussian samples).
      EXPECT_NEAR(got.mean, want.mean, 5 * std::sqrt(want.var / kN) + 1e-4) << what;
      EXPECT_NEAR(got.var, want.var, 0.05 * want.var + 1e-5) << what;
      // DDPM with K = 60 on the default cosine schedule recovers the data distribution.
      if (!k.ddim && kind == proto::DiffusionSchedule::COSINE) {
        EXPECT_NEAR(want.mean, kMu, 0.01) << what;
        EXPECT_NEAR(want.var, kS * kS, 0.015) << what;
        EXPECT_NEAR(got.var, kS * kS, 0.02) << what;
      }
    }
  }
}

// A wrong predictor (ignoring the data mean) is caught by the same bounds: the test can fail.
TEST_F(SamplerTest, WrongPredictorIsDetected) {
  proto::DiffusionSchedule c;
  const Schedule s(c);
  Rng rng(1);
  double sum = 0;
  for (int n = 0; n < 2000; ++n) {
    float x = static_cast<float>(rng.Normal());
    for (int t = 59; t >= 0; --t) {
      const float eps = static_cast<float>(std::sqrt(1 - s.alpha_bar(t)) * x);  // N(0,1) data
      DdpmUpdate(MakeDdpmCoeffs(s, t), &x, &eps, 1, rng);
    }
    sum += x;
  }
  EXPECT_GT(std::abs(sum / 2000 - kMu), 0.5);
}

// The clipped-x0 form of the DDPM step has the eq. 3 mean whenever nothing is clipped, and
// bounds the result when the predicted noise is wrong at the last cosine step (beta 0.999).
TEST_F(SamplerTest, DdpmX0ClipKeepsTheMeanAndBoundsAWrongPrediction) {
  proto::DiffusionSchedule off, on;
  off.set_x0_clip(0);
  on.set_x0_clip(5);
  const Schedule s_off(off), s_on(on);
  EXPECT_EQ(proto::DiffusionSchedule().x0_clip(), 5);  // the default is on
  Rng r1(3), r2(3);
  for (int t = 0; t < 60; ++t) {
    float a = 0.3f, b = 0.3f;
    const float eps = OptimalEps(s_off, t, a);
    DdpmUpdate(MakeDdpmCoeffs(s_off, t), &a, &eps, 1, r1);
    DdpmUpdate(MakeDdpmCoeffs(s_on, t), &b, &eps, 1, r2);
    EXPECT_NEAR(a, b, 2e-4 * std::max(1.f, std::abs(a))) << "t " << t;
  }
  // An error of 0.5 in the predicted noise at t = K-1.
  const int t = 59;
  Rng r3(4), r4(4);
  float a = 1.0f, b = 1.0f;
  const float eps = OptimalEps(s_off, t, a) + 0.5f;
  DdpmUpdate(MakeDdpmCoeffs(s_off, t), &a, &eps, 1, r3);
  DdpmUpdate(MakeDdpmCoeffs(s_on, t), &b, &eps, 1, r4);
  EXPECT_GT(std::abs(a), 8.f);  // amplified by 1/sqrt(alpha) ~ 30
  EXPECT_LT(std::abs(b), 4.f);  // a clipped x0 keeps the step near the noise level
}

// A denoiser that predicts x0 (DiffusionSchedule.prediction SAMPLE): given the x0 that matches
// the optimal noise, x0 = (x_t - sqrt(1 - ab) eps) / sqrt(ab), every DDPM and DDIM step (clip
// off and on, eta 0 and 1, the same noise draws) equals the noise-predicting step, so the
// analytic moment checks above hold for it too. A wrong x0 moves the step: the check can fail.
TEST_F(SamplerTest, SamplePredictionStepsEqualTheNoiseSteps) {
  for (double clip : {0.0, 5.0}) {
    proto::DiffusionSchedule ce, cs;
    ce.set_x0_clip(clip);
    cs.set_x0_clip(clip);
    cs.set_prediction(proto::DiffusionSchedule::SAMPLE);
    const Schedule se(ce), ss(cs);
    ASSERT_FALSE(se.predicts_sample());
    ASSERT_TRUE(ss.predicts_sample());
    for (int ddim = 0; ddim < 2; ++ddim) {
      for (float eta : {0.f, 1.f}) {
        Rng r1(7), r2(7);
        float a = 1.3f, b = 1.3f;  // one chain each, fed the matching predictions
        for (int t = 59; t >= 0; --t) {
          const float eps = OptimalEps(se, t, a);
          const float x0 = static_cast<float>((b - std::sqrt(1 - ss.alpha_bar(t)) * eps) /
                                              std::sqrt(ss.alpha_bar(t)));
          if (ddim) {
            DdimUpdate(MakeDdimCoeffs(se, t, t - 1, eta), &a, &eps, 1, r1);
            DdimUpdate(MakeDdimCoeffs(ss, t, t - 1, eta), &b, &x0, 1, r2);
          } else {
            DdpmUpdate(MakeDdpmCoeffs(se, t), &a, &eps, 1, r1);
            DdpmUpdate(MakeDdpmCoeffs(ss, t), &b, &x0, 1, r2);
          }
          ASSERT_NEAR(a, b, 2e-3 * std::max(1.f, std::abs(a)))
              << "clip " << clip << (ddim ? " ddim" : " ddpm") << " eta " << eta << " t " << t;
        }
      }
    }
    // The last step (t = 0) of a sample-predicting DDPM returns its x0 exactly: no noise, and
    // the posterior mean's weight on x_t is 0.
    Rng r(9);
    float x = 0.9f;
    const float x0 = -0.25f;
    DdpmUpdate(MakeDdpmCoeffs(ss, 0), &x, &x0, 1, r);
    EXPECT_NEAR(x, x0, 1e-6);
    // A wrong x0 gives a different step.
    float y = 0.9f, z = 0.9f;
    const float wrong = x0 + 0.5f;
    Rng r3(9), r4(9);
    DdpmUpdate(MakeDdpmCoeffs(ss, 30), &y, &x0, 1, r3);
    DdpmUpdate(MakeDdpmCoeffs(ss, 30), &z, &wrong, 1, r4);
    EXPECT_GT(std::abs(y - z), 0.01);
  }
}

}  // namespace
}  // namespace morphd::models
