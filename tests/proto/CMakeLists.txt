morphd_test(proto_test
  SOURCES textproto_test.cc logging_test.cc observation_test.cc robot_test.cc gait_test.cc
          cli_test.cc json_test.cc
  DEPS morphd::proto GTest::gtest_main)
