morphd_test(farm_loadgen_test
  SOURCES latency_histogram_test.cc loadgen_test.cc
  DEPS morphd::farm_loadgen morphd::server GTest::gtest_main)
