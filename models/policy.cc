// The policy at inference time: loading (Policy), the sampler options, and the forward pass
// over a Workspace (BeginRow, StepRows, ReadAction, Sample) plus the plain reference path.
// The Workspace's state and construction are in models/workspace.h/.cc, its helper threads
// in models/thread_pool.h/.cc, the weight layout in models/policy_internal.h.
#include "models/policy.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <stdexcept>

#include "models/kernels.h"
#include "models/layout.h"
#include "models/policy_internal.h"
#include "models/sampler.h"
#include "models/workspace.h"
#include "proto/version.h"

namespace morphd::models {

Policy::~Policy() = default;

namespace {

// MORPHD_HIDDEN_WEIGHTS=fp32|fp16 (policy.h HiddenWeights): forces one for every policy this
// process loads; unset or empty: as the caller asked. Another value stops the program (exit
// status 2) with a message, as MORPHD_KERNEL does.
std::optional<HiddenWeights> ForcedHiddenWeights() {
  static const std::optional<HiddenWeights> forced = [] () -> std::optional<HiddenWeights> {
    const char* env = std::getenv("MORPHD_HIDDEN_WEIGHTS");
    if (!env || !*env) return std::nullopt;
    if (std::strcmp(env, "fp32") == 0) return HiddenWeights::kFp32;
    if (std::strcmp(env, "fp16") == 0) return HiddenWeights::kFp16;
    std::fprintf(stderr, "morphd: MORPHD_HIDDEN_WEIGHTS=%s: not fp32 or fp16\n", env);
    std::exit(2);
  }();
  return forced;
}

}  // namespace

std::shared_ptr<const Policy> Policy::FromModelFile(const proto::ModelFile& file,
                                                    const LoadOptions& asked) {
  LoadOptions options = asked;
  if (const auto forced = ForcedHiddenWeights()) options.hidden = *forced;
  if (std::string e = ValidateModelFile(file); !e.empty()) throw ModelFileError("model: " + e);
  auto p = std::shared_ptr<Policy>(new Policy());
  Policy& P = *p;
  P.schedule_ = Schedule(file.schedule());
  P.packed_ = std::make_unique<Packed>();
  Packed& k = *P.packed_;
  k.L = MakeLayout(file.architecture());
  const Layout& L = k.L;
  k.params.resize(L.total);
  for (size_t i = 0; i < L.tensors.size(); ++i)
    std::copy(file.tensors(int(i)).data().begin(), file.tensors(int(i)).data().end(),
              k.params.begin() + static_cast<std::ptrdiff_t>(L.tensors[i].offset));
  const auto& n = file.normalization();
  k.in_mean.assign(n.input_mean().begin(), n.input_mean().end());
  for (float s : n.input_std()) k.in_inv_std.push_back(1.f / s);
  k.act_mean.assign(n.action_mean().begin(), n.action_mean().end());
  k.act_std.assign(n.action_std().begin(), n.action_std().end());

  // Layer 0 split: [x | temb | cond].
  const MapRowMat w0 = k.M(L.mlp_w[0]);
  const int K = P.schedule_.steps();
  k.wp.resize(L.layers);
  k.bias.resize(L.layers);
  if (L.diffusion) {
    k.time_table.resize(K, L.width);
    const Vec tw = k.V(L.time_w), tb = k.V(L.time_b);
    const RowMat w0t = w0.middleCols(L.t_col(), L.time_embed);
    for (int t = 0; t < K; ++t) {
      const Vec emb = tw * (static_cast<float>(t) / K) + tb;
      k.time_table.row(t) = (w0t * emb).transpose();
    }
    k.wp[0] = Buffer(kernels::PackedSize(L.width, L.action_dim));
    kernels::PackWeights(k.P(L.mlp_w[0]), L.width, L.action_dim, L.in0, k.wp[0].data());
  }
  // Hidden layers 1..L-2 in half precision (policy.h HiddenWeights) where every weight fits.
  k.half = options.hidden == HiddenWeights::kFp16 && L.layers > 2;
  for (int l = 1; k.half && l + 1 < L.layers; ++l) {
    const float* w = k.P(L.mlp_w[l]);
    k.half = std::all_of(w, w + static_cast<size_t>(L.mlp_out(l)) * L.mlp_in(l), kernels::HalfFits);
  }
  k.wh.resize(L.layers);
  std::vector<float> rounded;
  for (int l = 1; l < L.layers; ++l) {
    const int out = L.mlp_out(l), in = L.mlp_in(l);
    k.wp[l] = Buffer(kernels::PackedSize(out, in));
    if (k.half && l + 1 < L.layers) {
      const float* w = k.P(L.mlp_w[l]);
      rounded.assign(w, w + static_cast<size_t>(out) * in);
      for (float& v : rounded) v = kernels::HalfRound(v);
      kernels::PackWeights(rounded.data(), out, in, in, k.wp[l].data());
      k.wh[l] = Buffer((kernels::PackedSize(out, in) + 1) / 2);
      kernels::PackWeightsHalf(w, out, in, in, reinterpret_cast<uint16_t*>(k.wh[l].data()));
    } else {
      kernels::PackWeights(k.P(L.mlp_w[l]), out, in, in, k.wp[l].data());
    }
    k.bias[l] = Buffer(kernels::PaddedOut(out));
    std::memcpy(k.bias[l].data(), k.P(L.mlp_b[l]), sizeof(float) * out);
  }
  k.out_pad = kernels::PaddedOut(L.action_dim);
  {  // BeginRow's encoders (kernels::Dense layout)
    const int G = 3 * L.hidden;
    const auto padded = [](const float* v, int n) {
      Buffer b(kernels::PaddedOut(n));
      std::memcpy(b.data(), v, sizeof(float) * n);
      return b;
    };
    k.gru_ih = Buffer(kernels::PackedSize(G, L.step_dim));
    kernels::PackWeights(k.P(L.gru_w_ih), G, L.step_dim, L.step_dim, k.gru_ih.data());
    k.gru_hh = Buffer(kernels::PackedSize(G, L.hidden));
    kernels::PackWeights(k.P(L.gru_w_hh), G, L.hidden, L.hidden, k.gru_hh.data());
    k.gru_bih = padded(k.P(L.gru_b_ih), G);
    k.gru_bhh = padded(k.P(L.gru_b_hh), G);
    k.w0c = Buffer(kernels::PackedSize(L.width, L.cond_dim));
    kernels::PackWeights(k.P(L.mlp_w[0]) + L.cond_col(), L.width, L.cond_dim, L.in0, k.w0c.data());
    k.b0p = padded(k.P(L.mlp_b[0]), L.width);
  }
  for (int t = 0; t < K; ++t) k.ddpm.push_back(MakeDdpmCoeffs(P.schedule_, t));
  // Meta: everything but the tensor data.
  P.meta_ = file;
  for (auto& t : *P.meta_.mutable_tensors()) t.clear_data();
  const std::string bytes = EncodeModelFile(file);
  P.identity_ = file.architecture().name() + (L.diffusion ? "" : "-bc") + "-" +
                Hex64(Fnv1a64(bytes.data(), bytes.size())).substr(0, 12);
  return p;
}

std::shared_ptr<const Policy> Policy::LoadFile(const std::string& path,
                                               const LoadOptions& options) {
  return FromModelFile(LoadModelFile(path), options);
}

proto::ModelFile ModelFileFromParams(const proto::ModelArchitecture& arch,
                                     const std::vector<float>& params) {
  const Layout L = MakeLayout(arch);
  proto::ModelFile f;
  f.set_format_version(kModelFormatVersion);
  *f.mutable_architecture() = StampLayout(arch);
  f.mutable_schedule();  // defaults
  auto* n = f.mutable_normalization();
  for (int i = 0; i < L.input_dim; ++i) {
    n->add_input_mean(0.f);
    n->add_input_std(1.f);
  }
  for (int i = 0; i < L.action_dim; ++i) {
    n->add_action_mean(0.f);
    n->add_action_std(1.f);
  }
  for (const TensorSpec& s : L.tensors) {
    proto::Tensor* t = f.add_tensors();
    t->set_name(s.name);
    t->add_shape(s.rows);
    if (s.cols) t->add_shape(s.cols);
    t->mutable_data()->Add(params.begin() + static_cast<std::ptrdiff_t>(s.offset),
                           params.begin() + static_cast<std::ptrdiff_t>(s.offset + s.size()));
  }
  return f;
}

std::shared_ptr<const Policy> Policy::CreateRandom(const proto::ModelArchitecture& arch,
                                                   uint64_t seed, const LoadOptions& options) {
  const Layout L = MakeLayout(arch);
  std::vector<float> params(L.total);
  InitParams(L, seed, params.data());
  proto::ModelFile f = ModelFileFromParams(arch, params);
  auto* pv = f.mutable_provenance();
  pv->set_note("random init");
  pv->set_seed(seed);
  pv->set_source_revision(kSourceRevision);
  return FromModelFile(f, options);
}

int Policy::diffusion_steps() const { return schedule_.steps(); }

std::optional<SamplerKind> SamplerFromName(std::string_view name) {
  if (name == "ddpm") return SamplerKind::kDdpm;
  if (name == "ddim") return SamplerKind::kDdim;
  return std::nullopt;
}

const char* SamplerName(SamplerKind kind) { return kind == SamplerKind::kDdpm ? "ddpm" : "ddim"; }

SampleOptions ResolveSampleOptions(const Policy& policy, SamplerKind kind, int steps, float eta,
                                   int warm_start_steps) {
  SampleOptions o;
  o.kind = kind;
  o.eta = eta;
  const int k = policy.diffusion_steps();
  if (kind == SamplerKind::kDdpm) {
    o.steps = steps == 0 ? k : steps;
    if (policy.is_diffusion() && o.steps != k)
      throw std::invalid_argument("steps: ddpm runs the model's K = " + std::to_string(k) +
                                  " steps, got " + std::to_string(steps) +
                                  " (use sampler ddim for fewer)");
  } else {
    o.steps = steps == 0 ? std::min(10, k) : steps;
    if (policy.is_diffusion() && (o.steps < 1 || o.steps > k))
      throw std::invalid_argument("steps: ddim takes 1.." + std::to_string(k) + " steps, got " +
                                  std::to_string(steps));
  }
  if (!(eta >= 0.f && eta <= 1.f))
    throw std::invalid_argument("eta: must be in [0, 1], got " + std::to_string(eta));
  if (warm_start_steps != 0 && policy.is_diffusion()) {
    if (warm_start_steps < 1 || warm_start_steps > k)
      throw std::invalid_argument("warm_start_steps: 0 (off) or 1.." + std::to_string(k) +
                                  " (the timestep the chain starts from), got " +
                                  std::to_string(warm_start_steps));
    o.warm_start_steps = warm_start_steps;
    o.steps = kind == SamplerKind::kDdpm ? warm_start_steps : std::min(o.steps, warm_start_steps);
  }
  return o;
}
bool Policy::is_diffusion() const { return packed_->L.diffusion; }
std::string Policy::identity() const { return identity_; }
const proto::ModelFile& Policy::meta() const { return meta_; }
int64_t Policy::step_macs() const { return packed_->L.step_macs(); }
int64_t Policy::begin_macs() const { return packed_->L.begin_macs(); }
HiddenWeights Policy::hidden_weights() const {
  return packed_->half ? HiddenWeights::kFp16 : HiddenWeights::kFp32;
}

// ------------------------------------------------------------------------------------------
// The forward pass over a Workspace

void BeginRow(const Policy& p, Workspace& ws, int row, const obs::PolicyInput& in,
              const SampleOptions& opt) {
  CheckCompatible(p, ws);
  CheckRow(ws, row);
  const auto& k = p.packed();
  const Layout& L = k.L;
  auto& w = ws.impl();
  const int K = p.diffusion_steps();
  if (L.diffusion && opt.steps < 1)
    throw std::invalid_argument("BeginRow: steps " + std::to_string(opt.steps) +
                                " (resolve the options with ResolveSampleOptions)");
  const bool warm = opt.warm_start_steps != 0;
  if (L.diffusion) {
    // Check the options against the rule; resolved, they hold the steps a row runs (a warm DDPM
    // start runs k of them, so it is resolved from 0 = "the model's K").
    const SampleOptions r =
        ResolveSampleOptions(p, opt.kind, warm && opt.kind == SamplerKind::kDdpm ? 0 : opt.steps,
                             opt.eta, opt.warm_start_steps);
    if (r.steps != opt.steps)
      throw std::invalid_argument("BeginRow: steps " + std::to_string(opt.steps) +
                                  " with warm_start_steps " + std::to_string(opt.warm_start_steps) +
                                  " (resolve the options with ResolveSampleOptions: " +
                                  std::to_string(r.steps) + ")");
  }
  // Normalise the inputs: history, profile, command, gait.
  float* z = w.z_in.data();
  int o = 0;
  for (float v : in.history) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
  for (float v : in.profile) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
  const int cmd_at = o;
  for (float v : in.command) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
  const int gait_at = o;
  for (float v : in.gait) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
  // GRU over the history, oldest first: the input projections of every step in one Dense
  // (the steps are its rows), then per step the hidden projection and the gates.
  const int H = L.hidden;
  const int G3 = kernels::PaddedOut(3 * H);
  w.h.setZero();
  kernels::Dense(z, L.step_dim, L.hist_len, L.step_dim, k.gru_ih.data(), G3, k.gru_bih.data(),
                 nullptr, 0, w.gi.data(), G3, false);
  for (int s = 0; s < L.hist_len; ++s) {
    kernels::Dense(w.h.data(), H, 1, H, k.gru_hh.data(), G3, k.gru_bhh.data(), nullptr, 0,
                   w.gh.data(), G3, false);
    kernels::GruGates(w.gi.data() + static_cast<size_t>(s) * G3, w.gh.data(), w.h.data(), H);
  }
  // Condition features [f_hist, f_rob, f_gait, cmd].
  float* f = w.feat.data();
  for (int j = 0; j < H; ++j) f[j] = w.h[j];
  const float* zp = z + L.hist_len * L.step_dim;
  const float* pw = k.P(L.prof_w);
  const float* pb = k.P(L.prof_b);
  for (int j = 0; j < L.profile_embed; ++j) {
    float acc = pb[j];
    for (int i = 0; i < L.profile_dim; ++i) acc += pw[j * L.profile_dim + i] * zp[i];
    f[H + j] = acc;
  }
  const float* gw = k.P(L.gait_w);
  const float* gb = k.P(L.gait_b);
  for (int j = 0; j < L.gait_embed; ++j) {
    float acc = gb[j];
    for (int i = 0; i < L.gait_dim; ++i) acc += gw[j * L.gait_dim + i] * z[gait_at + i];
    f[H + L.profile_embed + j] = acc;
  }
  kernels::EluInPlace(f + H, L.profile_embed + L.gait_embed);  // both encoders' ELU
  for (int i = 0; i < L.command_dim; ++i)
    f[H + L.profile_embed + L.gait_embed + i] = z[cmd_at + i];
  // Condition part of layer 0, once per action.
  kernels::Dense(w.feat.data(), L.cond_dim, 1, L.cond_dim, k.w0c.data(), w.width, k.b0p.data(),
                 nullptr, 0, w.cond.data() + static_cast<size_t>(row) * w.width, w.width, false);
  // Step schedule and x_K.
  int* ts = w.ts.data() + static_cast<size_t>(row) * K;
  w.pos[row] = 0;
  w.eta[row] = 0.f;
  w.ddim[row] = 0;
  w.rng[row].Seed(opt.seed);
  float* x = w.x.data() + static_cast<size_t>(row) * w.out_pad;
  std::fill(x, x + w.out_pad, 0.f);
  if (!L.diffusion) {
    w.n_ts[row] = 1;
    ts[0] = 0;
  } else {
    // The chain's first timestep: K - 1 from pure noise, k - 1 for a warm start.
    const int t0 = warm ? opt.warm_start_steps - 1 : K - 1;
    if (opt.kind == SamplerKind::kDdpm) {
      w.n_ts[row] = t0 + 1;
      for (int i = 0; i <= t0; ++i) ts[i] = t0 - i;
    } else {
      w.n_ts[row] = opt.steps;
      w.ddim[row] = 1;
      w.eta[row] = opt.eta;
      if (warm)
        Schedule::ShortenedTimesteps(t0, opt.steps, ts);
      else
        Schedule::DdimTimesteps(K, opt.steps, ts);
    }
    if (!warm) {
      for (int i = 0; i < L.action_dim; ++i) x[i] = static_cast<float>(w.rng[row].Normal());
    } else {
      // Warm start: x_{k-1} ~ q(. | x0 = the previous action, normalised).
      const double ab = p.schedule().alpha_bar(t0);
      const float a_x0 = static_cast<float>(std::sqrt(ab)), a_z = static_cast<float>(std::sqrt(1.0 - ab));
      const float clip = static_cast<float>(p.schedule().x0_clip());
      const float* prev = in.history.data() + (obs::kHistoryLength - 1) * obs::kStepDim + obs::kLastAction;
      for (int i = 0; i < L.action_dim; ++i) {
        float x0 = (prev[i] - k.act_mean[i]) / k.act_std[i];
        if (clip > 0.f) x0 = std::clamp(x0, -clip, clip);
        x[i] = a_x0 * x0 + a_z * static_cast<float>(w.rng[row].Normal());
      }
    }
  }
  w.begun[row] = 1;
}

// Batches (or thread chunks) of up to this many rows read the hidden layers as halves
// (HiddenWeights::kFp16): there a step is bound by reading its weights. Larger ones reuse
// each weight over 6-row tiles from L1 and are bound by the multiply-adds, where widening
// halves only costs (`morphd bench policy`, MORPHD_HIDDEN_WEIGHTS=fp32 vs fp16, load 11-12:
// fp16 ahead at B = 2..8, behind from B = 32; see models/README.md).
constexpr int kHalfMaxRows = 8;

void Workspace::Impl::Forward(const Policy& p, int b0, int b1) {
  const auto& k = p.packed();
  const Layout& L = k.L;
  const int n = b1 - b0;
  const int W = width;
  float* C = c.data() + static_cast<size_t>(b0) * W;
  float* A = a.data() + static_cast<size_t>(b0) * W;
  float* Bf = b.data() + static_cast<size_t>(b0) * W;
  float* X0 = x0.data() + static_cast<size_t>(b0) * out_pad;
  float* O = out.data() + static_cast<size_t>(b0) * out_pad;
  // Gather: x and condition + time row.
  for (int i = 0; i < n; ++i) {
    const int row = batch[b0 + i];
    const float* cr = cond.data() + static_cast<size_t>(row) * W;
    float* ci = C + static_cast<size_t>(i) * W;
    if (L.diffusion) {
      const int t = ts[static_cast<size_t>(row) * K + pos[row]];
      const float* tr = k.time_table.data() + static_cast<size_t>(t) * W;
      for (int j = 0; j < W; ++j) ci[j] = cr[j] + tr[j];
      std::memcpy(X0 + i * out_pad, x.data() + static_cast<size_t>(row) * out_pad,
                  sizeof(float) * out_pad);
    } else {
      std::memcpy(ci, cr, sizeof(float) * W);
    }
  }
  // Layer 0: x part + (condition + time), ELU.
  if (L.diffusion)
    kernels::Dense(X0, out_pad, n, L.action_dim, k.wp[0].data(), W, nullptr, C, W, A, W, true);
  else {
    std::memcpy(A, C, sizeof(float) * n * W);
    kernels::EluInPlace(A, n * W);
  }
  // Hidden layers: as halves for small batches (kHalfMaxRows) where the kernel set reads
  // them, else the fp32 copy (the same values).
  const bool half = k.half && n <= kHalfMaxRows && kernels::HasDenseHalf();
  float* src = A;
  float* dst = Bf;
  for (int l = 1; l + 1 < L.layers; ++l) {
    if (half)
      kernels::DenseHalf(src, W, n, W, k.Wh(l), W, k.bias[l].data(), nullptr, 0, dst, W, true);
    else
      kernels::Dense(src, W, n, W, k.wp[l].data(), W, k.bias[l].data(), nullptr, 0, dst, W, true);
    std::swap(src, dst);
  }
  kernels::Dense(src, W, n, W, k.wp[L.layers - 1].data(), out_pad, k.bias[L.layers - 1].data(),
                 nullptr, 0, O, out_pad, false);
  for (int i = 0; i < n; ++i) Update(p, b0 + i);
}

void Workspace::Impl::Update(const Policy& p, int bi) {
  const auto& k = p.packed();
  const int row = batch[bi];
  const float* eps = out.data() + static_cast<size_t>(bi) * out_pad;
  float* xr = x.data() + static_cast<size_t>(row) * out_pad;
  const int A = act;
  if (!k.L.diffusion) {
    std::memcpy(xr, eps, sizeof(float) * A);
    ++pos[row];
    return;
  }
  const int* trow = ts.data() + static_cast<size_t>(row) * K;
  const int t = trow[pos[row]];
  if (!ddim[row]) {
    DdpmUpdate(k.ddpm[t], xr, eps, A, rng[row]);
  } else {
    const int tp = pos[row] + 1 < n_ts[row] ? trow[pos[row] + 1] : -1;
    DdimUpdate(MakeDdimCoeffs(p.schedule(), t, tp, eta[row]), xr, eps, A, rng[row]);
  }
  ++pos[row];
}

namespace {

// Chunk i of the current StepRows job (ChunkPool::Run calls it on the helper threads).
void RunChunk(void* ctx, int i) {
  auto& w = *static_cast<Workspace::Impl*>(ctx);
  const int b0 = static_cast<int>(int64_t{w.job_rows} * i / w.job_chunks);
  const int b1 = static_cast<int>(int64_t{w.job_rows} * (i + 1) / w.job_chunks);
  if (b1 > b0) w.Forward(*w.job_policy, b0, b1);
}

}  // namespace

void StepRows(const Policy& p, Workspace& ws, std::span<const int> rows) {
  StepRows(p, ws, rows, ws.threads());
}

void StepRows(const Policy& p, Workspace& ws, std::span<const int> rows, int threads) {
  CheckCompatible(p, ws);
  threads = std::clamp(threads, 1, ws.threads());
  auto& w = ws.impl();
  int n = 0;
  for (int row : rows) {
    CheckRow(ws, row);
    if (!w.begun[row]) throw std::invalid_argument("StepRows: row " + std::to_string(row) +
                                                   " was never started with BeginRow");
    if (w.pos[row] >= w.n_ts[row]) continue;
    if (n >= ws.max_rows()) throw std::invalid_argument("StepRows: more rows than max_rows");
    w.batch[n++] = row;
  }
  if (n == 0) return;
  constexpr int kMinRowsPerThread = 16;
  const int chunks = std::min(threads, std::max(1, n / kMinRowsPerThread));
  if (chunks <= 1) {
    w.Forward(p, 0, n);
    return;
  }
  w.job_policy = &p;
  w.job_rows = n;
  w.job_chunks = chunks;
  w.pool->Run(&RunChunk, &w, chunks);
}

bool ReadAction(const Policy& p, const Workspace& ws, int row, std::span<float, 12> out) {
  CheckRow(ws, row);
  const auto& w = ws.impl();
  const auto& k = p.packed();
  const float* x = w.x.data() + static_cast<size_t>(row) * w.out_pad;
  bool finite = true;
  for (int i = 0; i < 12; ++i) {
    const float v = x[i] * k.act_std[i] + k.act_mean[i];
    if (!std::isfinite(v)) finite = false;
    out[i] = v;
  }
  if (!finite) std::fill(out.begin(), out.end(), 0.f);
  return finite;
}

bool Sample(const Policy& p, Workspace& ws, const obs::PolicyInput& in, const SampleOptions& opt,
            std::span<float, 12> out) {
  BeginRow(p, ws, 0, in, opt);
  const int row = 0;
  while (RemainingSteps(ws, 0) > 0) StepRows(p, ws, std::span<const int>(&row, 1));
  return ReadAction(p, ws, 0, out);
}

bool SampleReference(const Policy& p, const obs::PolicyInput& in, const SampleOptions& opt,
                     std::span<float, 12> out) {
  const auto& k = p.packed();
  const Layout& L = k.L;
  const int K = p.diffusion_steps();
  const int H = L.hidden;
  Rng rng(opt.seed);
  Vec x = Vec::Zero(L.action_dim);
  std::vector<int> ts;
  if (L.diffusion && opt.warm_start_steps > 0) {
    // Warm start (SampleOptions): the previous action noised to timestep k - 1, then the rest.
    const int t0 = opt.warm_start_steps - 1;
    if (opt.kind == SamplerKind::kDdpm) {
      for (int t = t0; t >= 0; --t) ts.push_back(t);
    } else {
      ts.resize(std::min(opt.steps, opt.warm_start_steps));
      Schedule::ShortenedTimesteps(t0, static_cast<int>(ts.size()), ts.data());
    }
    const double ab = p.schedule().alpha_bar(t0);
    const double clip = p.schedule().x0_clip();
    for (int i = 0; i < L.action_dim; ++i) {
      double x0 = (in.history[(obs::kHistoryLength - 1) * obs::kStepDim + obs::kLastAction + i] -
                   k.act_mean[i]) / k.act_std[i];
      if (clip > 0) x0 = std::clamp(x0, -clip, clip);
      x[i] = static_cast<float>(std::sqrt(ab) * x0 + std::sqrt(1.0 - ab) * rng.Normal());
    }
  } else if (L.diffusion) {
    if (opt.kind == SamplerKind::kDdpm) {
      for (int i = 0; i < K; ++i) ts.push_back(K - 1 - i);
    } else {
      ts.resize(opt.steps);
      Schedule::DdimTimesteps(K, opt.steps, ts.data());
    }
    for (int i = 0; i < L.action_dim; ++i) x[i] = static_cast<float>(rng.Normal());
  } else {
    ts.push_back(0);
  }
  for (size_t si = 0; si < ts.size(); ++si) {
    const int t = ts[si];
    // Encoders, recomputed every step (the plain way).
    Vec z(L.input_dim);
    int o = 0;
    for (float v : in.history) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
    for (float v : in.profile) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
    for (float v : in.command) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
    for (float v : in.gait) z[o] = (v - k.in_mean[o]) * k.in_inv_std[o], ++o;
    Vec h = Vec::Zero(H);
    for (int s = 0; s < L.hist_len; ++s) {
      const Vec gi = k.M(L.gru_w_ih) * z.segment(s * L.step_dim, L.step_dim) + k.V(L.gru_b_ih);
      const Vec gh = k.M(L.gru_w_hh) * h + k.V(L.gru_b_hh);
      Vec hn(H);
      for (int j = 0; j < H; ++j) {
        const float r = Sigmoid(gi[j] + gh[j]);
        const float u = Sigmoid(gi[H + j] + gh[H + j]);
        const float nn = std::tanh(gi[2 * H + j] + r * gh[2 * H + j]);
        hn[j] = (1.f - u) * nn + u * h[j];
      }
      h = hn;
    }
    const int hd = L.hist_len * L.step_dim;
    Vec fr = k.M(L.prof_w) * z.segment(hd, L.profile_dim) + k.V(L.prof_b);
    Vec fg = k.M(L.gait_w) * z.segment(hd + L.profile_dim + L.command_dim, L.gait_dim) +
             k.V(L.gait_b);
    Vec in0(L.in0);
    int c = 0;
    if (L.diffusion) {
      in0.segment(0, L.action_dim) = x;
      in0.segment(L.action_dim, L.time_embed) =
          k.V(L.time_w) * (static_cast<float>(t) / K) + k.V(L.time_b);
      c = L.action_dim + L.time_embed;
    }
    in0.segment(c, H) = h;
    in0.segment(c + H, L.profile_embed) = fr.unaryExpr(&EluScalar);
    in0.segment(c + H + L.profile_embed, L.gait_embed) = fg.unaryExpr(&EluScalar);
    in0.segment(c + H + L.profile_embed + L.gait_embed, L.command_dim) =
        z.segment(hd + L.profile_dim, L.command_dim);
    Vec act = in0;
    for (int l = 0; l < L.layers; ++l) {
      Vec y = k.M(L.mlp_w[l]) * act + k.V(L.mlp_b[l]);
      if (l + 1 < L.layers) y = y.unaryExpr(&EluScalar);
      act = y;
    }
    if (!L.diffusion) {
      x = act;
      break;
    }
    if (opt.kind == SamplerKind::kDdpm) {
      DdpmUpdate(MakeDdpmCoeffs(p.schedule(), t), x.data(), act.data(), L.action_dim, rng);
    } else {
      const int tp = si + 1 < ts.size() ? ts[si + 1] : -1;
      DdimUpdate(MakeDdimCoeffs(p.schedule(), t, tp, opt.eta), x.data(), act.data(), L.action_dim,
                 rng);
    }
  }
  bool finite = true;
  for (int i = 0; i < 12; ++i) {
    out[i] = x[i] * k.act_std[i] + k.act_mean[i];
    if (!std::isfinite(out[i])) finite = false;
  }
  if (!finite) std::fill(out.begin(), out.end(), 0.f);
  return finite;
}

}  // namespace morphd::models
