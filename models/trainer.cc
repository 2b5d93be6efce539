#include "models/trainer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <functional>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "models/model_file.h"
#include "proto/logging.h"
#include "proto/version.h"

namespace morphd::models {
namespace {
constexpr char kCheckpointMagic[8] = {'M', 'O', 'R', 'P', 'H', 'D', 'C', '\0'};

// Parameters per block of the fused optimiser pass (fixed, so the clip norm's partial sums,
// and with them every result, do not depend on the thread count).
constexpr size_t kParamBlock = 16384;

int DefaultThreads() {
  if (const char* e = std::getenv("MORPHD_TRAIN_THREADS"); e && *e) {
    char* end = nullptr;
    const long n = std::strtol(e, &end, 10);
    if (*end != '\0' || n < 1 || n > 64)
      throw std::invalid_argument(std::string("MORPHD_TRAIN_THREADS must be 1..64, got '") + e +
                                  "'");
    return static_cast<int>(n);
  }
  const unsigned hw = std::thread::hardware_concurrency();
  return static_cast<int>(std::clamp(hw, 1u, 64u));
}

// One Adam update of one element (bias corrections c1, c2), in double, stored as float.
inline void AdamElement(double lr, double b1, double b2, double eps, double c1, double c2,
                        float g, float& p, float& m, float& v) {
  const double mi = b1 * m + (1.0 - b1) * g;
  const double vi = b2 * v + (1.0 - b2) * double(g) * g;
  m = static_cast<float>(mi);
  v = static_cast<float>(vi);
  p = static_cast<float>(p - lr * (mi / c1) / (std::sqrt(vi / c2) + eps));
}

std::string Eta(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = static_cast<long>(seconds + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}
}  // namespace

void TrainData::Add(const obs::PolicyInput& in, std::span<const float, obs::kActionDim> action) {
  const int n = size();
  const int D = obs::kHistoryDim + obs::kProfileDim + obs::kCommandDim + obs::kGaitDim;
  if (inputs.rows() == 0) inputs.resize(D, 0), actions.resize(obs::kActionDim, 0);
  inputs.conservativeResize(D, n + 1);
  actions.conservativeResize(obs::kActionDim, n + 1);
  int o = 0;
  for (float v : in.history) inputs(o++, n) = v;
  for (float v : in.profile) inputs(o++, n) = v;
  for (float v : in.command) inputs(o++, n) = v;
  for (float v : in.gait) inputs(o++, n) = v;
  for (int i = 0; i < obs::kActionDim; ++i) actions(i, n) = action[i];
}

std::string TrainData::Digest() const {
  uint64_t h = Fnv1a64(inputs.data(), sizeof(float) * inputs.size());
  h = Fnv1a64(actions.data(), sizeof(float) * actions.size(), h);
  return Hex64(h);
}

void AdamStep(double lr, double b1, double b2, double eps, int64_t t, float* p, const float* g,
              float* m, float* v, size_t n) {
  const double c1 = 1.0 - std::pow(b1, static_cast<double>(t));
  const double c2 = 1.0 - std::pow(b2, static_cast<double>(t));
  // Per element in double (exact coefficients), stored as float. trainer.cc is compiled with
  // -ffp-contract=off so vectorised and scalar iterations round alike (bit-exact resume).
  for (size_t i = 0; i < n; ++i) AdamElement(lr, b1, b2, eps, c1, c2, g[i], p[i], m[i], v[i]);
}

// Helper threads that run numbered jobs; the calling thread takes part (it is thread 0).
struct Trainer::Pool {
  explicit Pool(int threads) : n(threads) {
    for (int i = 1; i < n; ++i) helpers.emplace_back([this, i] { Loop(i); });
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mu);
      stop = true;
    }
    go.notify_all();
    for (auto& t : helpers) t.join();
  }
  // Runs f(job, thread) for every job in [0, jobs); returns when all are done. Rethrows the
  // first exception a job threw.
  void Run(int jobs, const std::function<void(int, int)>& f) {
    if (n == 1 || jobs <= 1) {
      for (int j = 0; j < jobs; ++j) f(j, 0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu);
      fn = &f;
      total = jobs;
      next.store(0);
      busy = n - 1;
      error = nullptr;
      ++generation;
    }
    go.notify_all();
    Work(0);
    std::unique_lock<std::mutex> lock(mu);
    done.wait(lock, [&] { return busy == 0; });
    fn = nullptr;
    if (error) std::rethrow_exception(error);
  }
  void Work(int thread) {
    for (int j; (j = next.fetch_add(1)) < total;) {
      try {
        (*fn)(j, thread);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!error) error = std::current_exception();
      }
    }
  }
  void Loop(int thread) {
    uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mu);
        go.wait(lock, [&] { return stop || generation != seen; });
        if (stop) return;
        seen = generation;
      }
      Work(thread);
      std::lock_guard<std::mutex> lock(mu);
      if (--busy == 0) done.notify_one();
    }
  }

  const int n;
  std::vector<std::thread> helpers;
  std::mutex mu;
  std::condition_variable go, done;
  const std::function<void(int, int)>* fn = nullptr;
  std::atomic<int> next{0};
  int total = 0, busy = 0;
  uint64_t generation = 0;
  bool stop = false;
  std::exception_ptr error;
};

double EmaDecay(int64_t step, double max_decay) {
  return std::min(max_decay, 1.0 - std::pow(1.0 + static_cast<double>(step), -0.75));
}

Trainer::Trainer(const proto::ModelArchitecture& arch, const proto::DiffusionSchedule& schedule,
                 const proto::TrainConfig& config, TrainData data)
    : arch_(StampLayout(arch)),
      schedule_config_(schedule),
      config_(config),
      layout_(MakeLayout(arch)),
      schedule_(schedule),
      data_(std::move(data)),
      rng_(config.seed()),
      kernels_(&kernels::Active()) {
  const Layout& L = layout_;
  const int N = data_.size();
  if (data_.inputs.rows() != L.input_dim || data_.actions.rows() != L.action_dim ||
      data_.actions.cols() != N)
    throw std::invalid_argument("training data must be " + std::to_string(L.input_dim) +
                                " x N inputs and " + std::to_string(L.action_dim) +
                                " x N actions");
  if (N < 2) throw std::invalid_argument("training data needs at least 2 samples");
  if (!data_.inputs.allFinite() || !data_.actions.allFinite())
    throw std::invalid_argument("training data holds non-finite values");
  if (config_.batch() < 1) throw std::invalid_argument("train.batch must be >= 1");
  if (!(config_.lr() > 0)) throw std::invalid_argument("train.lr must be > 0");
  if (!(config_.val_fraction() >= 0 && config_.val_fraction() < 1))
    throw std::invalid_argument("train.val_fraction must be in [0, 1)");
  digest_ = data_.Digest();
  // Validation split: a seeded shuffle.
  std::vector<int> idx(N);
  std::iota(idx.begin(), idx.end(), 0);
  Rng split(config_.seed() ^ 0x53504c4954ull);
  for (int i = N - 1; i > 0; --i) std::swap(idx[i], idx[split.Below(i + 1)]);
  int n_val = std::min<int>(static_cast<int>(N * config_.val_fraction()), config_.val_max());
  n_val = std::min(n_val, N - 1);
  val_idx_.assign(idx.begin(), idx.begin() + n_val);
  train_idx_.assign(idx.begin() + n_val, idx.end());
  // Normalisation fitted on the training split.
  auto fit = [&](const Eigen::MatrixXf& x, std::vector<float>* mean, std::vector<float>* sd) {
    const int D = static_cast<int>(x.rows());
    mean->assign(D, 0.f);
    sd->assign(D, 1.f);
    for (int d = 0; d < D; ++d) {
      double s = 0, s2 = 0;
      for (int j : train_idx_) s += x(d, j);
      const double mu = s / train_idx_.size();
      for (int j : train_idx_) s2 += (x(d, j) - mu) * (x(d, j) - mu);
      const double var = s2 / train_idx_.size();
      (*mean)[d] = static_cast<float>(mu);
      (*sd)[d] = var > 1e-12 ? static_cast<float>(std::sqrt(var)) : 1.f;  // constant: unit
    }
  };
  fit(data_.inputs, &in_mean_, &in_std_);
  fit(data_.actions, &act_mean_, &act_std_);
  Normalize();
  // Parameters and optimiser state.
  params_.resize(L.total);
  InitParams(L, config_.seed(), params_.data());
  grad_.assign(L.total, 0.f);
  m_.assign(L.total, 0.f);
  v_.assign(L.total, 0.f);
  ema_ = params_;
  pool_ = std::make_unique<Pool>(DefaultThreads());
}

Trainer::~Trainer() = default;

void Trainer::SetThreads(int threads) {
  if (threads < 1 || threads > 64) throw std::invalid_argument("trainer threads must be 1..64");
  pool_ = std::make_unique<Pool>(threads);
  nets_.clear();
}
int Trainer::threads() const { return pool_->n; }

void Trainer::SetKernels(const kernels::KernelSet& k) {
  kernels_ = &k;
  nets_.clear();
}

void Trainer::EnsureNets() const {
  if (static_cast<int>(nets_.size()) == pool_->n) return;
  nets_.clear();
  const NetShape shape = MakeNetShape(layout_);
  for (int i = 0; i < pool_->n; ++i) nets_.emplace_back(kernels_->new_train_net(shape));
}

kernels::TrainBatch Trainer::BatchData::View(int begin, int n) const {
  kernels::TrainBatch b;
  b.n = n;
  b.z = z.data() + static_cast<size_t>(begin) * input_dim;
  b.target = target.data() + static_cast<size_t>(begin) * action_dim;
  if (!x.empty()) {
    b.x = x.data() + static_cast<size_t>(begin) * action_dim;
    b.s = s.data() + begin;
  }
  return b;
}
void Trainer::MakeBatch(const std::vector<int>& idx, Rng& rng, BatchData* b) const {
  const Layout& L = layout_;
  const int n = static_cast<int>(idx.size());
  const int A = L.action_dim;
  b->input_dim = L.input_dim;
  b->action_dim = A;
  b->z.resize(static_cast<size_t>(L.input_dim) * n);
  b->target.resize(static_cast<size_t>(A) * n);
  if (L.diffusion) {
    b->x.resize(static_cast<size_t>(A) * n);
    b->s.resize(n);
  }
  const int K = schedule_.steps();
  for (int j = 0; j < n; ++j) {
    std::copy_n(z_.col(idx[j]).data(), L.input_dim, b->z.data() + static_cast<size_t>(j) * L.input_dim);
    float* t = b->target.data() + static_cast<size_t>(j) * A;
    const float* a = a_.col(idx[j]).data();
    if (!L.diffusion) {
      std::copy_n(a, A, t);
      continue;
    }
    float* x = b->x.data() + static_cast<size_t>(j) * A;
    const int k = static_cast<int>(rng.Below(K));
    const float sa = static_cast<float>(std::sqrt(schedule_.alpha_bar(k)));
    const float s1 = static_cast<float>(std::sqrt(1.0 - schedule_.alpha_bar(k)));
    const bool sample = schedule_.predicts_sample();  // target x0, else the noise
    for (int i = 0; i < A; ++i) {
      const float e = static_cast<float>(rng.Normal());
      t[i] = sample ? a[i] : e;
      x[i] = sa * a[i] + s1 * e;
    }
    b->s[j] = static_cast<float>(k) / K;
  }
}

void Trainer::DrawBatch(Rng& rng, BatchData* b) const {
  const int B = config_.batch();
  std::vector<int> idx(B);
  for (int j = 0; j < B; ++j) idx[j] = train_idx_[rng.Below(train_idx_.size())];
  MakeBatch(idx, rng, b);
}

double Trainer::Step() {
  EnsureNets();
  const int B = config_.batch();
  const size_t P = params_.size();
  // This step's batch: the one built during the last step, else build it now.
  if (have_next_) {
    std::swap(batch_, next_);
  } else {
    DrawBatch(rng_, &batch_);
  }
  // Job 0 builds the next step's batch (the same draws, in the same order, as building it at
  // the start of the next step); jobs 1.. are the gradient chunks.
  rng_before_next_ = rng_;
  const int chunks = (B + kChunk - 1) / kChunk;
  chunk_loss_.assign(chunks, 0.0);
  if (chunks > 1) chunk_grad_.resize(static_cast<size_t>(chunks) * P);
  pool_->Run(chunks + 1, [&](int job, int thread) {
    if (job == 0) {
      DrawBatch(rng_, &next_);
      return;
    }
    const int c = job - 1;
    const int begin = c * kChunk, n = std::min(kChunk, B - begin);
    float* g = chunks > 1 ? chunk_grad_.data() + static_cast<size_t>(c) * P : grad_.data();
    chunk_loss_[c] = nets_[thread]->Loss(params_.data(), batch_.View(begin, n), g, B);
  });
  have_next_ = true;
  double loss = 0;
  for (double l : chunk_loss_) loss += l;
  // Sum the chunks' gradients in chunk order, and each block's squared norm.
  const size_t blocks = (P + kParamBlock - 1) / kParamBlock;
  block_sq_.assign(blocks, 0.0);
  pool_->Run(static_cast<int>(blocks), [&](int blk, int) {
    const size_t i0 = blk * kParamBlock, i1 = std::min(P, i0 + kParamBlock);
    float* g = grad_.data();
    if (chunks > 1) {
      std::copy(chunk_grad_.begin() + i0, chunk_grad_.begin() + i1, g + i0);
      for (int c = 1; c < chunks; ++c) {
        const float* gc = chunk_grad_.data() + static_cast<size_t>(c) * P;
        for (size_t i = i0; i < i1; ++i) g[i] += gc[i];
      }
    }
    double sq = 0;
    for (size_t i = i0; i < i1; ++i) sq += double(g[i]) * g[i];
    block_sq_[blk] = sq;
  });
  // Global gradient-norm clip, Adam and EMA in one pass over the parameters.
  float clip = 1.f;
  if (config_.grad_clip() > 0) {
    double sq = 0;
    for (double b : block_sq_) sq += b;
    const double norm = std::sqrt(sq);
    if (norm > config_.grad_clip()) clip = static_cast<float>(config_.grad_clip() / norm);
  }
  ++step_;
  const double lr = config_.lr(), b1 = config_.beta1(), b2 = config_.beta2();
  const double eps = config_.adam_eps();
  const double c1 = 1.0 - std::pow(b1, static_cast<double>(step_));
  const double c2 = 1.0 - std::pow(b2, static_cast<double>(step_));
  const bool ema = config_.ema();
  const float d = static_cast<float>(EmaDecay(step_ - 1, config_.ema_max_decay()));
  pool_->Run(static_cast<int>(blocks), [&](int blk, int) {
    const size_t i0 = blk * kParamBlock, i1 = std::min(P, i0 + kParamBlock);
    float* p = params_.data();
    float* m = m_.data();
    float* v = v_.data();
    float* e = ema_.data();
    const float* g = grad_.data();
    for (size_t i = i0; i < i1; ++i) {
      const float gi = clip == 1.f ? g[i] : g[i] * clip;
      AdamElement(lr, b1, b2, eps, c1, c2, gi, p[i], m[i], v[i]);
      e[i] = ema ? d * e[i] + (1.f - d) * p[i] : p[i];
    }
  });
  last_loss_ = loss;
  return loss;
}

double Trainer::ValidationLoss(bool use_ema) const {
  if (val_idx_.empty()) return std::nan("");
  if (!have_val_) {
    Rng rng(config_.seed() ^ 0x56414cull);  // fixed noise and timesteps
    MakeBatch(val_idx_, rng, &val_batch_);
    have_val_ = true;
  }
  EnsureNets();
  const int n = static_cast<int>(val_idx_.size());
  const int chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> loss(chunks);
  const float* w = (use_ema ? ema_ : params_).data();
  pool_->Run(chunks, [&](int c, int thread) {
    const int begin = c * kChunk, m = std::min(kChunk, n - begin);
    loss[c] = nets_[thread]->Loss(w, val_batch_.View(begin, m), nullptr, n);
  });
  double sum = 0;
  for (double l : loss) sum += l;
  return sum;
}

void Trainer::Run(int64_t stop_after) {
  auto log = log::Get("train");
  const int64_t total = config_.steps();
  const int64_t start = step_;
  log->info("training {} ({}): {} train / {} validation samples, batch {}, lr {}, steps {} -> {}",
            arch_.name(), arch_.diffusion() ? "DDPM" : "behaviour cloning", train_size(),
            val_size(), config_.batch(), config_.lr(), step_, total);
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  int64_t last_step = step_;
  while (step_ < total && (stop_after <= 0 || step_ - start < stop_after)) {
    Step();
    const bool at_log = config_.log_every() > 0 && (step_ % config_.log_every() == 0 || step_ == total);
    if (at_log) {
      const auto now = std::chrono::steady_clock::now();
      const double dt = std::chrono::duration<double>(now - last).count();
      const double rate = dt > 0 ? (step_ - last_step) * double(config_.batch()) / dt : 0;
      const double elapsed = std::chrono::duration<double>(now - t0).count();
      const double eta = (total - step_) * elapsed / double(step_ - start);
      log->info("step {}/{} loss {:.5f} val {:.5f} | {:.0f} samples/s | ETA {}", step_, total,
                last_loss_, ValidationLoss(true), rate, Eta(eta));
      last = now;
      last_step = step_;
    }
    if (config_.checkpoint_every() > 0 && !config_.checkpoint().empty() &&
        step_ % config_.checkpoint_every() == 0)
      SaveCheckpoint(config_.checkpoint());
  }
  if (!config_.checkpoint().empty()) SaveCheckpoint(config_.checkpoint());
}

proto::ModelFile Trainer::Export() const {
  const Layout& L = layout_;
  proto::ModelFile f;
  f.set_format_version(kModelFormatVersion);
  *f.mutable_architecture() = arch_;
  *f.mutable_schedule() = schedule_config_;
  auto* n = f.mutable_normalization();
  for (int i = 0; i < L.input_dim; ++i) n->add_input_mean(in_mean_[i]), n->add_input_std(in_std_[i]);
  for (int i = 0; i < L.action_dim; ++i)
    n->add_action_mean(act_mean_[i]), n->add_action_std(act_std_[i]);
  const ParamVector& w = config_.ema() ? ema_ : params_;
  for (const TensorSpec& s : L.tensors) {
    proto::Tensor* t = f.add_tensors();
    t->set_name(s.name);
    t->add_shape(s.rows);
    if (s.cols) t->add_shape(s.cols);
    t->mutable_data()->Add(w.begin() + static_cast<std::ptrdiff_t>(s.offset),
                           w.begin() + static_cast<std::ptrdiff_t>(s.offset + s.size()));
  }
  auto* p = f.mutable_provenance();
  p->set_dataset_digest(digest_);
  p->set_dataset_samples(train_size());
  p->set_train_steps(step_);
  p->set_train_loss(last_loss_);
  p->set_val_loss(ValidationLoss(config_.ema()));
  p->set_source_revision(kSourceRevision);
  p->set_seed(config_.seed());
  p->set_created_unix(static_cast<int64_t>(std::time(nullptr)));
  return f;
}

void Trainer::WarmStart(const proto::ModelFile& model) {
  const Layout& L = layout_;
  if (step_ != 0) throw ModelFileError("warm start: only before the first step");
  // The file on its own (tensors, shapes, normalisation, finite values), then against this
  // trainer: the same architecture, compared as Resume compares a checkpoint's.
  if (std::string e = ValidateModelFile(model); !e.empty())
    throw ModelFileError("warm start: " + e);
  if (model.architecture().SerializeAsString() != arch_.SerializeAsString()) {
    const Layout F = MakeLayout(model.architecture());
    auto what = [](const Layout& l) {
      return std::string(l.diffusion ? "DDPM" : "BC") + ", " + std::to_string(l.tensors.size()) +
             " tensors, " + std::to_string(l.total) + " weights";
    };
    throw ModelFileError("warm start: the model's architecture (" + what(F) +
                         ") is not this trainer's (" + what(L) + ")");
  }
  if (model.architecture().diffusion() &&
      model.schedule().prediction() != schedule_config_.prediction())
    throw ModelFileError("warm start: the model predicts " +
                         proto::DiffusionSchedule::Prediction_Name(model.schedule().prediction()) +
                         ", this trainer " +
                         proto::DiffusionSchedule::Prediction_Name(schedule_config_.prediction()));
  ParamVector w(L.total);
  for (size_t i = 0; i < L.tensors.size(); ++i) {
    const auto& t = model.tensors(static_cast<int>(i)).data();
    std::copy(t.begin(), t.end(), w.begin() + static_cast<std::ptrdiff_t>(L.tensors[i].offset));
  }
  SetNormalization(model.normalization(), "warm start: the model's");
  params_ = w;
  ema_ = w;
  m_.assign(L.total, 0.f);
  v_.assign(L.total, 0.f);
}

void Trainer::SetNormalization(const proto::Normalization& n, const std::string& what) {
  const Layout& L = layout_;
  if (n.input_mean_size() != L.input_dim || n.input_std_size() != L.input_dim ||
      n.action_mean_size() != L.action_dim || n.action_std_size() != L.action_dim)
    throw ModelFileError(what + " normalisation has the wrong size");
  for (float x : n.input_std())
    if (!(x > 0) || !std::isfinite(x)) throw ModelFileError(what + " normalisation has a bad std");
  for (float x : n.action_std())
    if (!(x > 0) || !std::isfinite(x)) throw ModelFileError(what + " normalisation has a bad std");
  in_mean_.assign(n.input_mean().begin(), n.input_mean().end());
  in_std_.assign(n.input_std().begin(), n.input_std().end());
  act_mean_.assign(n.action_mean().begin(), n.action_mean().end());
  act_std_.assign(n.action_std().begin(), n.action_std().end());
  Normalize();
  have_val_ = false;  // the validation batch is in the new normalisation from now on
  have_next_ = false;
}

void Trainer::Normalize() {
  z_ = data_.inputs;
  for (int d = 0; d < layout_.input_dim; ++d)
    z_.row(d) = (z_.row(d).array() - in_mean_[d]) / in_std_[d];
  a_ = data_.actions;
  for (int d = 0; d < layout_.action_dim; ++d)
    a_.row(d) = (a_.row(d).array() - act_mean_[d]) / act_std_[d];
}

void Trainer::SaveCheckpoint(const std::string& path) const {
  proto::TrainCheckpoint c;
  *c.mutable_model() = Export();
  c.mutable_model()->mutable_provenance()->set_created_unix(0);
  *c.mutable_config() = config_;
  c.set_step(step_);
  c.mutable_params()->Add(params_.begin(), params_.end());
  c.mutable_adam_m()->Add(m_.begin(), m_.end());
  c.mutable_adam_v()->Add(v_.begin(), v_.end());
  c.mutable_ema()->Add(ema_.begin(), ema_.end());
  // The generator as the next step will start from (a batch built ahead is built again).
  for (uint64_t w : (have_next_ ? rng_before_next_ : rng_).State()) c.add_rng(w);
  c.set_dataset_digest(digest_);
  std::string payload;
  c.SerializeToString(&payload);
  WriteWholeFileAtomic(path, EncodeEnvelope(std::string_view(kCheckpointMagic, 8), payload));
}

void Trainer::Resume(const std::string& path) {
  const std::string payload =
      DecodeEnvelope(std::string_view(kCheckpointMagic, 8), ReadWholeFile(path), path);
  proto::TrainCheckpoint c;
  if (!c.ParseFromString(payload)) throw ModelFileError(path + ": not a TrainCheckpoint message");
  if (c.dataset_digest() != digest_)
    throw ModelFileError(path + ": checkpoint was trained on dataset " + c.dataset_digest() +
                         ", this data is " + digest_);
  if (c.model().architecture().SerializeAsString() != arch_.SerializeAsString())
    throw ModelFileError(path + ": checkpoint architecture differs from the requested one");
  const size_t n = params_.size();
  if (static_cast<size_t>(c.params_size()) != n || static_cast<size_t>(c.adam_m_size()) != n ||
      static_cast<size_t>(c.adam_v_size()) != n || static_cast<size_t>(c.ema_size()) != n ||
      c.rng_size() != 6)
    throw ModelFileError(path + ": checkpoint state has the wrong size");
  // The checkpoint's normalisation: the one fitted on this data, or a warm start's.
  SetNormalization(c.model().normalization(), path + ": checkpoint's");
  params_.assign(c.params().begin(), c.params().end());
  m_.assign(c.adam_m().begin(), c.adam_m().end());
  v_.assign(c.adam_v().begin(), c.adam_v().end());
  ema_.assign(c.ema().begin(), c.ema().end());
  std::array<uint64_t, 6> st;
  for (int i = 0; i < 6; ++i) st[i] = c.rng(i);
  rng_.SetState(st);
  have_next_ = false;
  step_ = c.step();
}

TrainData SyntheticData(int n, uint64_t seed, bool bimodal) {
  TrainData d;
  const int D = obs::kHistoryDim + obs::kProfileDim + obs::kCommandDim + obs::kGaitDim;
  d.inputs.resize(D, n);
  d.actions.resize(obs::kActionDim, n);
  Rng rng(seed);
  static const float prof[3][9] = {{0.40f, 0.13f, 0.08f, 0.23f, 0.24f, 4.80f, 0.51f, 0.89f, 0.16f},
                                   {0.54f, 0.20f, 0.12f, 0.30f, 0.35f, 9.75f, 0.94f, 2.49f, 0.38f},
                                   {0.67f, 0.26f, 0.135f, 0.35f, 0.35f, 38.07f, 2.61f, 4.88f, 1.5f}};
  static const float gaits[4][3] = {{0.5f, 0, 0}, {0, 0, 0}, {0, 0.5f, 0}, {0, 0, 0.5f}};
  for (int j = 0; j < n; ++j) {
    const int robot = static_cast<int>(rng.Below(3));
    const int gait = static_cast<int>(rng.Below(4));
    const float vx = static_cast<float>(rng.Uniform());
    const float wz = static_cast<float>(rng.Uniform() - 0.5);
    int o = 0;
    for (int i = 0; i < obs::kHistoryDim; ++i) d.inputs(o++, j) = static_cast<float>(0.3 * rng.Normal());
    for (int i = 0; i < 9; ++i) d.inputs(o++, j) = prof[robot][i];
    d.inputs(o++, j) = vx;
    d.inputs(o++, j) = 0.f;
    d.inputs(o++, j) = wz;
    for (int i = 0; i < 3; ++i) d.inputs(o++, j) = gaits[gait][i];
    const float sign = bimodal && rng.Uniform() < 0.5 ? -1.f : 1.f;
    for (int i = 0; i < obs::kActionDim; ++i) {
      const float base = 0.3f * vx * std::sin(1.0f + i + gait) + 0.2f * wz * (i % 3 == 0) +
                         0.05f * robot + 0.1f * d.inputs(obs::kHistoryDim - 24 + i, j);
      d.actions(i, j) = (bimodal ? sign * (0.4f + std::abs(base)) : base) +
                        static_cast<float>(0.02 * rng.Normal());
    }
  }
  return d;
}

}  // namespace morphd::models
