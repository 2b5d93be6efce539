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
#include <string>
#include <vector>

#include "models/cli.h"
#include "models/kernels.h"
#include "models/policy.h"
#include "models/trainer.h"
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

// The matrix products of one action for B rows, in Eigen, sized like the policy: the
// encoders and condition part once, then K steps of the MLP (no activations, no sampler).
struct GemmShapes {
  std::vector<MatF> w_begin, x_begin, y_begin;
  std::vector<MatF> w_step, x_step, y_step;
  int K;
  GemmShapes(const Layout& L, int K_, int B) : K(K_) {
    auto add = [&](std::vector<MatF>& w, std::vector<MatF>& x, std::vector<MatF>& y, int out,
                   int in) {
      w.push_back(MatF::Random(out, in));
      x.push_back(MatF::Random(in, B));
      y.push_back(MatF::Zero(out, B));
    };
    for (int s = 0; s < L.hist_len; ++s) {
      add(w_begin, x_begin, y_begin, 3 * L.hidden, L.step_dim);
      add(w_begin, x_begin, y_begin, 3 * L.hidden, L.hidden);
    }
    add(w_begin, x_begin, y_begin, L.width, L.cond_dim);
    if (L.diffusion) add(w_step, x_step, y_step, L.width, L.action_dim);
    for (int l = 1; l < L.layers; ++l) add(w_step, x_step, y_step, L.mlp_out(l), L.mlp_in(l));
  }
  void Run() {
    for (size_t i = 0; i < w_begin.size(); ++i) y_begin[i].noalias() = w_begin[i] * x_begin[i];
    for (int k = 0; k < K; ++k)
      for (size_t i = 0; i < w_step.size(); ++i) y_step[i].noalias() = w_step[i] * x_step[i];
  }
};

// The products of one training step at batch N: forward W X, backward dW = dY X^T, dX = W^T dY.
struct TrainGemms {
  std::vector<MatF> w, x, y, dw, dx;
  explicit TrainGemms(const Layout& L, int N) {
    auto add = [&](int out, int in) {
      w.push_back(MatF::Random(out, in));
      x.push_back(MatF::Random(in, N));
      y.push_back(MatF::Random(out, N));
      dw.push_back(MatF::Zero(out, in));
      dx.push_back(MatF::Zero(in, N));
    };
    for (int s = 0; s < L.hist_len; ++s) {
      add(3 * L.hidden, L.step_dim);
      add(3 * L.hidden, L.hidden);
    }
    for (int l = 0; l < L.layers; ++l) add(L.mlp_out(l), L.mlp_in(l));
  }
  void Run() {
    for (size_t i = 0; i < w.size(); ++i) {
      y[i].noalias() = w[i] * x[i];
      dw[i].noalias() = y[i] * x[i].transpose();
      dx[i].noalias() = w[i].transpose() * y[i];
    }
  }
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
  std::string json_path;
  bool quick = false;
  int max_b = 256;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--help" || args[i] == "-h") {
      std::printf(
          "usage: morphd bench policy [--json FILE] [--quick] [--max-batch N]\n"
          "  One 60-step DDPM action at B = 1 on one thread; throughput (actions/s, GFLOP/s) for\n"
          "  B = 1..256; training samples/s at batch 4096 (--quick: 1024). Beside each: the plain\n"
          "  reference path and Eigen's matrix-product throughput for the same shapes.\n");
      return 0;
    } else if (args[i] == "--json" && i + 1 < args.size()) {
      json_path = args[++i];
    } else if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--max-batch" && i + 1 < args.size()) {
      max_b = std::stoi(args[++i]);
    } else {
      std::fprintf(stderr, "morphd bench policy: unknown argument '%s'\n", args[i].c_str());
      return 2;
    }
  }
  const double min_s = quick ? 0.05 : 0.2;
  const int reps = quick ? 2 : 3;
  proto::ModelArchitecture arch;  // the paper's sizes
  auto policy = Policy::CreateRandom(arch, 1);
  const Layout L = MakeLayout(arch);
  const int K = policy->diffusion_steps();
  const double flops_action = 2.0 * (policy->begin_macs() + double(K) * policy->step_macs());
  std::string j = "{\n";
  j += "  \"build\": {\"isa\": \"" + std::string(kernels::InstructionSet()) +
       "\", \"vector_floats\": " + std::to_string(kernels::VectorWidth()) +
       ", \"source_revision\": \"" + kSourceRevision + "\", \"eigen_simd\": \"" +
       Eigen::SimdInstructionSetsInUse() + "\"},\n";
  j += "  \"model\": {\"K\": " + std::to_string(K) + ", \"mlp_width\": " +
       std::to_string(L.width) + ", \"mlp_layers\": " + std::to_string(L.layers) +
       ", \"step_macs\": " + std::to_string(policy->step_macs()) + ", \"begin_macs\": " +
       std::to_string(policy->begin_macs()) + ", \"flops_per_action\": " + Num(flops_action) +
       "},\n";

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
  const double t_ref = TimePerCall(
      [&] { SampleReference(*policy, inputs[0], SampleOptions{SamplerKind::kDdpm, K, 0.f, ++seed}, out); },
      min_s, reps);
  GemmShapes g1(L, K, 1);
  const double t_gemv = TimePerCall([&] { g1.Run(); }, min_s, reps);
  j += "  \"single_action_b1\": {\"ours_ms\": " + Num(t_ours * 1e3) + ", \"reference_ms\": " +
       Num(t_ref * 1e3) + ", \"eigen_same_products_ms\": " + Num(t_gemv * 1e3) +
       ", \"speedup_vs_reference\": " + Num(t_ref / t_ours) + ", \"ratio_vs_eigen_products\": " +
       Num(t_gemv / t_ours) + ", \"ours_gflops\": " + Num(flops_action / t_ours / 1e9) +
       ", \"eigen_gflops\": " + Num(flops_action / t_gemv / 1e9) + ", \"ddim10_ms\": " +
       Num(t_ddim * 1e3) + "},\n";
  std::fprintf(stderr, "B=1: ours %.3f ms, reference %.3f ms, Eigen products %.3f ms\n",
               t_ours * 1e3, t_ref * 1e3, t_gemv * 1e3);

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
    GemmShapes g(L, K, B);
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

  // --- Training throughput (paper sizes).
  {
    const int N = quick ? 1024 : 4096;
    proto::TrainConfig cfg;
    cfg.set_batch(N);
    cfg.set_steps(1000000);
    cfg.set_log_every(0);
    cfg.set_val_fraction(0);
    Trainer trainer(arch, {}, cfg, SyntheticData(8192, 1, false));
    trainer.Step();  // warm-up (allocates caches)
    const int steps = quick ? 2 : 3;
    double best = 1e30;
    for (int s = 0; s < steps; ++s) {
      const auto t0 = Clock::now();
      trainer.Step();
      best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    TrainGemms tg(L, N);
    const double t_g = TimePerCall([&] { tg.Run(); }, min_s, reps);
    j += "  \"training\": {\"batch\": " + std::to_string(N) + ", \"samples_per_s\": " +
         Num(N / best) + ", \"eigen_gemm_bound_samples_per_s\": " + Num(N / t_g) +
         ", \"fraction_of_gemm_bound\": " + Num(t_g / best) + "}\n";
    std::fprintf(stderr, "training batch %d: %.0f samples/s (GEMM-only bound %.0f)\n", N, N / best,
                 N / t_g);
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
