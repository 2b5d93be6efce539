#include "models/policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <tuple>
#include <vector>

#include "models/kernels.h"
#include "models/layout.h"
#include "models/model_file.h"

#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using ::testing::HasSubstr;
using testing::RandomInput;
using PolicyTest = morphd::testing::LogCheckedTest;

std::shared_ptr<const Policy> RandomPolicy(bool diffusion = true, uint64_t seed = 7) {
  proto::ModelArchitecture arch;
  arch.set_diffusion(diffusion);
  return Policy::CreateRandom(arch, seed);
}

using Act = std::array<float, 12>;

Act SampleAlone(const Policy& p, const obs::PolicyInput& in, const SampleOptions& o) {
  Workspace ws(p, 1);
  Act a{};
  EXPECT_TRUE(Sample(p, ws, in, o, a));
  return a;
}

TEST_F(PolicyTest, RandomPolicyBasics) {
  auto p = RandomPolicy();
  EXPECT_EQ(p->diffusion_steps(), 60);
  EXPECT_TRUE(p->is_diffusion());
  EXPECT_THAT(p->identity(), HasSubstr("morphdloco-"));
  EXPECT_EQ(p->meta().tensors(0).data_size(), 0);  // stripped
  EXPECT_EQ(p->meta().tensors(0).name(), "gru.w_ih");
  EXPECT_FALSE(RandomPolicy(false)->is_diffusion());
  EXPECT_NE(RandomPolicy(true, 1)->identity(), RandomPolicy(true, 2)->identity());
}

TEST_F(PolicyTest, SampleIsReproducibleFromSeed) {
  auto p = RandomPolicy();
  const auto in = RandomInput(3);
  SampleOptions o;
  o.seed = 11;
  const Act a = SampleAlone(*p, in, o), b = SampleAlone(*p, in, o);
  EXPECT_EQ(a, b);
  o.seed = 12;
  EXPECT_NE(SampleAlone(*p, in, o), a);
}

TEST_F(PolicyTest, FastPathMatchesPlainReference) {
  for (bool diffusion : {true, false}) {
    proto::ModelArchitecture arch;
    arch.set_diffusion(diffusion);
    auto p = Policy::CreateRandom(arch, 7, LoadOptions{HiddenWeights::kFp32});
    EXPECT_EQ(p->hidden_weights(), HiddenWeights::kFp32);
    for (int kind = 0; kind < 3; ++kind) {
      SampleOptions o;
      o.seed = 5 + kind;
      if (kind == 1) o = {SamplerKind::kDdim, 10, 0.f, 9};
      if (kind == 2) o = {SamplerKind::kDdim, 16, 1.f, 9};
      const auto in = RandomInput(20 + kind, kind);
      const Act fast = SampleAlone(*p, in, o);
      Act ref{};
      ASSERT_TRUE(SampleReference(*p, in, o, ref));
      for (int i = 0; i < 12; ++i)
        EXPECT_NEAR(fast[i], ref[i], 1e-4 * (1 + std::abs(ref[i]))) << diffusion << kind << i;
    }
  }
}

// A random model file of the paper's sizes; round_hidden: hidden layers 1..L-2 rounded to
// halves (what HiddenWeights::kFp16 computes with).
proto::ModelFile RandomFile(bool diffusion, uint64_t seed, bool round_hidden) {
  proto::ModelArchitecture arch;
  arch.set_diffusion(diffusion);
  const Layout L = MakeLayout(arch);
  std::vector<float> params(L.total);
  InitParams(L, seed, params.data());
  for (int l = 1; round_hidden && l + 1 < L.layers; ++l) {
    const TensorSpec& t = L.tensors[L.mlp_w[l]];
    for (size_t i = t.offset; i < t.offset + t.size(); ++i)
      params[i] = kernels::HalfRound(params[i]);
  }
  return ModelFileFromParams(arch, params);
}

// HiddenWeights::kFp16 (the default) computes with the hidden weights rounded to halves: it
// equals kFp32 on a file whose hidden weights were rounded beforehand (1e-5; only the storage
// differs: halves at small batches, fp32 copies of the same values at large ones), and so the
// fp32 reference on that file (1e-4, as FastPathMatchesPlainReference). How far the rounding
// itself moves the actions of a trained model: ShippedModelActionsBarelyMoveWithHalfWeights.
TEST_F(PolicyTest, HalfHiddenWeightsEqualFp32OnRoundedWeights) {
  if (const char* e = std::getenv("MORPHD_HIDDEN_WEIGHTS"); e && std::string(e) == "fp32")
    GTEST_SKIP() << "MORPHD_HIDDEN_WEIGHTS=fp32 forces full-precision hidden layers";
  for (bool diffusion : {true, false}) {
    auto half = Policy::FromModelFile(RandomFile(diffusion, 7, false));
    ASSERT_EQ(half->hidden_weights(), HiddenWeights::kFp16);
    auto pre = Policy::FromModelFile(RandomFile(diffusion, 7, true), {HiddenWeights::kFp32});
    ASSERT_EQ(pre->hidden_weights(), HiddenWeights::kFp32);
    for (int kind = 0; kind < 3; ++kind) {
      SampleOptions o;
      o.seed = 5 + kind;
      if (kind == 1) o = {SamplerKind::kDdim, 10, 0.f, 9};
      if (kind == 2) o = {SamplerKind::kDdim, 16, 1.f, 9};
      for (int input = 0; input < 3; ++input) {
        const auto in = RandomInput(20 + kind * 4 + input, input);
        const Act a = SampleAlone(*half, in, o), b = SampleAlone(*pre, in, o);
        Act ref_pre{};
        ASSERT_TRUE(SampleReference(*pre, in, o, ref_pre));
        for (int i = 0; i < 12; ++i) {
          EXPECT_NEAR(a[i], b[i], 1e-5 * (1 + std::abs(b[i]))) << diffusion << kind << i;
          EXPECT_NEAR(a[i], ref_pre[i], 1e-4 * (1 + std::abs(ref_pre[i])))
              << diffusion << kind << i;
        }
      }
    }
  }
  // A hidden weight beyond a half's range: the policy loads as kFp32 and still samples.
  proto::ModelFile big = RandomFile(true, 7, false);
  const Layout L = MakeLayout(big.architecture());
  big.mutable_tensors(L.mlp_w[2])->set_data(5, 1e5f);
  auto p = Policy::FromModelFile(big);
  EXPECT_EQ(p->hidden_weights(), HiddenWeights::kFp32);
  Act a{};
  Workspace ws(*p, 1);
  Sample(*p, ws, RandomInput(1), SampleOptions{}, a);
}

// The shipped trained model: its actions with the hidden weights in half precision against the
// fp32 reference on its own weights, physical units (rad), with the same noise: per joint at
// most 1e-3 rad for DDPM-60 and 2e-2 rad for DDIM-10 (eta 0: its first step divides the noise
// estimate's error by sqrt(abar) of the last timestep), and on average under a tenth of how
// far the sampler's own noise moves them (the same input with another seed).
TEST_F(PolicyTest, ShippedModelActionsBarelyMoveWithHalfWeights) {
  if (const char* e = std::getenv("MORPHD_HIDDEN_WEIGHTS"); e && std::string(e) == "fp32")
    GTEST_SKIP() << "MORPHD_HIDDEN_WEIGHTS=fp32 forces full-precision hidden layers";
  const std::string path = std::string(MORPHD_SOURCE_DIR) + "/models/policies/default.model";
  auto half = Policy::LoadFile(path);
  ASSERT_EQ(half->hidden_weights(), HiddenWeights::kFp16);
  for (SampleOptions o : {SampleOptions{}, SampleOptions{SamplerKind::kDdim, 10, 0.f, 0}}) {
    if (o.kind == SamplerKind::kDdpm) o.steps = half->diffusion_steps();
    const double tol = o.kind == SamplerKind::kDdpm ? 1e-3 : 2e-2;
    double worst = 0, sum = 0, seed_sum = 0;
    int n = 0;
    for (int input = 0; input < 12; ++input) {
      const auto in = RandomInput(50 + input, input);
      o.seed = 100 + input;
      const Act a = SampleAlone(*half, in, o);
      Act ref{};
      ASSERT_TRUE(SampleReference(*half, in, o, ref));
      o.seed = 200 + input;
      Act other{};
      ASSERT_TRUE(SampleReference(*half, in, o, other));
      for (int i = 0; i < 12; ++i) {
        const double d = std::abs(double(a[i]) - ref[i]);
        EXPECT_LT(d, tol) << SamplerName(o.kind) << " input " << input << " joint " << i;
        worst = std::max(worst, d);
        sum += d;
        seed_sum += std::abs(double(other[i]) - ref[i]);
        ++n;
      }
    }
    EXPECT_LT(sum, 0.1 * seed_sum) << SamplerName(o.kind);
    std::printf("%s-%d, fp16 hidden weights vs fp32: max |a - ref| %.3g rad, mean %.3g rad; "
                "another seed moves them by %.3g rad on average\n",
                SamplerName(o.kind), o.steps, worst, sum / n, seed_sum / n);
  }
}

// The contract the server relies on: a row in a mixed batch equals the row sampled alone.
TEST_F(PolicyTest, MixedBatchRowEqualsRowAlone) {
  auto p = RandomPolicy();
  for (int threads : {1, 2}) {
    constexpr int kRows = 40;
    Workspace ws(*p, kRows, threads);
    std::vector<obs::PolicyInput> inputs;
    std::vector<SampleOptions> opts;
    for (int r = 0; r < kRows; ++r) {
      inputs.push_back(RandomInput(100 + r, r));
      SampleOptions o;
      o.seed = 1000 + r;
      if (r % 3 == 1) o = {SamplerKind::kDdim, 1 + r % 20, 0.f, 1000u + r};
      if (r % 3 == 2) o = {SamplerKind::kDdim, 5 + r % 7, 0.5f, 1000u + r};
      opts.push_back(o);
    }
    // Rows join at different iterations, so they sit at different step indices.
    std::vector<int> active;
    int next = 0;
    for (int iter = 0; iter < 200 && (next < kRows || !active.empty()); ++iter) {
      for (int j = 0; j < 3 && next < kRows; ++j, ++next) {
        BeginRow(*p, ws, next, inputs[next], opts[next]);
        active.push_back(next);
      }
      StepRows(*p, ws, active);
      std::erase_if(active, [&](int r) { return RemainingSteps(ws, r) == 0; });
    }
    ASSERT_TRUE(active.empty());
    for (int r = 0; r < kRows; ++r) {
      Act batched{};
      ASSERT_TRUE(ReadAction(*p, ws, r, batched));
      const Act alone = SampleAlone(*p, inputs[r], opts[r]);
      for (int i = 0; i < 12; ++i) EXPECT_NEAR(batched[i], alone[i], 1e-5) << r << " " << i;
    }
  }
}

// Batches of >= 32 rows are cut over the Workspace's helper threads (16 rows a chunk at
// least): 40 rows make 2 chunks, so with 3 or 4 threads some helpers have no chunk. Every row
// still equals the row sampled alone, on any thread count.
TEST_F(PolicyTest, BatchesCutOverHelperThreadsEqualTheRowAlone) {
  auto p = RandomPolicy();
  constexpr int kRows = 40;
  std::vector<obs::PolicyInput> inputs;
  std::vector<SampleOptions> opts;
  std::vector<int> rows;
  for (int r = 0; r < kRows; ++r) {
    inputs.push_back(RandomInput(300 + r, r));
    SampleOptions o;
    o.seed = 3000 + r;
    if (r % 2 == 1) o = {SamplerKind::kDdim, 30 + r % 20, 0.3f, 3000u + r};
    opts.push_back(o);
    rows.push_back(r);
  }
  std::vector<Act> alone;
  for (int r = 0; r < kRows; ++r) alone.push_back(SampleAlone(*p, inputs[r], opts[r]));
  for (int threads : {1, 2, 3, 4}) {
    Workspace ws(*p, kRows, threads);
    for (int r = 0; r < kRows; ++r) BeginRow(*p, ws, r, inputs[r], opts[r]);
    for (int i = 0; i < 60; ++i) StepRows(*p, ws, rows);  // 40 rows for the first 30 steps
    for (int r = 0; r < kRows; ++r) {
      ASSERT_EQ(RemainingSteps(ws, r), 0) << threads << " " << r;
      Act batched{};
      ASSERT_TRUE(ReadAction(*p, ws, r, batched));
      for (int i = 0; i < 12; ++i)
        EXPECT_NEAR(batched[i], alone[r][i], 1e-5) << threads << " threads, row " << r << " " << i;
    }
  }
}

TEST_F(PolicyTest, ShortenRowFinishesWithDeterministicDdim) {
  auto p = RandomPolicy();
  Workspace ws(*p, 2);
  const auto in = RandomInput(4);
  SampleOptions o;
  o.seed = 3;
  BeginRow(*p, ws, 0, in, o);
  BeginRow(*p, ws, 1, in, o);
  const int rows[2] = {0, 1};
  for (int i = 0; i < 20; ++i) StepRows(*p, ws, rows);
  EXPECT_EQ(RemainingSteps(ws, 0), 40);
  ShortenRow(*p, ws, 0, 4);
  ShortenRow(*p, ws, 1, 4);
  EXPECT_EQ(RemainingSteps(ws, 0), 4);
  for (int i = 0; i < 4; ++i) StepRows(*p, ws, rows);
  EXPECT_EQ(RemainingSteps(ws, 0), 0);
  Act a{}, b{};
  EXPECT_TRUE(ReadAction(*p, ws, 0, a));
  EXPECT_TRUE(ReadAction(*p, ws, 1, b));
  EXPECT_EQ(a, b);  // same seed, same path, and the shortened tail draws no noise
  // More steps than timesteps left: one per timestep.
  BeginRow(*p, ws, 0, in, o);
  for (int i = 0; i < 57; ++i) StepRows(*p, ws, std::span<const int>(rows, 1));
  ShortenRow(*p, ws, 0, 10);
  EXPECT_EQ(RemainingSteps(ws, 0), 3);
}

TEST_F(PolicyTest, BehaviourCloningIsOneDeterministicStep) {
  auto p = RandomPolicy(false);
  Workspace ws(*p, 1);
  const auto in = RandomInput(8);
  SampleOptions o;
  o.seed = 1;
  BeginRow(*p, ws, 0, in, o);
  EXPECT_EQ(RemainingSteps(ws, 0), 1);
  o.seed = 2;
  const Act a = SampleAlone(*p, in, o);
  o.seed = 3;
  EXPECT_EQ(SampleAlone(*p, in, o), a);
}

TEST_F(PolicyTest, SamplerOptionsFollowOneRule) {
  auto p = RandomPolicy();
  EXPECT_EQ(SamplerFromName("ddpm"), SamplerKind::kDdpm);
  EXPECT_EQ(SamplerFromName("ddim"), SamplerKind::kDdim);
  EXPECT_EQ(SamplerFromName("euler"), std::nullopt);
  EXPECT_STREQ(SamplerName(SamplerKind::kDdim), "ddim");
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f).steps, 60);
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdim, 0, 0.f).steps, 10);
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdim, 5, 0.5f).steps, 5);
  EXPECT_THAT([&] { ResolveSampleOptions(*p, SamplerKind::kDdim, 61, 0.f); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("steps: ddim takes 1..60 steps, got 61")));
  EXPECT_THAT([&] { ResolveSampleOptions(*p, SamplerKind::kDdim, 10, 1.5f); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("eta: must be in [0, 1]")));
}

// Warm start (SampleOptions::warm_start_steps): the chain starts at timestep k - 1 from the
// previous action in the history, noised, and runs only the steps left. With all weights zero
// the denoiser predicts eps = 0 exactly, so one deterministic DDIM step from timestep t returns
// x_t / sqrt(abar_t) (clipped): the starting point itself, which the test recomputes from the
// rng's first draws, the action normalisation and the schedule.
TEST_F(PolicyTest, WarmStartBeginsFromThePreviousActionNoisedAndRunsTheLastSteps) {
  proto::ModelArchitecture arch;
  const Layout L = MakeLayout(arch);
  proto::ModelFile file = ModelFileFromParams(arch, std::vector<float>(L.total, 0.f));
  auto* n = file.mutable_normalization();
  for (int i = 0; i < 12; ++i) {
    n->set_action_mean(i, 0.05f * i - 0.2f);
    n->set_action_std(i, 0.3f + 0.02f * i);
  }
  auto p = Policy::FromModelFile(file, LoadOptions{HiddenWeights::kFp32});
  const Schedule& sch = p->schedule();
  obs::PolicyInput in = RandomInput(4);
  float* prev = in.history.data() + (obs::kHistoryLength - 1) * obs::kStepDim + obs::kLastAction;
  for (int i = 0; i < 12; ++i) prev[i] = 0.1f * std::sin(1.0f + i);
  const double clip = sch.x0_clip();
  for (int k : {0, 1, 7, 30}) {
    const SampleOptions o = ResolveSampleOptions(*p, SamplerKind::kDdim, 1, 0.f, k);
    EXPECT_EQ(o.steps, 1);
    EXPECT_EQ(o.warm_start_steps, k);
    SampleOptions os = o;
    os.seed = 77;
    Workspace ws(*p, 1);
    Act a{};
    ASSERT_TRUE(Sample(*p, ws, in, os, a));
    Rng rng(77);
    const int t = k == 0 ? p->diffusion_steps() - 1 : k - 1;
    const double ab = sch.alpha_bar(t);
    for (int i = 0; i < 12; ++i) {
      const double mean = 0.05 * i - 0.2, std = 0.3 + 0.02 * i;
      const double x0 = k == 0 ? 0.0 : (prev[i] - mean) / std;  // cold: pure noise
      const double x = std::sqrt(ab) * x0 + std::sqrt(1 - ab) * rng.Normal();
      const double want = std::clamp(x / std::sqrt(ab), -clip, clip) * std + mean;
      EXPECT_NEAR(a[i], want, 1e-5 * (1 + std::abs(want))) << "k " << k << " joint " << i;
    }
    Act ref{};
    ASSERT_TRUE(SampleReference(*p, in, os, ref));
    for (int i = 0; i < 12; ++i) EXPECT_NEAR(ref[i], a[i], 1e-5) << k << i;
  }
  // k = 1 from a clean previous action: (nearly) that action back.
  SampleOptions o1 = ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 1);
  o1.seed = 3;
  const Act back = SampleAlone(*p, in, o1);
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(back[i], prev[i], 0.1) << i;
}

TEST_F(PolicyTest, WarmStartRunsOnlyTheLastStepsAndZeroIsTheColdStart) {
  auto p = RandomPolicy();
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 20).steps, 20);
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdim, 10, 0.f, 20).steps, 10);
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdim, 10, 0.f, 4).steps, 4);
  EXPECT_EQ(ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 0).steps, 60);
  EXPECT_THAT([&] { ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 61); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("warm_start_steps: 0 (off) or 1..60")));
  EXPECT_THAT([&] { ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, -1); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("warm_start_steps")));
  const auto in = RandomInput(9);
  Workspace ws(*p, 2);
  for (const auto& [kind, steps, k, want] :
       std::vector<std::tuple<SamplerKind, int, int, int>>{{SamplerKind::kDdpm, 0, 20, 20},
                                                           {SamplerKind::kDdpm, 0, 0, 60},
                                                           {SamplerKind::kDdim, 10, 20, 10},
                                                           {SamplerKind::kDdim, 10, 3, 3}}) {
    SampleOptions o = ResolveSampleOptions(*p, kind, steps, 0.f, k);
    o.seed = 5;
    BeginRow(*p, ws, 1, in, o);
    EXPECT_EQ(RemainingSteps(ws, 1), want) << k;
    int calls = 0;
    const int row = 1;
    while (RemainingSteps(ws, 1) > 0) StepRows(*p, ws, std::span<const int>(&row, 1)), ++calls;
    EXPECT_EQ(calls, want);
  }
  // Unresolved steps with a warm start are refused, not silently run.
  SampleOptions bad;
  bad.warm_start_steps = 20;  // steps still 60
  EXPECT_THAT([&] { BeginRow(*p, ws, 0, in, bad); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("warm_start_steps 20")));
  // The warm start changes the action; 0 is the cold start, bit for bit, and the same as the
  // plain reference path (FastPathMatchesPlainReference) with or without it.
  SampleOptions cold;
  cold.seed = 21;
  SampleOptions zero = ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 0);
  zero.seed = 21;
  SampleOptions warm = ResolveSampleOptions(*p, SamplerKind::kDdpm, 0, 0.f, 20);
  warm.seed = 21;
  const Act a_cold = SampleAlone(*p, in, cold), a_zero = SampleAlone(*p, in, zero);
  EXPECT_EQ(a_cold, a_zero);
  EXPECT_NE(SampleAlone(*p, in, warm), a_cold);
  auto p32 = Policy::CreateRandom(proto::ModelArchitecture(), 7, LoadOptions{HiddenWeights::kFp32});
  for (SampleOptions o : {warm, ResolveSampleOptions(*p, SamplerKind::kDdim, 10, 0.5f, 25)}) {
    o.seed = 8;
    const Act fast = SampleAlone(*p32, in, o);
    Act ref{};
    ASSERT_TRUE(SampleReference(*p32, in, o, ref));
    for (int i = 0; i < 12; ++i) EXPECT_NEAR(fast[i], ref[i], 1e-4 * (1 + std::abs(ref[i]))) << i;
  }
}

TEST_F(PolicyTest, RefusesBadOptionsAndRows) {
  auto p = RandomPolicy();
  Workspace ws(*p, 2);
  const auto in = RandomInput(1);
  SampleOptions o;
  o.steps = 10;
  try {
    BeginRow(*p, ws, 0, in, o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("steps: ddpm runs the model's K = 60 steps, got 10"));
  }
  o = {SamplerKind::kDdim, 61, 0.f, 0};
  EXPECT_THROW(BeginRow(*p, ws, 0, in, o), std::invalid_argument);
  o = {SamplerKind::kDdim, 10, 2.f, 0};
  EXPECT_THROW(BeginRow(*p, ws, 0, in, o), std::invalid_argument);
  o = {};
  EXPECT_THROW(BeginRow(*p, ws, 2, in, o), std::invalid_argument);
  const int row = 1;
  EXPECT_THROW(StepRows(*p, ws, std::span<const int>(&row, 1)), std::invalid_argument);
  proto::ModelArchitecture small;
  small.set_mlp_width(64);
  auto q = Policy::CreateRandom(small, 1);
  EXPECT_THROW(BeginRow(*q, ws, 0, in, o), std::invalid_argument);
  proto::ModelArchitecture bad;
  bad.set_mlp_width(100);
  try {
    Policy::CreateRandom(bad, 1);
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("mlp_width must be a multiple of 16"));
  }
}

TEST_F(PolicyTest, NonFiniteInputGivesFalseAndZeros) {
  auto p = RandomPolicy();
  Workspace ws(*p, 1);
  auto in = RandomInput(1);
  in.history[5] = std::nanf("");
  Act a{};
  a.fill(3.f);
  EXPECT_FALSE(Sample(*p, ws, in, SampleOptions{}, a));
  for (float v : a) EXPECT_EQ(v, 0.f);
}

}  // namespace
}  // namespace morphd::models
