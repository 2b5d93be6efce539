// The trainer: DDPM noise-prediction (or, for the behaviour-cloning baseline, action MSE)
// training of the network in models/network.h, with hand-written backprop, Adam, EMA weights,
// a validation split, checkpoints with bit-exact resume, and a progress line (loss, samples/s,
// ETA) on the "train" logger. It trains on in-memory arrays, so it does not depend on any
// dataset file format. Single-threaded (Eigen products); a run is repeatable from its seed.
// Throws std::invalid_argument on bad data or config, ModelFileError on checkpoint problems.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "models/layout.h"
#include "models/network.h"
#include "models/rng.h"
#include "models/schedule.h"
#include "proto/model.pb.h"
#include "proto/observation.h"

namespace morphd::models {

// Parameter-sized buffers, allocated with Eigen's alignment so that every run (and a resumed
// run) takes the same vectorised code paths: bit-exact repeatability depends on it.
using ParamVector = std::vector<float, Eigen::aligned_allocator<float>>;

// Training arrays in physical units. Column j is one sample.
struct TrainData {
  Eigen::MatrixXf inputs;   // input_dim (219) x N: history (204), profile (9), command (3), gait (3)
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
  Trainer(const proto::ModelArchitecture& arch, const proto::DiffusionSchedule& schedule,
          const proto::TrainConfig& config, TrainData data);

  // Continues from a checkpoint written by SaveCheckpoint on the same data (digest checked)
  // and architecture. Throws ModelFileError saying what does not match.
  void Resume(const std::string& checkpoint_path);
  void SaveCheckpoint(const std::string& path) const;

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
  int train_size() const { return static_cast<int>(train_idx_.size()); }
  int val_size() const { return static_cast<int>(val_idx_.size()); }

 private:
  void MakeBatch(const std::vector<int>& idx, Rng& rng, Batch<float>* b) const;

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
  Network<float> net_;
  mutable std::unique_ptr<Network<float>> val_net_;
  Batch<float> batch_;
  std::vector<int> batch_idx_;
};

// A small synthetic conditional dataset for tests and for `morphd train` without a dataset
// file: the action is a smooth function of the command, gait and profile, plus noise; with
// `bimodal` the sign of the action flips at random for every condition (two modes).
TrainData SyntheticData(int n, uint64_t seed, bool bimodal);

}  // namespace morphd::models
