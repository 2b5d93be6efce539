// The trainer: DDPM noise-prediction (or, for the behaviour-cloning baseline, action MSE)
// training of the network in models/network.h, with hand-written backprop, Adam, EMA weights,
// a validation split, checkpoints with bit-exact resume, and a progress line (loss, samples/s,
// ETA) on the "train" logger. It trains on in-memory arrays, so it does not depend on any
// dataset file format. A run is repeatable from its seed and gives the same result on any
// number of threads: the batch is cut into fixed chunks of kChunk samples, each chunk's
// gradient is computed on some thread into its own buffer (models/network.h through the active
// kernel set, models/kernels.h) and the buffers are summed in chunk order.
// Throws std::invalid_argument on bad data or config, ModelFileError on checkpoint problems.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <new>
#include <span>
#include <string>
#include <vector>

#include "models/layout.h"
#include "models/kernels.h"
#include "models/rng.h"
#include "models/schedule.h"
#include "proto/model.pb.h"
#include "proto/observation.h"

namespace morphd::models {

// 64-byte aligned storage (a cache line, an AVX-512 vector).
template <typename T>
struct Aligned64 {
  using value_type = T;
  Aligned64() = default;
  template <typename U>
  Aligned64(const Aligned64<U>&) {}
  T* allocate(size_t n) {
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64)));
  }
  void deallocate(T* p, size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <typename U>
  bool operator==(const Aligned64<U>&) const { return true; }
};
// Parameter-sized and batch buffers, 64-byte aligned so that every run (and a resumed run,
// on any thread) hands the kernels the same alignment and they take the same vectorised code
// paths: bit-exact repeatability depends on it (Eigen's AVX code peels to alignment).
using ParamVector = std::vector<float, Aligned64<float>>;

// Training arrays in physical units. Column j is one sample.
struct TrainData {
  Eigen::MatrixXf inputs;   // input_dim (231) x N: history (216), profile (9), command (3), gait (3)
  Eigen::MatrixXf actions;  // action_dim (12) x N: rad, relative to the default posture
  // Appends one sample.
  void Add(const obs::PolicyInput& in, std::span<const float, obs::kActionDim> action);
  int size() const { return static_cast<int>(inputs.cols()); }
  std::string Digest() const;  // FNV-1a 64 of both arrays, hex
};

// One Adam update (bias-corrected, step t >= 1) on n parameters.
void AdamStep(double lr, double beta1, double beta2, double eps, int64_t t, float* params,
              const float* grad, float* m, float* v, size_t n);
// The EMA decay used at optimiser step `step` (0-based): min(max, 1 - (1 + step)^-0.75).
double EmaDecay(int64_t step, double max_decay);

class Trainer {
 public:
  static constexpr int kChunk = 256;  // samples per gradient job

  Trainer(const proto::ModelArchitecture& arch, const proto::DiffusionSchedule& schedule,
          const proto::TrainConfig& config, TrainData data);
  ~Trainer();

  // Continues from a checkpoint written by SaveCheckpoint on the same data (digest checked)
  // and architecture. Throws ModelFileError saying what does not match.
  void Resume(const std::string& checkpoint_path);
  void SaveCheckpoint(const std::string& path) const;
  // Starts from a trained model's weights instead of random ones (fine-tuning, e.g. after a
  // DAgger round added data): before the first step only; the file's architecture must give
  // this trainer's layout. Both the weights and the EMA start at the file's weights, the Adam
  // moments at zero, the step count at 0, and the file's normalisation replaces the one fitted
  // on this data (so the weights mean what they meant). Throws ModelFileError saying what does
  // not match.
  void WarmStart(const proto::ModelFile& model);

  // Runs optimiser steps until config.steps (logging progress, checkpointing as configured).
  // `stop_after` > 0 stops early after that many steps in this call (tests of resume).
  void Run(int64_t stop_after = 0);
  // One optimiser step; returns the batch loss.
  double Step();

  // Loss on the validation split (fixed noise and timesteps, so comparable between calls).
  double ValidationLoss(bool use_ema) const;
  // The model file: EMA weights when config.ema, else the raw ones.
  proto::ModelFile Export() const;

  int64_t step() const { return step_; }
  double last_loss() const { return last_loss_; }
  const Layout& layout() const { return layout_; }
  const ParamVector& params() const { return params_; }
  // Worker threads (default: MORPHD_TRAIN_THREADS, else the machine's cores, at most 64).
  // Results do not depend on it.
  void SetThreads(int threads);
  int threads() const;
  // The kernel set the trainer runs (kernels::Active() unless set; tests compare sets).
  void SetKernels(const kernels::KernelSet& k);
  const kernels::KernelSet& kernel_set() const { return *kernels_; }
  int train_size() const { return static_cast<int>(train_idx_.size()); }
  int val_size() const { return static_cast<int>(val_idx_.size()); }

 private:
  struct Pool;
  // A batch in normalised units, column-major (kernels::TrainBatch points into it).
  struct BatchData {
    int input_dim = 0, action_dim = 0;
    ParamVector z, x, s, target;  // column-major, one sample per column
    kernels::TrainBatch View(int begin, int n) const;
  };
  // Draws B training indices and builds the batch from `rng` (the only use of the trainer's
  // generator per step, so a prefetched batch is the next step's batch exactly).
  void DrawBatch(Rng& rng, BatchData* b) const;
  // Replaces the normalisation (from a model or checkpoint) and renormalises the data with it.
  void SetNormalization(const proto::Normalization& n, const std::string& what);
  // z_ and a_: the data in the current normalisation.
  void Normalize();
  void MakeBatch(const std::vector<int>& idx, Rng& rng, BatchData* b) const;
  void EnsureNets() const;

  proto::ModelArchitecture arch_;
  proto::DiffusionSchedule schedule_config_;
  proto::TrainConfig config_;
  Layout layout_;
  Schedule schedule_;
  TrainData data_;
  std::string digest_;
  Eigen::MatrixXf z_;   // normalised inputs, input_dim x N
  Eigen::MatrixXf a_;   // normalised actions, 12 x N
  std::vector<float> in_mean_, in_std_, act_mean_, act_std_;
  std::vector<int> train_idx_, val_idx_;
  ParamVector params_, grad_, m_, v_, ema_;
  Rng rng_;
  int64_t step_ = 0;
  double last_loss_ = 0;
  const kernels::KernelSet* kernels_;
  std::unique_ptr<Pool> pool_;
  mutable std::vector<std::unique_ptr<kernels::TrainNet>> nets_;  // one per thread
  BatchData batch_, next_;  // this step's batch, and the next one built during this step
  bool have_next_ = false;
  Rng rng_before_next_;     // rng_ as it was before next_ was drawn (checkpoints save it)
  ParamVector chunk_grad_;  // chunks x total
  std::vector<double> chunk_loss_, block_sq_;
  mutable BatchData val_batch_;  // validation inputs, noise and timesteps: fixed, built once
  mutable bool have_val_ = false;
};

// A small synthetic conditional dataset for tests and for `morphd train` without a dataset
// file: the action is a smooth function of the command, gait and profile, plus noise; with
// `bimodal` the sign of the action flips at random for every condition (two modes).
TrainData SyntheticData(int n, uint64_t seed, bool bimodal);

}  // namespace morphd::models
