// The MorphDLoco policy at inference time: a loaded, immutable Policy (weights, schedule,
// normalisation) and a mutable Workspace that holds up to max_rows in-flight samples.
// server/scheduler.cc is its main user: BeginRow / StepRows / ShortenRow / ReadAction below.
//
// Thread-safety: a Policy is immutable after construction; its const methods and the free
// functions below may be called from any thread on the same Policy. A Workspace is owned by
// one thread (the server's scheduler); its helper threads (threads > 1) are internal.
// Allocation: none in BeginRow / StepRows / ShortenRow / ReadAction / Sample after the
// Workspace is constructed (tests/models/policy_alloc_test.cc counts them).
// Units: callers deal in physical units (proto/observation.h); normalisation happens inside.
#pragma once

#include <array>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include "models/model_file.h"
#include "models/rng.h"
#include "models/schedule.h"
#include "proto/model.pb.h"
#include "proto/observation.h"

namespace morphd::models {

enum class SamplerKind { kDdpm, kDdim };

// The sampler names of every config and flag: "ddpm" and "ddim". nullopt for any other name.
std::optional<SamplerKind> SamplerFromName(std::string_view name);
const char* SamplerName(SamplerKind kind);

struct SampleOptions {
  SamplerKind kind = SamplerKind::kDdpm;
  int steps = 60;       // DDPM: must equal the model's K (60). DDIM: 1..K.
  float eta = 0.f;      // DDIM stochasticity: 0 deterministic, 1 DDPM-like variance
  uint64_t seed = 0;    // every sample is reproducible from (input, options, seed)
  // Warm start (SDEdit-style; issue 17), 0 = off: instead of pure noise at timestep K - 1, the
  // reverse chain starts at timestep k - 1 (k = warm_start_steps, 1..K) from the robot's
  // previous action a_{t-1} (the newest history step's "action applied at t-1", in the input)
  // noised to q(x_{k-1} | x0 = a_{t-1}) in the model's normalised action units, and runs only
  // the last timesteps: DDPM k steps (k - 1 .. 0); DDIM min(steps, k) steps spread over
  // k - 1 .. 0 as ShortenRow spreads them. No state beyond the input. 0 leaves every action
  // bit-identical to the cold start.
  int warm_start_steps = 0;
};

class Policy;

// The one rule for sampler options, used by the server, the evaluation and the Workspace:
// `steps` 0 means the default (DDPM: the model's K; DDIM: 10, or K if smaller); DDPM runs exactly
// K steps, DDIM 1..K; eta in [0, 1]. A BC policy ignores the options (one forward pass).
// Returns the options with `steps` resolved; throws std::invalid_argument naming the option and
// what is wrong ("steps: ddpm runs the model's K = 60 steps, got 10 (use sampler ddim for
// fewer)"), for the caller to prefix ("scheduler.", "--").
// `warm_start_steps` must be 0 (off) or 1..K; `steps` of the result is what a row then runs
// (DDPM: k; DDIM: min(steps, k)).
SampleOptions ResolveSampleOptions(const Policy& policy, SamplerKind kind, int steps, float eta,
                                   int warm_start_steps = 0);

// A model file holding `params` (the Layout's flat order, models/layout.h) with the default
// schedule and identity normalisation: what Policy::CreateRandom loads, and what tests build
// from weights they changed. No provenance.
proto::ModelFile ModelFileFromParams(const proto::ModelArchitecture& arch,
                                     const std::vector<float>& params);

class Workspace;

// How the denoiser's hidden width x width layers (layers 1 .. mlp_layers - 2; the first and
// the last layer and the encoders stay fp32) are held for inference. kFp16: their weights are
// rounded to IEEE half precision at load, and every path computes with those rounded values in
// fp32 (activations and sums stay fp32): small batches read them as halves (half the bytes: a
// step's weights then fit in a 1 MiB L2), larger ones as fp32 copies of the same values, so a
// row's action does not depend on its batch. kFp32: the model file's weights as they are.
// SampleReference always uses the file's fp32 weights. A model with a hidden weight that does
// not fit a half (|w| >= 65520) is loaded as kFp32. Env MORPHD_HIDDEN_WEIGHTS=fp32|fp16 forces one.
enum class HiddenWeights { kFp32, kFp16 };
struct LoadOptions {
  HiddenWeights hidden = HiddenWeights::kFp16;
};

// A loaded policy: weights, schedule, normalisation. Immutable after construction and shared
// by threads (const methods are thread-safe). Callers deal in physical units (proto/observation.h).
class Policy {
 public:
  // throws ModelFileError
  static std::shared_ptr<const Policy> LoadFile(const std::string& path,
                                                const LoadOptions& options = {});
  // A freshly initialised policy (tests, a server without trained weights): default
  // schedule, identity normalisation. Throws ModelFileError on an invalid architecture.
  static std::shared_ptr<const Policy> CreateRandom(const proto::ModelArchitecture& arch,
                                                    uint64_t seed,
                                                    const LoadOptions& options = {});
  // From an in-memory model file (validated like LoadFile; throws ModelFileError).
  static std::shared_ptr<const Policy> FromModelFile(const proto::ModelFile& file,
                                                     const LoadOptions& options = {});

  int diffusion_steps() const;          // K
  bool is_diffusion() const;            // false for the BC baseline: one forward, no noise
  std::string identity() const;         // name + short digest, sent in the session set-up
  const proto::ModelFile& meta() const; // architecture, schedule, provenance (tensors stripped)
  const Schedule& schedule() const { return schedule_; }
  // Multiply-adds of one denoising step for one row (per-step part only), and of BeginRow.
  int64_t step_macs() const;
  int64_t begin_macs() const;
  // How the hidden layers are held (kFp32 when asked, or when the weights do not fit a half).
  HiddenWeights hidden_weights() const;

  // Internal weight layout for the inference kernels (public for models/ internals only).
  struct Packed;
  const Packed& packed() const { return *packed_; }
  ~Policy();

 private:
  Policy() = default;
  proto::ModelFile meta_;
  Schedule schedule_;
  std::string identity_;
  std::unique_ptr<Packed> packed_;
};

// Mutable batch state for up to max_rows rows, preallocated; owned by one thread (the
// server's scheduler). No heap allocation in BeginRow/StepRows/ReadAction after construction.
// threads > 1 starts threads-1 helper threads that take slices of large batches (>= 32 rows).
// A Workspace is tied to the architecture of the Policy it was made for; using it with a
// policy of another architecture throws std::invalid_argument.
class Workspace {
 public:
  Workspace(const Policy& policy, int max_rows, int threads = 1);
  ~Workspace();
  Workspace(const Workspace&) = delete;
  Workspace& operator=(const Workspace&) = delete;
  int max_rows() const { return max_rows_; }
  int threads() const { return threads_; }

  struct Impl;
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  int max_rows_;
  int threads_;
  std::unique_ptr<Impl> impl_;
};

// Starts a row: normalises and encodes its condition once (GRU, profile, gait encoders and the
// condition part of the first layer), draws x_K from options.seed, sets its step schedule.
// Throws std::invalid_argument on a bad row index or bad options (DDPM with steps != K,
// DDIM steps outside 1..K, eta outside [0, 1]).
void BeginRow(const Policy&, Workspace&, int row, const obs::PolicyInput&, const SampleOptions&);
// Advances each listed row by one denoising step in ONE batched forward pass; rows may be at
// different step indices and belong to different robots. Rows already done are skipped.
void StepRows(const Policy&, Workspace&, std::span<const int> rows);
// The same with at most `threads` of the workspace's threads (clamped to 1..ws.threads()): the
// server's scheduler uses its helpers only at the batch sizes where they measured faster.
void StepRows(const Policy&, Workspace&, std::span<const int> rows, int threads);
int RemainingSteps(const Workspace&, int row);   // 0 when the row's action is ready
// Deadline degradation: replaces the rest of the row's schedule by `steps` DDIM steps
// (deterministic) from the timestep it is at now down to 0. steps >= 1 (more steps than
// timesteps left are reduced to one per timestep).
void ShortenRow(const Policy&, Workspace&, int row, int steps);
// The row's action, physical units (rad, relative to the default posture). Valid when
// RemainingSteps == 0. Writes NaN-free values or returns false if the sample is not finite.
bool ReadAction(const Policy&, const Workspace&, int row, std::span<float, 12> out);
// One complete sample (BeginRow + StepRows until done + ReadAction), for tests and lockstep use.
// Uses row 0 of the workspace.
bool Sample(const Policy&, Workspace&, const obs::PolicyInput&, const SampleOptions&,
            std::span<float, 12> out);

// The plain reference path (bench and tests only): one row, Eigen matrix-vector products,
// the condition encoders and the whole first layer recomputed at every step. Same result as
// Sample() up to float rounding.
bool SampleReference(const Policy&, const obs::PolicyInput&, const SampleOptions&,
                     std::span<float, 12> out);

}  // namespace morphd::models
