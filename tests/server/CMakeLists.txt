# Server tests: wire codec units and end-to-end tests on 127.0.0.1 with real sockets.
morphd_test(server_wire_test
  SOURCES wire_test.cc
  DEPS morphd::proto GTest::gtest_main)
morphd_test(server_test
  SOURCES server_test.cc test_client.cc
  DEPS morphd::server GTest::gtest_main)

# The real `morphd serve` binary answering a client written from proto/README.md alone (plain
# Python with hand-encoded protobuf; no protobuf library needed).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME server.readme_client_python
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/readme_client.py $<TARGET_FILE:morphd>)
  set_tests_properties(server.readme_client_python PROPERTIES TIMEOUT 60 LABELS e2e
                       PASS_REGULAR_EXPRESSION "PASS")
else()
  message(STATUS "python3 not found: tests/server/readme_client.py will not run")
endif()
