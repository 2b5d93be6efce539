morphd_test(eval_metrics_test
  SOURCES metrics_test.cc
  DEPS morphd::eval_metrics GTest::gtest_main)
