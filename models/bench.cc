// `morphd bench policy`: inference latency and throughput of the policy and training
// throughput, each beside baselines measured in the same run:
//   - the plain reference path (models/policy.h SampleReference: per row, Eigen matrix-vector
//     products, encoders and the whole first layer recomputed at every step), and
//   - the machine's own Eigen matrix-product throughput for exactly the same shapes (the
//     roofline a GEMM-based implementation could reach), timed here.
// Timings take the best of several repetitions (the machine is shared). JSON on stdout and,
// with --json FILE, in that file.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "models/cli.h"
#include "models/kernels.h"
#include "models/policy.h"
#include "models/trainer.h"
#include "proto/cli.pb.h"
#include "proto/version.h"

namespace morphd::models {
namespace {

using Clock = std::chrono::steady_clock;
using MatF = Eigen::MatrixXf;

// Seconds per call of f: best of `reps` runs of enough calls to fill `min_s` seconds.
double TimePerCall(const std::function<void()>& f, double min_s, int reps) {
  f();  // warm-up
  int n = 1;
  for (;;) {
    const auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) f();
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    if (dt >= min_s / 4 || n >= (1 << 20)) break;
    n *= 2;
  }
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    int calls = 0;
    double dt = 0;
    do {
      for (int i = 0; i < n; ++i) f();
      calls += n;
      dt = std::chrono::duration<double>(Clock::now() - t0).count();
    } while (dt < min_s);
    best = std::min(best, dt / calls);
  }
  return best;
}

// Eigen's matrix products alone for the same shapes, in the active kernel set's translation
// unit (same ISA as the kernels): the roofline a GEMM-based implementation could reach.
struct GemmBound {
  std::unique_ptr<kernels::Products> p;
  GemmBound(const Layout& L, int K, int n, bool training)
      : p(kernels::Active().new_products(MakeNetShape(L), K, n, training)) {}
  void Run() { p->Run(); }
};

// Varied inputs: random history, the three Table I profiles, a trot or bound command.
obs::PolicyInput BenchInput(uint64_t seed) {
  static const float prof[3][9] = {{0.40f, 0.13f, 0.08f, 0.23f, 0.24f, 4.80f, 0.51f, 0.89f, 0.16f},
                                   {0.54f, 0.20f, 0.12f, 0.30f, 0.35f, 9.75f, 0.94f, 2.49f, 0.38f},
                                   {0.67f, 0.26f, 0.135f, 0.35f, 0.35f, 38.07f, 2.61f, 4.88f, 1.5f}};
  Rng rng(seed);
  obs::PolicyInput in;
  for (auto& v : in.history) v = static_cast<float>(0.5 * rng.Normal());
  for (int i = 0; i < 9; ++i) in.profile[i] = prof[seed % 3][i];
  in.command = {static_cast<float>(rng.Uniform()), 0.f, static_cast<float>(0.3 * rng.Normal())};
  in.gait = {seed % 2 ? 0.f : 0.5f, seed % 2 ? 0.5f : 0.f, 0.f};
  return in;
}

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

int RunPolicyBench(const std::vector<std::string>& args) {
  const cli::VerbUsage usage{
      "bench policy", "[--json FILE] [--quick] [--max_batch N] [--train_only] [--profile_b1 N]",
      "  One 60-step DDPM action at B = 1 on one thread; throughput (actions/s, GFLOP/s) for\n"
      "  B = 1..256; training samples/s at batch 4096 (--quick: 1024) on 1 and 2 threads.\n"
      "  Beside each: the plain reference path and Eigen's matrix-product throughput for the\n"
      "  same shapes in the same kernel set (MORPHD_KERNEL=generic|avx2|avx512 forces one).\n"
      "  --profile_b1 N: only N B = 1 DDPM-60 actions, no output (for callgrind/cachegrind).\n"};
  proto::BenchPolicyFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, args, nullptr, &flags)) return *rc;
  if (flags.max_batch() < 1 || flags.max_batch() > 4096)
    return cli::UsageError(usage, "--max_batch must be 1..4096");
  const std::string json_path = flags.json();
  const bool quick = flags.quick();
  const bool train_only = flags.train_only();
  const int max_b = flags.max_batch();
  if (flags.profile_b1() < 0) return cli::UsageError(usage, "--profile_b1 must be >= 0");
  if (const int profile_actions = flags.profile_b1(); profile_actions > 0) {
    auto p = Policy::CreateRandom(proto::ModelArchitecture(), 1);
    Workspace w(*p, 1, 1);
    std::array<float, 12> a{};
    const obs::PolicyInput in = BenchInput(0);
    for (int i = 0; i < profile_actions; ++i)
      Sample(*p, w, in, SampleOptions{SamplerKind::kDdpm, p->diffusion_steps(), 0.f, uint64_t(i)}, a);
    return 0;
  }
  const double min_s = quick ? 0.05 : 0.2;
  const int reps = quick ? 2 : 3;
  proto::ModelArchitecture arch;  // the paper's sizes
  auto policy = Policy::CreateRandom(arch, 1);
  const Layout L = MakeLayout(arch);
  const int K = policy->diffusion_steps();
  const double flops_action = 2.0 * (policy->begin_macs() + double(K) * policy->step_macs());
  std::string j = "{\n";
  const kernels::KernelSet& ks = kernels::Active();
  std::string supported;
  for (const kernels::KernelSet* k : kernels::Supported())
    supported += std::string(supported.empty() ? "\"" : ", \"") + k->name + "\"";
  j += "  \"build\": {\"kernel\": \"" + std::string(ks.name) + "\", \"kernel_isa\": \"" + ks.isa +
       "\", \"cpu_runs\": [" + supported + "], \"vector_floats\": " +
       std::to_string(ks.vector_floats) + ", \"source_revision\": \"" + kSourceRevision +
       "\", \"eigen_simd\": \"" + ks.eigen_simd() + "\"},\n";
  std::fprintf(stderr, "kernel %s\n", kernels::Describe().c_str());
  j += "  \"model\": {\"K\": " + std::to_string(K) + ", \"mlp_width\": " +
       std::to_string(L.width) + ", \"mlp_layers\": " + std::to_string(L.layers) +
       ", \"step_macs\": " + std::to_string(policy->step_macs()) + ", \"begin_macs\": " +
       std::to_string(policy->begin_macs()) + ", \"flops_per_action\": " + Num(flops_action) +
       "},\n";

  if (!train_only) {
  // --- One action at B = 1, one thread.
  std::vector<obs::PolicyInput> inputs;
  for (int r = 0; r < 256; ++r) inputs.push_back(BenchInput(r));
  std::array<float, 12> out{};
  uint64_t seed = 0;
  Workspace ws1(*policy, 1, 1);
  const double t_ours = TimePerCall(
      [&] { Sample(*policy, ws1, inputs[0], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed}, out); },
      min_s, reps);
  const double t_ddim = TimePerCall(
      [&] { Sample(*policy, ws1, inputs[0], SampleOptions{SamplerKind::kDdim, 10, 0.f, ++seed}, out); },
      min_s, reps);
  // BeginRow alone (normalisation, GRU, encoders, layer 0's condition part), 10 rows a call.
  Workspace ws10(*policy, 10, 1);
  const double t_begin = TimePerCall(
      [&] {
        for (int r = 0; r < 10; ++r)
          BeginRow(*policy, ws10, r, inputs[r], SampleOptions{SamplerKind::kDdim, 10, 0.f, ++seed});
      },
      min_s, reps) / 10;
  const double t_ref = TimePerCall(
      [&] { SampleReference(*policy, inputs[0], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed}, out); },
      min_s, reps);
  // The same policy with its hidden layers held in fp32 (models/policy.h HiddenWeights).
  auto policy32 = Policy::CreateRandom(arch, 1, LoadOptions{HiddenWeights::kFp32});
  Workspace ws32(*policy32, 1, 1);
  const double t_32 = TimePerCall(
      [&] { Sample(*policy32, ws32, inputs[0], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed}, out); },
      min_s, reps);
  const double t_32_ddim = TimePerCall(
      [&] { Sample(*policy32, ws32, inputs[0], SampleOptions{SamplerKind::kDdim, 10, 0.f, ++seed}, out); },
      min_s, reps);
  GemmBound g1(L, K, 1, false);
  const double t_gemv = TimePerCall([&] { g1.Run(); }, min_s, reps);
  j += "  \"single_action_b1\": {\"ours_ms\": " + Num(t_ours * 1e3) + ", \"reference_ms\": " +
       Num(t_ref * 1e3) + ", \"eigen_same_products_ms\": " + Num(t_gemv * 1e3) +
       ", \"speedup_vs_reference\": " + Num(t_ref / t_ours) + ", \"ratio_vs_eigen_products\": " +
       Num(t_gemv / t_ours) + ", \"ours_gflops\": " + Num(flops_action / t_ours / 1e9) +
       ", \"eigen_gflops\": " + Num(flops_action / t_gemv / 1e9) + ", \"ddim10_ms\": " +
       Num(t_ddim * 1e3) + ", \"begin_row_us\": " + Num(t_begin * 1e6) +
       ", \"begin_row_share_of_ddim10\": " + Num(t_begin / t_ddim) + ", \"hidden_weights\": \"" +
       (policy->hidden_weights() == HiddenWeights::kFp16 ? "fp16" : "fp32") +
       "\", \"fp32_hidden_ms\": " + Num(t_32 * 1e3) + ", \"fp32_hidden_ddim10_ms\": " +
       Num(t_32_ddim * 1e3) + "},\n";
  std::fprintf(stderr,
               "B=1: ours %.3f ms (DDIM-10 %.3f, of which BeginRow %.1f us; hidden layers fp32: "
               "%.3f, DDIM-10 %.3f), reference %.3f ms, Eigen products %.3f ms\n",
               t_ours * 1e3, t_ddim * 1e3, t_begin * 1e6, t_32 * 1e3, t_32_ddim * 1e3,
               t_ref * 1e3, t_gemv * 1e3);

  // --- Batched throughput, one thread (and two at the largest batch).
  Workspace ws(*policy, max_b, 1);
  Workspace ws2(*policy, max_b, 2);
  std::vector<int> rows(max_b);
  for (int r = 0; r < max_b; ++r) rows[r] = r;
  auto batch_action = [&](Workspace& w, int B) {
    for (int r = 0; r < B; ++r)
      BeginRow(*policy, w, r, inputs[r], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed});
    for (int k = 0; k < K; ++k) StepRows(*policy, w, std::span<const int>(rows.data(), B));
    for (int r = 0; r < B; ++r) ReadAction(*policy, w, r, out);
  };
  j += "  \"batch\": [\n";
  bool first = true;
  for (int B = 1; B <= max_b; B *= 2) {
    const double t = TimePerCall([&] { batch_action(ws, B); }, min_s, reps);
    const int ref_rows = std::min(B, 4);
    const double t_r = TimePerCall(
        [&] {
          for (int r = 0; r < ref_rows; ++r)
            SampleReference(*policy, inputs[r], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed}, out);
        },
        min_s, reps);
    GemmBound g(L, K, B, false);
    const double t_g = TimePerCall([&] { g.Run(); }, min_s, reps);
    const double ours_gf = B * flops_action / t / 1e9, gemm_gf = B * flops_action / t_g / 1e9;
    j += std::string(first ? "" : ",\n") + "    {\"B\": " + std::to_string(B) +
         ", \"actions_per_s\": " + Num(B / t) + ", \"gflops\": " + Num(ours_gf) +
         ", \"reference_actions_per_s\": " + Num(ref_rows / t_r) + ", \"eigen_gemm_gflops\": " +
         Num(gemm_gf) + ", \"fraction_of_gemm\": " + Num(ours_gf / gemm_gf) +
         ", \"speedup_vs_reference\": " + Num((B / t) / (ref_rows / t_r)) + "}";
    first = false;
    std::fprintf(stderr, "B=%d: %.0f actions/s, %.1f GFLOP/s (Eigen GEMM %.1f, %.0f%%), reference %.0f actions/s\n",
                 B, B / t, ours_gf, gemm_gf, 100 * ours_gf / gemm_gf, ref_rows / t_r);
  }
  j += "\n  ],\n";
  {
    const int B = max_b;
    const double t1 = TimePerCall([&] { batch_action(ws, B); }, min_s, reps);
    const double t2 = TimePerCall([&] { batch_action(ws2, B); }, min_s, reps);
    j += "  \"threads\": {\"B\": " + std::to_string(B) + ", \"one_thread_actions_per_s\": " +
         Num(B / t1) + ", \"two_threads_actions_per_s\": " + Num(B / t2) + ", \"scaling\": " +
         Num(t1 / t2) + "},\n";
    std::fprintf(stderr, "B=%d threads 1 -> 2: %.0f -> %.0f actions/s\n", B, B / t1, B / t2);
  }

  }
  // --- Training throughput (paper sizes), 1 and 2 threads (results do not depend on it).
  {
    const int N = quick ? 1024 : 4096;
    proto::TrainConfig cfg;
    cfg.set_batch(N);
    cfg.set_steps(1000000);
    cfg.set_log_every(0);
    cfg.set_val_fraction(0);
    Trainer trainer(arch, {}, cfg, SyntheticData(8192, 1, false));
    GemmBound tg(L, K, N, true);
    const double t_g = TimePerCall([&] { tg.Run(); }, min_s, reps);
    const int steps = quick ? 2 : 3;
    j += "  \"training\": {\"batch\": " + std::to_string(N) + ", \"kernel\": \"" + ks.name +
         "\", \"eigen_gemm_bound_samples_per_s\": " + Num(N / t_g) + ", \"threads\": [";
    double one = 0;
    for (int th : {1, 2}) {
      trainer.SetThreads(th);
      trainer.Step();  // warm-up (allocates caches)
      double best = 1e30;
      for (int s = 0; s < steps; ++s) {
        const auto t0 = Clock::now();
        trainer.Step();
        best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
      }
      if (th == 1) one = N / best;
      j += std::string(th == 1 ? "" : ", ") + "{\"threads\": " + std::to_string(th) +
           ", \"samples_per_s\": " + Num(N / best) + ", \"fraction_of_gemm_bound\": " +
           Num(t_g / best / th) + "}";
      std::fprintf(stderr, "training batch %d, %d thread(s): %.0f samples/s (one-thread GEMM-only bound %.0f)\n",
                   N, th, N / best, N / t_g);
    }
    j += "], \"samples_per_s\": " + Num(one) + ", \"fraction_of_gemm_bound\": " +
         Num(one * t_g / N) + "}\n";
  }
  j += "}\n";
  std::fputs(j.c_str(), stdout);
  if (!json_path.empty()) {
    std::FILE* f = std::fopen(json_path.c_str(), "w");
    if (!f) {
      std::fprintf(stderr, "morphd bench policy: cannot write %s\n", json_path.c_str());
      return 1;
    }
    std::fputs(j.c_str(), f);
    std::fclose(f);
  }
  return 0;
}

}  // namespace morphd::models
