// The network's sizes and where each tensor sits in the flat parameter vector, as a plain
// struct (no std containers, no Eigen): what the per-instruction-set training kernels
// (models/network.h, compiled once per ISA) are given, so that those translation units share
// no inline library code with the rest of the program. Made from a Layout (models/layout.h).
#pragma once

#include <cstddef>

namespace morphd::models {

struct NetShape {
  static constexpr int kMaxLayers = 32;  // ValidateArchitecture's bound on mlp_layers
  bool diffusion = true;
  int hist_len = 0, step_dim = 0, hidden = 0;
  int profile_dim = 0, profile_embed = 0, gait_dim = 0, gait_embed = 0, command_dim = 0;
  int time_embed = 0, action_dim = 0, width = 0, layers = 0;
  int in0 = 0, input_dim = 0;
  size_t total = 0;
  // Offsets (floats) of the tensors; row-major [out, in] weights.
  size_t gru_w_ih = 0, gru_w_hh = 0, gru_b_ih = 0, gru_b_hh = 0;
  size_t prof_w = 0, prof_b = 0, gait_w = 0, gait_b = 0, time_w = 0, time_b = 0;
  size_t mlp_w[kMaxLayers] = {}, mlp_b[kMaxLayers] = {};
  int mlp_in(int l) const { return l == 0 ? in0 : width; }
  int mlp_out(int l) const { return l == layers - 1 ? action_dim : width; }
  int t_col() const { return diffusion ? action_dim : 0; }
  int cond_col() const { return diffusion ? action_dim + time_embed : 0; }
};

}  // namespace morphd::models
