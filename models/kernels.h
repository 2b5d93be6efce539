// The inference kernels: a dense layer over a block of rows with packed weights, and ELU.
// Written with GCC vector extensions, so the same source compiles to SSE2, AVX2+FMA or
// AVX-512 depending on the target flags (models/CMakeLists.txt: MORPHD_NATIVE, MORPHD_AVX2).
// Layouts: activations are row-major, one sample per row (rows x features, leading dim ld).
// Weights are packed in panels of kPanel output columns: panel p holds, for every input k,
// the kPanel floats W[p*kPanel .. p*kPanel+kPanel-1][k], contiguous and 64-byte aligned.
// Pure functions on caller memory; no allocation; thread-safe on disjoint outputs.
#pragma once

#include <cstddef>

namespace morphd::models::kernels {

inline constexpr int kPanel = 16;  // output columns per weight panel

inline int PaddedOut(int out) { return (out + kPanel - 1) / kPanel * kPanel; }
inline size_t PackedSize(int out, int in) { return static_cast<size_t>(PaddedOut(out)) * in; }
// W: out x in, row-major (PyTorch Linear layout), leading dim ldw (>= in). Zero-pads the
// output columns past `out`.
void PackWeights(const float* W, int out, int in, int ldw, float* packed);

// Y[r][j] = act( sum_k X[r][k] Wp[k][j] + bias[j] + add[r][j] ),  r < rows, j < outp.
// bias and add may be null; outp = PaddedOut(out). elu: apply ELU (alpha 1).
void Dense(const float* X, int ldx, int rows, int in, const float* Wp, int outp,
           const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu);

// ELU in place on n floats (the same approximation as Dense's: |error| < 2e-7 abs).
void EluInPlace(float* x, int n);

// Vector width in floats this build's kernels use (4 SSE, 8 AVX2, 16 AVX-512).
int VectorWidth();
const char* InstructionSet();

}  // namespace morphd::models::kernels
