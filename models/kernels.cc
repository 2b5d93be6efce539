#include "models/kernels.h"

#include <cstring>

namespace morphd::models::kernels {
namespace {

#if defined(__AVX512F__)
constexpr int kVW = 16;
#elif defined(__AVX__)
constexpr int kVW = 8;
#else
constexpr int kVW = 4;
#endif
constexpr int kVpp = kPanel / kVW;  // vectors per panel

typedef float vf __attribute__((vector_size(kVW * 4), aligned(kVW * 4)));
typedef float vfu __attribute__((vector_size(kVW * 4), aligned(4), may_alias));
typedef int vi __attribute__((vector_size(kVW * 4)));

inline vf LoadU(const float* p) { return *reinterpret_cast<const vfu*>(p); }
inline void StoreU(float* p, vf v) { *reinterpret_cast<vfu*>(p) = v; }
inline vf Splat(float s) { return vf{} + s; }

// exp(x) - 1 for x <= 0 (Cephes expf polynomial; x clamped at -87).
inline vf ExpM1Neg(vf x) {
  x = x < Splat(-87.f) ? Splat(-87.f) : x;
  const vf fx = x * 1.44269504088896341f;
  const vi n = __builtin_convertvector(fx - 0.5f, vi);  // round to nearest for fx <= 0
  const vf nf = __builtin_convertvector(n, vf);
  vf r = x - nf * 0.693359375f;
  r = r - nf * -2.12194440e-4f;
  vf p = Splat(1.9875691500e-4f);
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const vf y = p * r * r + r + 1.f;
  const vi bits = (n + 127) << 23;
  vf scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return y * scale - 1.f;
}

inline vf Elu(vf x) { return x > Splat(0.f) ? x : ExpM1Neg(x); }

// R rows x NP panels of the output.
template <int R, int NP>
inline void Tile(const float* __restrict X, int ldx, int in, const float* __restrict Wp,
                 size_t pstride, int j0, const float* bias, const float* add, int ldadd,
                 float* __restrict Y, int ldy, bool elu) {
  constexpr int NV = NP * kVpp;
  vf acc[R][NV];
  for (int r = 0; r < R; ++r)
    for (int i = 0; i < NV; ++i) acc[r][i] = Splat(0.f);
  for (int k = 0; k < in; ++k) {
    vf w[NV];
    for (int p = 0; p < NP; ++p)
      for (int v = 0; v < kVpp; ++v)
        w[p * kVpp + v] = *reinterpret_cast<const vf*>(Wp + p * pstride + k * kPanel + v * kVW);
    for (int r = 0; r < R; ++r) {
      const vf xs = Splat(X[r * ldx + k]);
      for (int i = 0; i < NV; ++i) acc[r][i] += xs * w[i];
    }
  }
  for (int r = 0; r < R; ++r)
    for (int i = 0; i < NV; ++i) {
      const int j = j0 + (i / kVpp) * kPanel + (i % kVpp) * kVW;
      vf t = acc[r][i];
      if (bias) t += LoadU(bias + j);
      if (add) t += LoadU(add + r * ldadd + j);
      if (elu) t = Elu(t);
      StoreU(Y + r * ldy + j, t);
    }
}

template <int R, int NP>
inline void RowBlock(const float* X, int ldx, int in, const float* Wp, int np, const float* bias,
                     const float* add, int ldadd, float* Y, int ldy, bool elu) {
  const size_t pstride = static_cast<size_t>(in) * kPanel;
  int p = 0;
  for (; p + NP <= np; p += NP)
    Tile<R, NP>(X, ldx, in, Wp + p * pstride, pstride, p * kPanel, bias, add, ldadd, Y, ldy, elu);
  for (; p < np; ++p)
    Tile<R, 1>(X, ldx, in, Wp + p * pstride, pstride, p * kPanel, bias, add, ldadd, Y, ldy, elu);
}

// Panels per tile so that a tile keeps about 8-12 accumulators in flight.
constexpr int Np(int acc_per_row) { return acc_per_row / kVpp > 0 ? acc_per_row / kVpp : 1; }

}  // namespace

void PackWeights(const float* W, int out, int in, int ldw, float* packed) {
  const int np = PaddedOut(out) / kPanel;
  for (int p = 0; p < np; ++p)
    for (int k = 0; k < in; ++k)
      for (int c = 0; c < kPanel; ++c) {
        const int j = p * kPanel + c;
        packed[(static_cast<size_t>(p) * in + k) * kPanel + c] =
            j < out ? W[static_cast<size_t>(j) * ldw + k] : 0.f;
      }
}

void Dense(const float* X, int ldx, int rows, int in, const float* Wp, int outp,
           const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu) {
  const int np = outp / kPanel;
  const size_t pstride = static_cast<size_t>(in) * kPanel;
  int r = 0;
  constexpr int kBigNp = Np(2);  // 6 rows x 2 vectors (AVX2) or 6 x 2 panels (AVX-512)
  if (rows >= 6) {
    // Panel-outer so a panel (in x 16 floats) stays in L1 across row blocks.
    int p = 0;
    for (; p + kBigNp <= np; p += kBigNp)
      for (int rr = 0; rr + 6 <= rows; rr += 6)
        Tile<6, kBigNp>(X + rr * ldx, ldx, in, Wp + p * pstride, pstride, p * kPanel, bias,
                        add ? add + rr * ldadd : nullptr, ldadd, Y + rr * ldy, ldy, elu);
    for (; p < np; ++p)
      for (int rr = 0; rr + 6 <= rows; rr += 6)
        Tile<6, 1>(X + rr * ldx, ldx, in, Wp + p * pstride, pstride, p * kPanel, bias,
                   add ? add + rr * ldadd : nullptr, ldadd, Y + rr * ldy, ldy, elu);
    r = rows / 6 * 6;
  }
  const int rem = rows - r;
  if (rem == 0) return;
  X += r * ldx;
  Y += r * ldy;
  const float* a = add ? add + r * ldadd : nullptr;
  switch (rem) {
    case 1: RowBlock<1, Np(8)>(X, ldx, in, Wp, np, bias, a, ldadd, Y, ldy, elu); break;
    case 2: RowBlock<2, Np(4)>(X, ldx, in, Wp, np, bias, a, ldadd, Y, ldy, elu); break;
    case 3: RowBlock<3, Np(4)>(X, ldx, in, Wp, np, bias, a, ldadd, Y, ldy, elu); break;
    case 4: RowBlock<4, Np(2)>(X, ldx, in, Wp, np, bias, a, ldadd, Y, ldy, elu); break;
    default: RowBlock<5, Np(2)>(X, ldx, in, Wp, np, bias, a, ldadd, Y, ldy, elu); break;
  }
}

void EluInPlace(float* x, int n) {
  int i = 0;
  for (; i + kVW <= n; i += kVW) StoreU(x + i, Elu(LoadU(x + i)));
  for (; i < n; ++i) {
    float buf[kVW] = {};
    buf[0] = x[i];
    x[i] = Elu(LoadU(buf))[0];
  }
}

int VectorWidth() { return kVW; }
const char* InstructionSet() {
#if defined(__AVX512F__)
  return "avx512";
#elif defined(__AVX2__) && defined(__FMA__)
  return "avx2+fma";
#elif defined(__AVX__)
  return "avx";
#else
  return "sse2";
#endif
}

}  // namespace morphd::models::kernels
