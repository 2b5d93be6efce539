morphd_test(clients_wire_test
  SOURCES go1_wire_test.cc
  DEPS morphd::robot_wire GTest::gtest_main)
morphd_test(clients_safety_test
  SOURCES safety_test.cc
  DEPS morphd::safety GTest::gtest_main)
morphd_test(clients_session_test
  SOURCES session_test.cc
  DEPS morphd::robot_client GTest::gtest_main)
morphd_test(clients_robot_daemon_test
  SOURCES robot_daemon_test.cc
  DEPS morphd::robot_client GTest::gtest_main)
