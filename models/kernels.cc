#include "models/kernels.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace morphd::models::kernels {

// Each kernel set's entry point (kernels_<isa>.cc).
namespace generic { const KernelSet& Set(); }
#if MORPHD_X86_KERNELS
namespace avx2 { const KernelSet& Set(); }
namespace avx512 { const KernelSet& Set(); }
#endif

namespace {

bool CpuRuns(const std::string& name) {
  if (name == "generic") return true;
#if MORPHD_X86_KERNELS
  __builtin_cpu_init();
  if (name == "avx2")
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
           __builtin_cpu_supports("f16c");
  if (name == "avx512")
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
           __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
           __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#endif
  return false;
}

// Best first.
std::vector<const KernelSet*> Compiled() {
  std::vector<const KernelSet*> v;
#if MORPHD_X86_KERNELS
  v.push_back(&avx512::Set());
  v.push_back(&avx2::Set());
#endif
  v.push_back(&generic::Set());
  return v;
}

std::string Names(const std::vector<const KernelSet*>& sets) {
  std::string s;
  for (const KernelSet* k : sets) s += std::string(s.empty() ? "" : " ") + k->name;
  return s;
}

const KernelSet& Choose() {
  const char* env = std::getenv("MORPHD_KERNEL");
  if (env && *env) {
    const std::string want = env;
    if (const KernelSet* k = Find(want)) return *k;
    // A start-up configuration error: say what is wrong and stop (no exception escapes into
    // whatever first touched the kernels, possibly a helper thread).
    std::fprintf(stderr,
                 "morphd: MORPHD_KERNEL=%s: not a kernel set this CPU runs (compiled: %s; this "
                 "CPU runs: %s)\n",
                 want.c_str(), Names(Compiled()).c_str(), Names(Supported()).c_str());
    std::exit(2);
  }
  return *Supported().front();
}

}  // namespace

TrainNet::~TrainNet() = default;
Products::~Products() = default;

const KernelSet& Active() {
  static const KernelSet& k = Choose();
  return k;
}

std::vector<const KernelSet*> Supported() {
  std::vector<const KernelSet*> v;
  for (const KernelSet* k : Compiled())
    if (CpuRuns(k->name)) v.push_back(k);
  return v;
}

const KernelSet* Find(const std::string& name) {
  for (const KernelSet* k : Compiled())
    if (name == k->name) return CpuRuns(name) ? k : nullptr;
  return nullptr;
}

std::vector<std::string> CompiledNames() {
  std::vector<std::string> v;
  for (const KernelSet* k : Compiled()) v.push_back(k->name);
  return v;
}

std::string Describe() {
  return std::string(Active().name) + " (this CPU runs: " + Names(Supported()) + ")";
}

namespace {
// The panel layout both packers write: panel p holds rows p*kPanel .. +kPanel-1, column by
// column; rows past `out` are zero. `cast` turns a weight into the stored element.
template <typename T, typename Cast>
void PackPanels(const float* W, int out, int in, int ldw, T* packed, Cast cast) {
  const int np = PaddedOut(out) / kPanel;
  for (int p = 0; p < np; ++p)
    for (int k = 0; k < in; ++k)
      for (int c = 0; c < kPanel; ++c) {
        const int j = p * kPanel + c;
        packed[(static_cast<size_t>(p) * in + k) * kPanel + c] =
            j < out ? cast(W[static_cast<size_t>(j) * ldw + k]) : T{0};
      }
}
}  // namespace

void PackWeights(const float* W, int out, int in, int ldw, float* packed) {
  PackPanels(W, out, in, ldw, packed, [](float w) { return w; });
}

uint16_t FloatToHalf(float f) {
  uint32_t x;
  std::memcpy(&x, &f, sizeof x);
  const uint16_t sign = static_cast<uint16_t>((x >> 16) & 0x8000u);
  x &= 0x7fffffffu;
  if (x > 0x7f800000u) return sign | 0x7e00u;                  // NaN (quiet)
  if (x >= 0x477ff000u) return sign | 0x7c00u;                 // >= 65520 (or inf): infinity
  if (x < 0x38800000u) {                                       // below 2^-14: subnormal half
    float a;
    std::memcpy(&a, &x, sizeof a);
    // a * 2^24 is exact; nearbyint rounds to nearest even (the default rounding mode). 1024
    // (a rounds up to 2^-14) is the smallest normal half's encoding, as it should be.
    return sign | static_cast<uint16_t>(std::nearbyint(a * 16777216.f));
  }
  // Normal: round the 23-bit mantissa to 10 bits (nearest even; a carry bumps the exponent),
  // then rebias the exponent from 127 to 15.
  x += 0xfffu + ((x >> 13) & 1u);
  x -= 112u << 23;
  return sign | static_cast<uint16_t>(x >> 13);
}

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t e = (h >> 10) & 0x1fu, m = h & 0x3ffu;
  uint32_t bits;
  if (e == 0) {
    float v = static_cast<float>(m) * (1.f / 16777216.f);  // subnormal: m * 2^-24, exact
    std::memcpy(&bits, &v, sizeof bits);
  } else if (e == 31) {
    bits = 0x7f800000u | (m << 13);
  } else {
    bits = ((e + 112u) << 23) | (m << 13);
  }
  bits |= sign;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

bool HalfFits(float x) { return std::isfinite(x) && std::abs(x) < 65520.f; }

void PackWeightsHalf(const float* W, int out, int in, int ldw, uint16_t* packed) {
  PackPanels(W, out, in, ldw, packed, [](float w) { return FloatToHalf(w); });
}

}  // namespace morphd::models::kernels
