// The compute kernels, one set per instruction set, chosen once at start-up.
//
// Inference: a dense layer over a block of rows with packed weights, ELU and the GRU gates,
// written with GCC vector extensions. Training: the network's fused forward/backward
// (models/network.h, Eigen).
// Each set is compiled in its own translation unit with its own ISA flags (kernels_generic.cc,
// kernels_avx2.cc: -mavx2 -mfma, kernels_avx512.cc: -mavx512f/vl/bw/dq; models/CMakeLists.txt);
// no other file of the program is compiled with those flags. The first call picks the best set
// the CPU supports (CPUID); the environment variable MORPHD_KERNEL=generic|avx2|avx512 forces
// one (an unknown or unsupported name stops the program at the first use of the kernels with
// exit status 2 and a message naming the sets this CPU runs).
//
// Layouts: activations are row-major, one sample per row (rows x features, leading dim ld).
// Weights are packed in panels of kPanel output columns: panel p holds, for every input k,
// the kPanel floats W[p*kPanel .. p*kPanel+kPanel-1][k], contiguous and 64-byte aligned. The
// packing is the same for every kernel set. A layer may also be packed in IEEE half precision
// (binary16, same panel layout, 2 bytes a weight): dense_half widens each weight to fp32
// exactly (F16C / AVX-512 vcvtph2ps) and computes like dense on those values, fp32 throughout;
// so dense_half on PackWeightsHalf(W) equals dense on PackWeights(HalfRound(W)).
// Pure functions on caller memory; no allocation; thread-safe on disjoint outputs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "models/net_shape.h"

namespace morphd::models::kernels {

inline constexpr int kPanel = 16;  // output columns per weight panel

inline int PaddedOut(int out) { return (out + kPanel - 1) / kPanel * kPanel; }
inline size_t PackedSize(int out, int in) { return static_cast<size_t>(PaddedOut(out)) * in; }
// W: out x in, row-major (PyTorch Linear layout), leading dim ldw (>= in). Zero-pads the
// output columns past `out`.
void PackWeights(const float* W, int out, int in, int ldw, float* packed);
// The same layout in IEEE half (FloatToHalf of each weight); PackedSize(out, in) halves.
void PackWeightsHalf(const float* W, int out, int in, int ldw, uint16_t* packed);

// IEEE binary16 <-> float, portable: round to nearest even (subnormals kept; |x| >= 65520
// gives infinity, NaN stays NaN), and the exact widening. HalfRound(x) = the nearest half as
// a float. HalfFits(x): x is finite and rounds to a finite half (|x| < 65520).
uint16_t FloatToHalf(float x);
float HalfToFloat(uint16_t h);
inline float HalfRound(float x) { return HalfToFloat(FloatToHalf(x)); }
bool HalfFits(float x);

// One training batch (or chunk of one) in normalised units: column-major arrays, one sample
// per column, columns contiguous (models/network.h BatchView).
struct TrainBatch {
  int n = 0;
  const float* z = nullptr;       // input_dim x n
  const float* x = nullptr;       // action_dim x n (diffusion only)
  const float* s = nullptr;       // n timestep fractions k / K (diffusion only)
  const float* target = nullptr;  // action_dim x n
};

// The training network of one kernel set (models/network.h Network<float>): keeps its forward
// caches, so one per thread.
class TrainNet {
 public:
  virtual ~TrainNet();
  // Squared error / (mean_over * action_dim); with grad non-null writes dLoss/dparams
  // (shape.total floats, overwritten). mean_over = 0: the batch's own size.
  virtual float Loss(const float* params, const TrainBatch& batch, float* grad,
                     int mean_over) = 0;
};

// Eigen's matrix products alone for the network's shapes, in one kernel set's translation
// unit (the roofline `morphd bench policy` compares against: same ISA as the kernels).
class Products {
 public:
  virtual ~Products();
  virtual void Run() = 0;
};

// One kernel set. Every entry is a plain function pointer into that set's translation unit.
struct KernelSet {
  const char* name;     // "generic", "avx2", "avx512"
  const char* isa;      // what it was compiled for, e.g. "avx512f+vl+bw+dq+fma"
  int vector_floats;    // vector width of the inference kernels (4, 8, 16)
  // Y[r][j] = act( sum_k X[r][k] Wp[k][j] + bias[j] + add[r][j] ),  r < rows, j < outp.
  // bias and add may be null; outp = PaddedOut(out). elu: apply ELU (alpha 1).
  void (*dense)(const float* X, int ldx, int rows, int in, const float* Wp, int outp,
                const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu);
  // dense on half-precision packed weights (PackWeightsHalf); null in a set without F16C
  // (generic). Same arguments and summation order as dense.
  void (*dense_half)(const float* X, int ldx, int rows, int in, const uint16_t* Wh, int outp,
                     const float* bias, const float* add, int ldadd, float* Y, int ldy,
                     bool elu);
  // ELU in place on n floats (the same approximation as dense's: |error| < 2e-7 abs).
  void (*elu_in_place)(float* x, int n);
  // One GRU step's gates over H units (PyTorch order r, z, n): gi and gh are the input and
  // hidden pre-activations (3H floats each, biases added), h (H floats) is updated in place:
  // h = (1 - z) * tanh(gi_n + r * gh_n) + z * h with r, z = sigmoid(gi + gh). Sigmoid and
  // tanh from the same exp as ELU: |error| < 1e-6 absolute against the libm formulas.
  void (*gru_gates)(const float* gi, const float* gh, float* h, int H);
  // A new training network for the shape (caller owns it).
  TrainNet* (*new_train_net)(const NetShape& shape);
  // training: the products of one training step at batch n (per layer forward W X, backward
  // dW = dY X^T and dX = W^T dY; the GRU's per step). Otherwise those of one action for n
  // rows: encoders and condition part once, then K steps of the MLP.
  Products* (*new_products)(const NetShape& shape, int K, int n, bool training);
  // Eigen's SIMD description inside this set's translation unit.
  const char* (*eigen_simd)();
};

// The set in use (chosen on the first call; see above). Exits with status 2 and a message
// when MORPHD_KERNEL names a set that is unknown or that this CPU cannot run.
const KernelSet& Active();
// Every set compiled into this binary that this CPU can run, best first.
std::vector<const KernelSet*> Supported();
// A set by name, or null when it is not compiled in or this CPU cannot run it.
const KernelSet* Find(const std::string& name);
// Every set compiled into this binary (whether or not this CPU runs it).
std::vector<std::string> CompiledNames();

// The active set's functions (what the inference path calls).
inline void Dense(const float* X, int ldx, int rows, int in, const float* Wp, int outp,
                  const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu) {
  Active().dense(X, ldx, rows, in, Wp, outp, bias, add, ldadd, Y, ldy, elu);
}
inline bool HasDenseHalf() { return Active().dense_half != nullptr; }
inline void DenseHalf(const float* X, int ldx, int rows, int in, const uint16_t* Wh, int outp,
                      const float* bias, const float* add, int ldadd, float* Y, int ldy,
                      bool elu) {
  Active().dense_half(X, ldx, rows, in, Wh, outp, bias, add, ldadd, Y, ldy, elu);
}
inline void EluInPlace(float* x, int n) { Active().elu_in_place(x, n); }
inline void GruGates(const float* gi, const float* gh, float* h, int H) {
  Active().gru_gates(gi, gh, h, H);
}
inline int VectorWidth() { return Active().vector_floats; }
inline const char* InstructionSet() { return Active().name; }

// "avx512 (supported: avx512 avx2 generic)": for `morphd version` and bench JSON.
std::string Describe();

}  // namespace morphd::models::kernels
