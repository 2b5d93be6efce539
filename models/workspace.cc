// The Workspace: construction (every buffer allocated here, once) and the row bookkeeping.
// The forward pass over it is in models/policy.cc; its state is described in
// models/workspace.h.
#include "models/workspace.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "models/kernels.h"

namespace morphd::models {

Workspace::Workspace(const Policy& policy, int max_rows, int threads)
    : max_rows_(max_rows), threads_(threads), impl_(std::make_unique<Impl>()) {
  if (max_rows < 1) throw std::invalid_argument("Workspace: max_rows must be >= 1");
  if (threads < 1 || threads > 256) throw std::invalid_argument("Workspace: threads must be 1..256");
  const auto& k = policy.packed();
  Impl& w = *impl_;
  w.width = k.L.width;
  w.cond_dim = k.L.cond_dim;
  w.hidden = k.L.hidden;
  w.K = policy.diffusion_steps();
  w.act = k.L.action_dim;
  w.out_pad = k.out_pad;
  w.layers = k.L.layers;
  w.n_params = k.L.total;
  const size_t R = static_cast<size_t>(max_rows);
  w.x = Buffer(R * w.out_pad);
  w.cond = Buffer(R * w.width);
  w.ts.assign(R * w.K, 0);
  w.n_ts.assign(R, 0);
  w.pos.assign(R, 0);
  w.eta.assign(R, 0.f);
  w.ddim.assign(R, 0);
  w.begun.assign(R, 0);
  w.rng.assign(R, Rng(0));
  w.batch.assign(R, 0);
  w.x0 = Buffer(R * w.out_pad);
  w.c = Buffer(R * w.width);
  w.a = Buffer(R * w.width);
  w.b = Buffer(R * w.width);
  w.out = Buffer(R * w.out_pad);
  w.z_in.setZero(k.L.input_dim);
  w.h.setZero(w.hidden);
  w.gi.setZero(static_cast<Eigen::Index>(k.L.hist_len) * kernels::PaddedOut(3 * w.hidden));
  w.gh.setZero(kernels::PaddedOut(3 * w.hidden));
  w.feat.setZero(w.cond_dim);
  w.pool = std::make_unique<ChunkPool>(threads);
}

Workspace::~Workspace() = default;

void CheckCompatible(const Policy& p, const Workspace& ws) {
  const auto& w = ws.impl();
  const auto& L = p.packed().L;
  if (w.width != L.width || w.cond_dim != L.cond_dim || w.hidden != L.hidden ||
      w.K != p.diffusion_steps() || w.layers != L.layers || w.n_params != L.total)
    throw std::invalid_argument("Workspace was made for a policy of another architecture");
}

void CheckRow(const Workspace& ws, int row) {
  if (row < 0 || row >= ws.max_rows())
    throw std::invalid_argument("row " + std::to_string(row) + " outside 0.." +
                                std::to_string(ws.max_rows() - 1));
}

int RemainingSteps(const Workspace& ws, int row) {
  CheckRow(ws, row);
  const auto& w = ws.impl();
  if (!w.begun[row]) return 0;
  return w.n_ts[row] - w.pos[row];
}

void ShortenRow(const Policy& p, Workspace& ws, int row, int steps) {
  CheckCompatible(p, ws);
  CheckRow(ws, row);
  if (steps < 1) throw std::invalid_argument("ShortenRow: steps must be >= 1");
  auto& w = ws.impl();
  if (!w.begun[row] || !p.is_diffusion() || w.pos[row] >= w.n_ts[row]) return;
  int* ts = w.ts.data() + static_cast<size_t>(row) * w.K;
  const int t_now = ts[w.pos[row]];
  const int S = std::min(steps, t_now + 1);
  Schedule::ShortenedTimesteps(t_now, S, ts);
  w.n_ts[row] = S;
  w.pos[row] = 0;
  w.ddim[row] = 1;
  w.eta[row] = 0.f;
}

}  // namespace morphd::models
