// Internals of models/policy.cc and models/workspace.cc, for models/ only: the aligned float
// buffer, the inference-time weight layout (Policy::Packed) and two scalar activations.
// Nothing outside models/ includes this header; the server's contract is models/policy.h.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "models/layout.h"
#include "models/policy.h"
#include "models/sampler.h"

namespace morphd::models {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vec = Eigen::VectorXf;
using MapRowMat = Eigen::Map<const RowMat>;
using MapVec = Eigen::Map<const Vec>;

// 64-byte aligned float buffer, allocated once, zero-filled.
class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(size_t n) : n_(n) {
    const size_t bytes = std::max<size_t>(64, (n * sizeof(float) + 63) / 64 * 64);
    p_ = static_cast<float*>(std::aligned_alloc(64, bytes));
    if (!p_) throw std::bad_alloc();
    std::memset(p_, 0, bytes);
  }
  Buffer(Buffer&& o) noexcept : p_(o.p_), n_(o.n_) { o.p_ = nullptr; }
  Buffer& operator=(Buffer&& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(n_, o.n_);
    return *this;
  }
  ~Buffer() { std::free(p_); }
  float* data() { return p_; }
  const float* data() const { return p_; }
  size_t size() const { return n_; }

 private:
  float* p_ = nullptr;
  size_t n_ = 0;
};

inline float EluScalar(float x) { return x > 0.f ? x : std::expm1(x); }
inline float Sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

// Weights re-laid out for inference, plus the constant tables.
struct Policy::Packed {
  Layout L;
  std::vector<float> params;  // flat, layout order (reference path and encoders)
  // Normalisation.
  std::vector<float> in_mean, in_inv_std, act_mean, act_std;
  // Time table: K x width, row k = W0_t (W_t k/K + b_t) (diffusion only).
  RowMat time_table;
  // Packed weights: layer 0's x part (12 -> width), then layers 1..L-1.
  std::vector<Buffer> wp;      // wp[l]
  std::vector<Buffer> bias;    // padded biases of layers 1..L-1 (bias[0] unused)
  // kFp16 (policy.h HiddenWeights): wh[l] holds hidden layer l (1..L-2) packed as IEEE halves
  // (PackWeightsHalf; wp[l] then holds the same rounded values as fp32); empty otherwise.
  bool half = false;
  std::vector<Buffer> wh;
  const uint16_t* Wh(int l) const { return reinterpret_cast<const uint16_t*>(wh[l].data()); }
  // The condition encoders for BeginRow: the GRU's input and hidden weights (3H x step_dim,
  // 3H x H) and layer 0's condition part (width x cond_dim) packed for kernels::Dense, with
  // their biases padded to whole panels.
  Buffer gru_ih, gru_hh, gru_bih, gru_bhh, w0c, b0p;
  int out_pad = 16;            // padded action width
  std::vector<DdpmCoeffs> ddpm;  // per timestep

  const float* P(int idx) const { return params.data() + L.tensors[idx].offset; }
  MapRowMat M(int idx) const {
    const auto& t = L.tensors[idx];
    return MapRowMat(params.data() + t.offset, t.rows, t.cols);
  }
  MapVec V(int idx) const {
    const auto& t = L.tensors[idx];
    return MapVec(params.data() + t.offset, t.rows);
  }
};

}  // namespace morphd::models
