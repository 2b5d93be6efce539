morphd_test(expert_model_test
  SOURCES leg_kinematics_test.cc gait_clock_test.cc
  DEPS morphd::expert_model GTest::gtest_main)
