#include "loadgen/latency_histogram.h"

#include <algorithm>
#include <bit>
#include <cmath>

namespace morphd::loadgen {

int LatencyHistogram::Index(uint64_t v) {
  constexpr uint64_t kSub = 1u << kSubBits;
  if (v < kSub) return static_cast<int>(v);  // exact below 32 us
  const int msb = 63 - std::countl_zero(v);  // >= kSubBits
  const int octave = msb - kSubBits + 1;
  const uint64_t sub = (v >> (msb - kSubBits)) & (kSub - 1);
  const int i = (octave << kSubBits) + static_cast<int>(sub);
  return std::min(i, kBuckets - 1);
}

uint64_t LatencyHistogram::UpperBound(int i) {
  constexpr uint64_t kSub = 1u << kSubBits;
  if (i < static_cast<int>(kSub)) return static_cast<uint64_t>(i);
  const int octave = i >> kSubBits;
  const uint64_t sub = static_cast<uint64_t>(i) & (kSub - 1);
  const int shift = octave - 1;
  return (((kSub | sub) + 1) << shift) - 1;
}

void LatencyHistogram::Record(uint64_t us) {
  ++buckets_[Index(us)];
  ++count_;
  sum_ += us;
  max_ = std::max(max_, us);
}

void LatencyHistogram::Merge(const LatencyHistogram& o) {
  for (int i = 0; i < kBuckets; ++i) buckets_[i] += o.buckets_[i];
  count_ += o.count_;
  missing_ += o.missing_;
  sum_ += o.sum_;
  max_ = std::max(max_, o.max_);
}

double LatencyHistogram::QuantileUs(double q) const {
  const uint64_t n = count();
  if (n == 0) return 0;
  const uint64_t rank = static_cast<uint64_t>(std::ceil(std::clamp(q, 0.0, 1.0) * n));
  uint64_t cum = 0;
  for (int i = 0; i < kBuckets; ++i) {
    cum += buckets_[i];
    if (cum >= std::max<uint64_t>(rank, 1))
      return static_cast<double>(std::min<uint64_t>(UpperBound(i), max_));
  }
  return kMissingUs;
}

}  // namespace morphd::loadgen
