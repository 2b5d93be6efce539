morphd_test(eval_metrics_test
  SOURCES metrics_test.cc plot_test.cc
  DEPS morphd::eval_metrics GTest::gtest_main)
morphd_test(eval_runner_test
  SOURCES runner_test.cc labelled_execution_test.cc
  DEPS morphd::eval GTest::gtest_main)
morphd_test(eval_policy_test
  SOURCES policy_controller_test.cc
  DEPS morphd::eval_policy morphd::trainer GTest::gmock GTest::gtest_main)
