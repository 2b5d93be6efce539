morphd_test(loadgen_test
  SOURCES latency_histogram_test.cc loadgen_test.cc
  DEPS morphd::loadgen morphd::server GTest::gtest_main)
