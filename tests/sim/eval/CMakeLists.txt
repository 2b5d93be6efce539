morphd_test(eval_metrics_test
  SOURCES metrics_test.cc plot_test.cc
  DEPS morphd::eval_metrics GTest::gtest_main)
if(TARGET morphd_eval)
  morphd_test(eval_runner_test
    SOURCES runner_test.cc
    DEPS morphd::eval GTest::gtest_main)
endif()
if(TARGET morphd_eval_policy)
  morphd_test(eval_policy_test
    SOURCES policy_controller_test.cc
    DEPS morphd::eval_policy morphd::eval_cli morphd::trainer GTest::gmock GTest::gtest_main)
endif()
