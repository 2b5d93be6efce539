# Server tests: wire codec units and end-to-end tests on 127.0.0.1 with real sockets.
morphd_test(server_wire_test
  SOURCES wire_test.cc
  DEPS morphd::proto GTest::gtest_main)
morphd_test(server_test
  SOURCES server_test.cc test_client.cc
  DEPS morphd::server GTest::gtest_main)
