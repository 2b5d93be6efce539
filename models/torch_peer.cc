// morphd_torch_peer: the same network trained and sampled in libtorch (Debian's libtorch-dev,
// OpenBLAS as its BLAS) beside ours, in one process, printed as JSON with ours / theirs
// ratios. Optional: built only with -DMORPHD_TORCH_PEER=ON where libtorch-dev is installed
// (models/CMakeLists.txt); nothing else depends on it.
//
// The torch network is ours tensor for tensor (PyTorch's own GRU with gate order r, z, n, the
// Linear layers, ELU, MSE), initialised from our parameters, so the first loss on the same
// batch is compared too. A training step on both sides draws its batch (indices, noise,
// timesteps), runs forward and backward, clips the gradient norm to 1, takes an Adam step and
// updates the EMA weights. Sampling: one 60-step DDPM action at B = 1, the torch side in the
// plain module style (condition encoders once, then per step the whole MLP on [x, temb, cond]
// and the eps form of the DDPM update: 12 numbers, its cost is nil either way).
//
// usage: morphd_torch_peer [--json FILE] [--batch N] [--steps N]
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "models/kernels.h"
#include "models/layout.h"
#include "models/policy.h"
#include "models/sampler.h"
#include "models/trainer.h"

extern "C" char* openblas_get_corename() __attribute__((weak));
extern "C" char* openblas_get_config() __attribute__((weak));

namespace morphd::models {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct TorchNet : torch::nn::Module {
  explicit TorchNet(const Layout& L)
      : L(L),
        gru(torch::nn::GRUOptions(L.step_dim, L.hidden).batch_first(true)),
        prof(L.profile_dim, L.profile_embed),
        gait(L.gait_dim, L.gait_embed),
        time(1, L.time_embed) {
    register_module("gru", gru);
    register_module("prof", prof);
    register_module("gait", gait);
    register_module("time", time);
    for (int l = 0; l < L.layers; ++l)
      mlp.push_back(register_module("mlp" + std::to_string(l),
                                    torch::nn::Linear(L.mlp_in(l), L.mlp_out(l))));
  }
  // Our flat parameters into the modules.
  void Load(const std::vector<float>& p) {
    torch::NoGradGuard ng;
    auto set = [&](torch::Tensor t, int idx) {
      const TensorSpec& s = L.tensors[idx];
      t.copy_(torch::from_blob(const_cast<float*>(p.data() + s.offset), t.sizes()));
    };
    set(gru->named_parameters()["weight_ih_l0"], L.gru_w_ih);
    set(gru->named_parameters()["weight_hh_l0"], L.gru_w_hh);
    set(gru->named_parameters()["bias_ih_l0"], L.gru_b_ih);
    set(gru->named_parameters()["bias_hh_l0"], L.gru_b_hh);
    set(prof->weight, L.prof_w);
    set(prof->bias, L.prof_b);
    set(gait->weight, L.gait_w);
    set(gait->bias, L.gait_b);
    set(time->weight, L.time_w);
    set(time->bias, L.time_b);
    for (int l = 0; l < L.layers; ++l) {
      set(mlp[l]->weight, L.mlp_w[l]);
      set(mlp[l]->bias, L.mlp_b[l]);
    }
  }
  // [f_hist, f_rob, f_gait, cmd] from z (N x input_dim).
  torch::Tensor Cond(const torch::Tensor& z) {
    const int64_t N = z.size(0);
    const int hd = L.hist_len * L.step_dim;
    auto hist = z.slice(1, 0, hd).reshape({N, L.hist_len, L.step_dim});
    auto h = std::get<1>(gru->forward(hist))[0];
    auto fr = torch::elu(prof->forward(z.slice(1, hd, hd + L.profile_dim)));
    auto cmd = z.slice(1, hd + L.profile_dim, hd + L.profile_dim + L.command_dim);
    auto fg = torch::elu(gait->forward(z.slice(1, hd + L.profile_dim + L.command_dim, L.input_dim)));
    return torch::cat({h, fr, fg, cmd}, 1);
  }
  torch::Tensor Mlp(torch::Tensor a) {
    for (int l = 0; l < L.layers; ++l) {
      a = mlp[l]->forward(a);
      if (l + 1 < L.layers) a = torch::elu(a);
    }
    return a;
  }
  torch::Tensor Forward(const torch::Tensor& z, const torch::Tensor& x, const torch::Tensor& s) {
    return Mlp(torch::cat({x, time->forward(s), Cond(z)}, 1));
  }

  Layout L;
  torch::nn::GRU gru;
  torch::nn::Linear prof, gait, time;
  std::vector<torch::nn::Linear> mlp;
};

// The torch training loop state: data, optimiser, EMA copies.
struct TorchTrainer {
  TorchTrainer(const Layout& L, const std::vector<float>& p0, const TrainData& d, int batch)
      : net(std::make_shared<TorchNet>(L)), B(batch) {
    net->Load(p0);
    // Our data layout (features x N, column-major) is N x features row-major.
    Z = torch::from_blob(const_cast<float*>(d.inputs.data()), {d.size(), L.input_dim}).clone();
    A = torch::from_blob(const_cast<float*>(d.actions.data()), {d.size(), L.action_dim}).clone();
    // Same normalisation as ours (mean/std per feature, constant features unit).
    auto norm = [](torch::Tensor& t) {
      auto mu = t.mean(0, true);
      auto sd = t.std(0, /*unbiased=*/false, true);
      sd = torch::where(sd > 1e-6, sd, torch::ones_like(sd));
      t = (t - mu) / sd;
    };
    norm(Z);
    norm(A);
    Schedule sched{proto::DiffusionSchedule()};
    K = sched.steps();
    std::vector<float> ab(K);
    for (int k = 0; k < K; ++k) ab[k] = static_cast<float>(sched.alpha_bar(k));
    alpha_bar = torch::from_blob(ab.data(), {K}).clone();
    opt = std::make_unique<torch::optim::Adam>(net->parameters(), torch::optim::AdamOptions(1e-3));
    torch::NoGradGuard ng;
    for (auto& p : net->parameters()) ema.push_back(p.detach().clone());
  }
  double Step() {
    auto idx = torch::randint(0, Z.size(0), {B}, torch::kLong);
    auto z = Z.index_select(0, idx);
    auto a = A.index_select(0, idx);
    auto k = torch::randint(0, K, {B}, torch::kLong);
    auto ab = alpha_bar.index_select(0, k).unsqueeze(1);
    auto e = torch::randn({B, A.size(1)});
    auto x = ab.sqrt() * a + (1 - ab).sqrt() * e;
    auto s = (k.to(torch::kFloat) / K).unsqueeze(1);
    opt->zero_grad();
    auto loss = torch::mse_loss(net->Forward(z, x, s), e);
    loss.backward();
    torch::nn::utils::clip_grad_norm_(net->parameters(), 1.0);
    opt->step();
    ++t;
    const double d = EmaDecay(t - 1, 0.9999);
    torch::NoGradGuard ng;
    auto ps = net->parameters();
    for (size_t i = 0; i < ps.size(); ++i) ema[i].mul_(d).add_(ps[i], 1 - d);
    return loss.item<double>();
  }
  std::shared_ptr<TorchNet> net;
  torch::Tensor Z, A, alpha_bar;
  std::unique_ptr<torch::optim::Adam> opt;
  std::vector<torch::Tensor> ema;
  int B, K = 0;
  int64_t t = 0;
};

// One DDPM action at B = 1 in torch (no grad): condition once, then K whole-MLP steps.
void TorchSample(TorchNet& net, const torch::Tensor& z1, const Schedule& sched,
                 const torch::Tensor& temb_all, torch::Tensor* out) {
  torch::NoGradGuard ng;
  const int K = sched.steps();
  auto cond = net.Cond(z1);
  auto x = torch::randn({1, net.L.action_dim});
  for (int k = K - 1; k >= 0; --k) {
    auto eps = net.Mlp(torch::cat({x, temb_all[k].unsqueeze(0), cond}, 1));
    const DdpmCoeffs c = MakeDdpmCoeffs(sched, k);
    x = (x - c.eps_scale * eps) * c.inv_sqrt_alpha;
    if (k > 0) x = x + c.sigma * torch::randn_like(x);
  }
  *out = x;
}

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

int Main(int argc, char** argv) {
  std::string json_path;
  int B = 4096, steps = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json" && i + 1 < argc) json_path = argv[++i];
    else if (a == "--batch" && i + 1 < argc) B = std::atoi(argv[++i]);
    else if (a == "--steps" && i + 1 < argc) steps = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: morphd_torch_peer [--json FILE] [--batch N] [--steps N]\n");
      return 2;
    }
  }
  if (B < 1 || steps < 1) {
    std::fprintf(stderr, "morphd_torch_peer: --batch and --steps must be >= 1\n");
    return 2;
  }
  at::set_num_interop_threads(1);
  torch::manual_seed(1);
  proto::ModelArchitecture arch;  // the paper's sizes
  const Layout L = MakeLayout(arch);
  const TrainData data = SyntheticData(8192, 1, false);
  proto::TrainConfig cfg;
  cfg.set_batch(B);
  cfg.set_steps(1000000);
  cfg.set_log_every(0);
  cfg.set_val_fraction(0);
  Trainer ours(arch, {}, cfg, data);
  std::vector<float> p0(ours.params().begin(), ours.params().end());
  TorchTrainer theirs(L, p0, data, B);

  // The same first batch through both networks: the losses agree (same weights, same math).
  double loss_ours = 0, loss_theirs = 0;
  {
    auto net = kernels::Active().new_train_net(MakeNetShape(L));
    const int n = 256;
    Rng rng(5);
    std::vector<float> z(static_cast<size_t>(L.input_dim) * n), x(12 * n), t(12 * n), s(n);
    for (auto& v : z) v = static_cast<float>(rng.Normal());
    for (auto& v : x) v = static_cast<float>(rng.Normal());
    for (auto& v : t) v = static_cast<float>(rng.Normal());
    for (auto& v : s) v = static_cast<float>(rng.Uniform());
    loss_ours = net->Loss(p0.data(), kernels::TrainBatch{n, z.data(), x.data(), s.data(), t.data()},
                          nullptr, 0);
    delete net;
    torch::NoGradGuard ng;
    auto out = theirs.net->Forward(torch::from_blob(z.data(), {n, L.input_dim}),
                                   torch::from_blob(x.data(), {n, 12}),
                                   torch::from_blob(s.data(), {n, 1}));
    loss_theirs = torch::mse_loss(out, torch::from_blob(t.data(), {n, 12})).item<double>();
  }

  const char* core_env = std::getenv("OPENBLAS_CORETYPE");
  std::string j = "{\n  \"peer\": {\"torch\": \"" + std::string(TORCH_VERSION) +
                  "\", \"openblas_coretype_env\": \"" + (core_env ? core_env : "") +
                  "\", \"openblas_corename\": \"" +
                  (openblas_get_corename ? openblas_get_corename() : "not OpenBLAS") +
                  "\", \"openblas_config\": \"" +
                  (openblas_get_config ? openblas_get_config() : "") + "\"},\n";
  j += "  \"ours\": {\"kernel\": \"" + std::string(kernels::Active().name) + "\"},\n";
  j += "  \"first_loss\": {\"ours\": " + Num(loss_ours) + ", \"torch\": " + Num(loss_theirs) + "},\n";
  std::fprintf(stderr, "first loss: ours %.6f, torch %.6f; OpenBLAS core %s\n", loss_ours,
               loss_theirs, openblas_get_corename ? openblas_get_corename() : "?");
  j += "  \"training\": [";
  for (int th : {1, 2}) {
    ours.SetThreads(th);
    torch::set_num_threads(th);
    ours.Step();
    theirs.Step();  // warm-up
    double best_o = 1e30, best_t = 1e30;
    for (int s = 0; s < steps; ++s) {  // interleaved, best of each (the machine is shared)
      auto t0 = Clock::now();
      ours.Step();
      best_o = std::min(best_o, Seconds(t0));
      t0 = Clock::now();
      theirs.Step();
      best_t = std::min(best_t, Seconds(t0));
    }
    j += std::string(th == 1 ? "" : ", ") + "{\"threads\": " + std::to_string(th) +
         ", \"batch\": " + std::to_string(B) + ", \"ours_samples_per_s\": " + Num(B / best_o) +
         ", \"torch_samples_per_s\": " + Num(B / best_t) + ", \"ours_over_torch\": " +
         Num(best_t / best_o) + "}";
    std::fprintf(stderr, "training %d thread(s): ours %.0f, torch %.0f samples/s (x%.2f)\n", th,
                 B / best_o, B / best_t, best_t / best_o);
  }
  j += "],\n";
  // B = 1, one thread.
  {
    torch::set_num_threads(1);
    auto policy = Policy::FromModelFile(ours.Export());
    theirs.net->Load(std::vector<float>(ours.params().begin(), ours.params().end()));
    Workspace ws(*policy, 1, 1);
    obs::PolicyInput in{};
    for (size_t i = 0; i < in.history.size(); ++i) in.history[i] = 0.1f * std::sin(0.3f * i);
    std::array<float, 12> act{};
    const Schedule& sched = policy->schedule();
    std::vector<float> zin(L.input_dim, 0.1f);
    auto z1 = torch::from_blob(zin.data(), {1, L.input_dim});
    torch::Tensor temb_all;
    {
      torch::NoGradGuard ng;
      temb_all = theirs.net->time->forward(
          torch::arange(sched.steps(), torch::kFloat).unsqueeze(1) / sched.steps());
    }
    torch::Tensor x;
    const int reps = 200;
    double best_o = 1e30, best_t = 1e30;
    uint64_t seed = 0;
    for (int r = 0; r < 5; ++r) {
      auto t0 = Clock::now();
      for (int i = 0; i < reps; ++i) Sample(*policy, ws, in, SampleOptions{SamplerKind::kDdpm, 60, 0.f, ++seed}, act);
      best_o = std::min(best_o, Seconds(t0) / reps);
      t0 = Clock::now();
      for (int i = 0; i < reps / 4; ++i) TorchSample(*theirs.net, z1, sched, temb_all, &x);
      best_t = std::min(best_t, Seconds(t0) / (reps / 4));
    }
    j += "  \"sample_b1_ddpm60\": {\"ours_ms\": " + Num(best_o * 1e3) + ", \"torch_ms\": " +
         Num(best_t * 1e3) + ", \"torch_over_ours\": " + Num(best_t / best_o) + "}\n}\n";
    std::fprintf(stderr, "B=1 DDPM-60: ours %.3f ms, torch %.3f ms\n", best_o * 1e3, best_t * 1e3);
  }
  std::fputs(j.c_str(), stdout);
  if (!json_path.empty()) {
    std::FILE* f = std::fopen(json_path.c_str(), "w");
    if (!f) {
      std::fprintf(stderr, "morphd_torch_peer: cannot write %s\n", json_path.c_str());
      return 1;
    }
    std::fputs(j.c_str(), f);
    std::fclose(f);
  }
  return 0;
}

}  // namespace
}  // namespace morphd::models

int main(int argc, char** argv) { return morphd::models::Main(argc, argv); }
