morphd_test(clients_wire_test
  SOURCES go1_wire_test.cc
  DEPS morphd::robot_wire GTest::gtest_main)
morphd_test(clients_safety_test
  SOURCES safety_test.cc
  DEPS morphd::safety GTest::gtest_main)
