// Where every weight tensor of the network lives in one flat parameter vector, from the
// architecture (proto/model.proto ModelArchitecture). The trainer, the model file and the
// inference policy all read tensors through this one layout.
//
// Network (defaults = the paper):
//   f_hist = GRU(history steps, oldest first), hidden H = 64 (PyTorch gate convention r, z, n)
//   f_rob  = ELU(W_p profile + b_p)    9 -> 16
//   f_gait = ELU(W_g theta + b_g)      3 -> 8
//   cmd    = (vx, vy, wz) as is
//   temb   = W_t (k / K) + b_t         linear timestep embedding, 1 -> 16 (diffusion only)
//   MLP input [x_k (12), temb (16), f_hist, f_rob, f_gait, cmd] (diffusion) or
//             [f_hist, f_rob, f_gait, cmd] (behaviour cloning); mlp_layers linear layers of
//             mlp_width units with ELU between them; output 12 (noise, or the action for BC).
// All values are in normalised units (models/policy.h applies the normalisation).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "models/net_shape.h"
#include "proto/model.pb.h"

namespace morphd::models {

struct TensorSpec {
  std::string name;  // "mlp.0.weight"
  int rows = 0;      // out features (or length of a bias)
  int cols = 0;      // in features; 0 for a 1-D tensor (bias)
  size_t offset = 0; // into the flat parameter vector
  size_t size() const { return static_cast<size_t>(rows) * (cols == 0 ? 1 : cols); }
};

struct Layout {
  bool diffusion = true;
  int hist_len = 0, step_dim = 0, hidden = 0;  // GRU
  int profile_dim = 0, profile_embed = 0, gait_dim = 0, gait_embed = 0, command_dim = 0;
  int time_embed = 0, action_dim = 0, width = 0, layers = 0;
  int cond_dim = 0;  // hidden + profile_embed + gait_embed + command_dim
  int in0 = 0;       // first MLP layer's input width
  int input_dim = 0; // raw conditioning inputs: hist_len*step_dim + profile + command + gait
  std::vector<TensorSpec> tensors;
  size_t total = 0;  // floats
  // Indices into tensors.
  int gru_w_ih = -1, gru_w_hh = -1, gru_b_ih = -1, gru_b_hh = -1;
  int prof_w = -1, prof_b = -1, gait_w = -1, gait_b = -1, time_w = -1, time_b = -1;
  std::vector<int> mlp_w, mlp_b;
  int mlp_in(int l) const { return l == 0 ? in0 : width; }
  int mlp_out(int l) const { return l == layers - 1 ? action_dim : width; }
  // Column offsets of the parts of the first layer's input.
  int x_col() const { return 0; }
  int t_col() const { return diffusion ? action_dim : 0; }
  int cond_col() const { return diffusion ? action_dim + time_embed : 0; }
  int64_t step_macs() const;   // MLP multiply-adds per denoising step (per-step part only)
  int64_t begin_macs() const;  // encoders + condition part of layer 0
};

// "" when the architecture is usable, else what is wrong.
std::string ValidateArchitecture(const proto::ModelArchitecture& arch);
// Throws ModelFileError when ValidateArchitecture fails.
Layout MakeLayout(const proto::ModelArchitecture& arch);

// `arch` with its layout_version and step_dim written explicitly, this build's observation
// layout where they are unset (a model file without a layout_version is from before observation
// layout 2 and is refused by ValidateModelFile). The trainer and ModelFileFromParams stamp every
// architecture they write.
proto::ModelArchitecture StampLayout(proto::ModelArchitecture arch);
// PyTorch-style initialisation: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for Linear weights and
// biases, U(-1/sqrt(H), 1/sqrt(H)) for the GRU. `params` has layout.total floats.
void InitParams(const Layout& layout, uint64_t seed, float* params);
// The plain-struct form the training kernels take (models/net_shape.h).
NetShape MakeNetShape(const Layout& layout);

}  // namespace morphd::models
