morphd_test(expert_model_test
  SOURCES gait_clock_test.cc
  DEPS morphd::expert_model GTest::gtest_main)
# A few seconds of simulation in all: one short Go1 episode per test.
morphd_test(expert_controller_test
  SOURCES expert_controller_test.cc expert_pronk_test.cc collector_test.cc
  DEPS morphd::collector morphd::experts morphd::eval morphd::dataset GTest::gtest_main)
