// Internals of models/: the Workspace's state (Workspace::Impl), for models/policy.cc (the
// forward pass: BeginRow, StepRows, ReadAction) and models/workspace.cc (construction and the
// row bookkeeping: RemainingSteps, ShortenRow). The public contract is models/policy.h.
//
// Shapes below: R = max_rows, W = the MLP width (256), K = the model's diffusion steps (60),
// H = the GRU hidden size (64), C = cond_dim (H + profile_embed + gait_embed + command_dim),
// P = out_pad (the 12 actions padded to 16). All float buffers are row-major, one row after
// the other; "per row" arrays are indexed by the row number the caller chose (0..R-1), batch
// buffers by the position in the current StepRows call (0..n-1).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "models/policy.h"
#include "models/policy_internal.h"
#include "models/rng.h"
#include "models/thread_pool.h"

namespace morphd::models {

struct Workspace::Impl {
  // The architecture it was made for (CheckCompatible compares these with the Policy's).
  int width = 0, cond_dim = 0, hidden = 0, K = 0, act = 0, out_pad = 16, layers = 0;
  size_t n_params = 0;

  // Per-row state (row r at offset r * the row's width).
  Buffer x;              // R x P: the row's current sample x_t (normalised units), pad zero
  Buffer cond;           // R x W: condition part of layer 0, W0[:, cond] f + b0 (BeginRow)
  std::vector<int> ts;   // R x K: the row's timesteps, descending; first n_ts[r] used
  std::vector<int> n_ts; // R: how many timesteps the row runs (K for DDPM, 1 for BC)
  std::vector<int> pos;  // R: index into the row's ts of the next step; done at n_ts[r]
  std::vector<float> eta;       // R: DDIM eta of the row (0 for DDPM and shortened rows)
  std::vector<uint8_t> ddim;    // R: 1 when the row takes DDIM updates, 0 for DDPM
  std::vector<uint8_t> begun;   // R: 1 once BeginRow ran for the row
  std::vector<Rng> rng;         // R: the row's own noise generator (seeded by BeginRow)

  // Batch buffers of one StepRows call (position i = the i-th listed row not yet done).
  std::vector<int> batch;  // R: row numbers of this call's batch, first n used
  Buffer x0;               // n x P (R x P allocated): gathered x_t of the batch
  Buffer c;                // n x W: gathered cond + time_table[t] of the batch
  Buffer a, b;             // n x W each: hidden activations, ping-pong between layers
  Buffer out;              // n x P: the network's output (noise eps, or the BC action)

  // BeginRow scratch (one row at a time).
  Vec z_in;          // input_dim: normalised [history, profile, command, gait]
  Vec h;             // H: GRU state, then f_hist
  Vec gi;            // hist_len x G3 (G3 = 3H padded to whole panels): every history step's
                     // GRU input gate pre-activations (r, z, n), one Dense over the steps
  Vec gh;            // G3: the hidden gate pre-activations of the current step
  Vec feat;          // C: condition features [f_hist, f_rob, f_gait, cmd]

  // Helper threads (threads - 1 of them) and the job of the current StepRows call: chunk i
  // of `chunks` runs Forward over batch positions [job_rows * i / chunks,
  // job_rows * (i + 1) / chunks).
  std::unique_ptr<ChunkPool> pool;
  const Policy* job_policy = nullptr;
  int job_rows = 0, job_chunks = 1;

  // The forward pass over batch positions [b0, b1) and each row's sampler update
  // (models/policy.cc).
  void Forward(const Policy& p, int b0, int b1);
  void Update(const Policy& p, int bi);
};

// Throws std::invalid_argument when the Workspace was made for another architecture.
void CheckCompatible(const Policy& p, const Workspace& ws);
// Throws std::invalid_argument when row is outside 0..max_rows-1.
void CheckRow(const Workspace& ws, int row);

}  // namespace morphd::models
