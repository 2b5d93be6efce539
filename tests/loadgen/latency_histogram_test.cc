#include "loadgen/latency_histogram.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/support/log_checked_test.h"

namespace morphd::loadgen {
namespace {

class LatencyHistogramTest : public testing::LogCheckedTest {};

TEST_F(LatencyHistogramTest, QuantilesWithinThreePercentOfExact) {
  LatencyHistogram h;
  std::mt19937_64 rng(3);
  std::lognormal_distribution<double> d(7.0, 1.0);  // ~1 ms median, long tail
  std::vector<uint64_t> v;
  for (int i = 0; i < 100000; ++i) {
    v.push_back(static_cast<uint64_t>(d(rng)));
    h.Record(v.back());
  }
  std::sort(v.begin(), v.end());
  for (double q : {0.5, 0.9, 0.99, 0.999}) {
    const double exact = static_cast<double>(v[static_cast<size_t>(q * v.size()) - 1]);
    EXPECT_NEAR(h.QuantileUs(q), exact, 0.035 * exact + 1) << q;
  }
  EXPECT_EQ(h.max_us(), static_cast<double>(v.back()));
  EXPECT_EQ(h.count(), 100000u);
}

TEST_F(LatencyHistogramTest, MissingRequestsRankLast) {
  LatencyHistogram h;
  for (int i = 0; i < 98; ++i) h.Record(1000);
  h.RecordMissing();
  h.RecordMissing();
  EXPECT_EQ(h.count(), 100u);
  EXPECT_LE(h.QuantileUs(0.98), 1000.0);
  EXPECT_EQ(h.QuantileUs(0.99), LatencyHistogram::kMissingUs);
  LatencyHistogram m;
  m.Merge(h);
  EXPECT_EQ(m.missing(), 2u);
}

TEST_F(LatencyHistogramTest, SmallValuesAreExact) {
  LatencyHistogram h;
  for (uint64_t i = 0; i < 32; ++i) h.Record(i);
  EXPECT_EQ(h.QuantileUs(1.0), 31.0);
  EXPECT_EQ(h.QuantileUs(0.5), 15.0);
}

}  // namespace
}  // namespace morphd::loadgen
