// An HDR-style latency histogram: log-linear buckets (32 linear sub-buckets per power of two,
// relative error <= 1/32 ~ 3 %) over 1 us .. 2^36 us, constant memory, O(1) record.
// Values are microseconds. Not thread-safe (one writer); Merge() combines histograms.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace morphd::loadgen {

class LatencyHistogram {
 public:
  static constexpr int kSubBits = 5;                // 32 sub-buckets per octave
  static constexpr int kOctaves = 36;
  static constexpr int kBuckets = (kOctaves + 1) << kSubBits;

  void Record(uint64_t us);
  // Records a request that never got a usable answer: counts as larger than any latency.
  void RecordMissing() { ++missing_; }
  void Merge(const LatencyHistogram& o);
  uint64_t count() const { return count_ + missing_; }  // including missing
  uint64_t missing() const { return missing_; }
  // Latency at quantile q in [0, 1] over every request (missing ones rank last); returns
  // +inf (as a huge value, kMissingUs) when q falls among the missing.
  double QuantileUs(double q) const;
  double QuantileMs(double q) const { return QuantileUs(q) / 1000.0; }
  double max_us() const { return static_cast<double>(max_); }
  double mean_us() const { return count_ ? static_cast<double>(sum_) / count_ : 0.0; }
  static constexpr double kMissingUs = 1e12;

 private:
  static int Index(uint64_t v);
  static uint64_t UpperBound(int index);
  std::array<uint64_t, kBuckets> buckets_{};
  uint64_t count_ = 0, missing_ = 0, max_ = 0, sum_ = 0;
};

}  // namespace morphd::loadgen
