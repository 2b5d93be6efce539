// One kernel set's translation unit body: included by kernels_generic.cc, kernels_avx2.cc and
// kernels_avx512.cc after they define MORPHD_ISA_NS (generic, avx2, avx512); each of those is
// compiled with its own ISA flags (models/CMakeLists.txt), nothing else is.
//
// So that the copies never share code at link time: Eigen is renamed in this translation unit
// (namespace eigen_<isa>; no Eigen type crosses its boundary), everything here lives in
// namespace morphd::models::kernels::<isa> (network.h in the inline namespace <isa>), and the
// only way in is the KernelSet of plain function pointers returned by <isa>::Set(). Keep
// standard-library templates on shared types (std::vector<float>, std::fill on float*, ...)
// out of this file: their out-of-line copies would be compiled for this ISA and could be
// picked by the linker for the whole program.
#ifndef MORPHD_ISA_NS
#error "define MORPHD_ISA_NS (generic, avx2, avx512) before including kernels_isa.inc"
#endif
#define MORPHD_PASTE_(a, b) a##b
#define MORPHD_PASTE(a, b) MORPHD_PASTE_(a, b)
#define MORPHD_STR_(x) #x
#define MORPHD_STR(x) MORPHD_STR_(x)
#ifdef EIGEN_CORE_H
#error "kernels_isa.inc must be the first include: Eigen is renamed in this translation unit"
#endif
#define Eigen MORPHD_PASTE(eigen_, MORPHD_ISA_NS)

#include <cstdint>
#include <cstring>

#include "models/kernels.h"
#include "models/network.h"
#if defined(__AVX__)
#include <immintrin.h>
#endif

namespace morphd::models::kernels::MORPHD_ISA_NS {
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

// One vector of packed weights: fp32 as stored, or IEEE half widened to fp32 (exact).
inline vf LoadW(const float* p) { return *reinterpret_cast<const vf*>(p); }
#if defined(__AVX512F__)
inline vf LoadW(const uint16_t* p) {
  const __m256i h = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  return reinterpret_cast<vf>(_mm512_cvtph_ps(h));
}
#elif defined(__F16C__) && defined(__AVX__)
inline vf LoadW(const uint16_t* p) {
  const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  return reinterpret_cast<vf>(_mm256_cvtph_ps(h));
}
#endif  // else: no F16C, this set has no half-weight kernel (KernelSet::dense_half null)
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

// The logistic sigmoid from ExpM1Neg of -|x| (so never an overflow): e = exp(-|x|),
// 1 / (1 + e) for x >= 0, e / (1 + e) below; |error| < 3e-7 absolute.
inline vf Sigmoid(vf x) {
  const vf ax = x < Splat(0.f) ? -x : x;
  const vf e = ExpM1Neg(-ax) + 1.f;
  const vf inv = Splat(1.f) / (e + 1.f);
  return x < Splat(0.f) ? e * inv : inv;
}
inline vf Tanh(vf x) { return Sigmoid(x + x) * 2.f - 1.f; }

// R rows x NP panels of the output.
template <int R, int NP, typename T>
inline void Tile(const float* __restrict X, int ldx, int in, const T* __restrict Wp,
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
        w[p * kVpp + v] = LoadW(Wp + p * pstride + k * kPanel + v * kVW);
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

template <int R, int NP, typename T>
inline void RowBlock(const float* X, int ldx, int in, const T* Wp, int np, const float* bias,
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


template <typename T>
void DenseT(const float* X, int ldx, int rows, int in, const T* Wp, int outp,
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

void Dense(const float* X, int ldx, int rows, int in, const float* Wp, int outp,
           const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu) {
  DenseT(X, ldx, rows, in, Wp, outp, bias, add, ldadd, Y, ldy, elu);
}

#if defined(__AVX512F__) || (defined(__F16C__) && defined(__AVX__))
void DenseHalf(const float* X, int ldx, int rows, int in, const uint16_t* Wh, int outp,
               const float* bias, const float* add, int ldadd, float* Y, int ldy, bool elu) {
  DenseT(X, ldx, rows, in, Wh, outp, bias, add, ldadd, Y, ldy, elu);
}
constexpr auto kDenseHalf = &DenseHalf;
#else
constexpr void (*kDenseHalf)(const float*, int, int, int, const uint16_t*, int, const float*,
                             const float*, int, float*, int, bool) = nullptr;
#endif

// One GRU step's gates (PyTorch order r, z, n) over H units: gi, gh hold the input and hidden
// pre-activations (3H each, biases included), h is updated in place.
void GruGates(const float* gi, const float* gh, float* h, int H) {
  int j = 0;
  for (; j + kVW <= H; j += kVW) {
    const vf r = Sigmoid(LoadU(gi + j) + LoadU(gh + j));
    const vf u = Sigmoid(LoadU(gi + H + j) + LoadU(gh + H + j));
    const vf n = Tanh(LoadU(gi + 2 * H + j) + r * LoadU(gh + 2 * H + j));
    StoreU(h + j, (Splat(1.f) - u) * n + u * LoadU(h + j));
  }
  for (; j < H; ++j) {  // the same arithmetic, one lane at a time
    float b[6][kVW] = {};
    b[0][0] = gi[j], b[1][0] = gh[j], b[2][0] = gi[H + j], b[3][0] = gh[H + j];
    b[4][0] = gi[2 * H + j], b[5][0] = gh[2 * H + j];
    const vf r = Sigmoid(LoadU(b[0]) + LoadU(b[1]));
    const vf u = Sigmoid(LoadU(b[2]) + LoadU(b[3]));
    const vf n = Tanh(LoadU(b[4]) + r * LoadU(b[5]));
    h[j] = ((1.f - u[0]) * n + u * Splat(h[j]))[0];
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


class Net final : public TrainNet {
 public:
  explicit Net(const NetShape& shape) : net_(shape) {}
  float Loss(const float* params, const TrainBatch& b, float* grad, int mean_over) override {
    BatchView<float> v;
    v.n = b.n;
    v.z = b.z;
    v.x = b.x;
    v.s = b.s;
    v.target = b.target;
    return net_.Loss(params, v, grad, mean_over);
  }

 private:
  Network<float> net_;
};

TrainNet* NewTrainNet(const NetShape& shape) { return new Net(shape); }

// The shapes of models/bench.cc (see KernelSet::new_products), random contents.
class ProductSet final : public Products {
 public:
  ProductSet(const NetShape& L, int K, int n, bool training) : K_(K), training_(training) {
    const int H = L.hidden;
    if (training) {
      for (int s = 0; s < L.hist_len; ++s) {
        Add(3 * H, L.step_dim, n);
        Add(3 * H, H, n);
      }
      for (int l = 0; l < L.layers; ++l) Add(L.mlp_out(l), L.mlp_in(l), n);
      return;
    }
    for (int s = 0; s < L.hist_len; ++s) {
      Add(3 * H, L.step_dim, n);
      Add(3 * H, H, n);
    }
    Add(L.width, L.hidden + L.profile_embed + L.gait_embed + L.command_dim, n);
    begin_ = static_cast<int>(w_.size());
    if (L.diffusion) Add(L.width, L.action_dim, n);
    for (int l = 1; l < L.layers; ++l) Add(L.mlp_out(l), L.mlp_in(l), n);
  }
  void Run() override {
    if (training_) {
      for (size_t i = 0; i < w_.size(); ++i) {
        y_[i].noalias() = w_[i] * x_[i];
        dw_[i].noalias() = y_[i] * x_[i].transpose();
        dx_[i].noalias() = w_[i].transpose() * y_[i];
      }
      return;
    }
    for (int i = 0; i < begin_; ++i) y_[i].noalias() = w_[i] * x_[i];
    for (int k = 0; k < K_; ++k)
      for (size_t i = begin_; i < w_.size(); ++i) y_[i].noalias() = w_[i] * x_[i];
  }

 private:
  using M = Mat<float>;
  void Add(int out, int in, int n) {
    w_.push_back(M::Random(out, in));
    x_.push_back(M::Random(in, n));
    y_.push_back(M::Random(out, n));
    if (training_) {
      dw_.push_back(M::Zero(out, in));
      dx_.push_back(M::Zero(in, n));
    }
  }
  int K_;
  bool training_;
  int begin_ = 0;
  std::vector<M> w_, x_, y_, dw_, dx_;
};

Products* NewProducts(const NetShape& shape, int K, int n, bool training) {
  return new ProductSet(shape, K, n, training);
}
const char* EigenSimd() { return Eigen::SimdInstructionSetsInUse(); }

constexpr const char* IsaFlags() {
#if defined(__AVX512F__)
  return "avx512f+vl+bw+dq+fma";
#elif defined(__AVX2__) && defined(__FMA__) && defined(__F16C__)
  return "avx2+fma+f16c";
#elif defined(__AVX2__) && defined(__FMA__)
  return "avx2+fma";
#elif defined(__AVX__)
  return "avx";
#elif defined(__SSE2__)
  return "sse2";
#else
  return "portable";
#endif
}

}  // namespace

const KernelSet& Set() {
  static const KernelSet s{MORPHD_STR(MORPHD_ISA_NS), IsaFlags(), kVW, &Dense, kDenseHalf,
                           &EluInPlace, &GruGates, &NewTrainNet, &NewProducts, &EigenSimd};
  return s;
}

}  // namespace morphd::models::kernels::MORPHD_ISA_NS
