# The scheduler's decision rule on a fake clock and a fake step cost (no timing, no sockets).
morphd_test(server_scheduler_rule_test
  SOURCES scheduler_rule_test.cc
  DEPS morphd::server GTest::gtest_main)
# Server tests: the parts one by one (the data plane's intake and answers, one control
# connection on a socket made here), then end-to-end tests on 127.0.0.1 with real sockets.
# The wire codec's own tests are in tests/proto (wire_test.cc).
morphd_test(server_parts_test
  SOURCES data_plane_test.cc control_test.cc test_client.cc
  DEPS morphd::server GTest::gtest_main)
morphd_test(server_test
  SOURCES server_test.cc server_batching_test.cc server_hardening_test.cc server_tls_test.cc server_token_test.cc test_client.cc
  DEPS morphd::server GTest::gtest_main)

# The real `morphd serve` binary answering a client written from proto/README.md alone (plain
# Python with hand-encoded protobuf; no protobuf library needed). Always run (python3 is in
# morphd.sh's packages); the test fails when the script exits non-zero.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME server.readme_client_python
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/readme_client.py $<TARGET_FILE:morphd>
                 ${MORPHD_OBS_LAYOUT})
set_tests_properties(server.readme_client_python PROPERTIES TIMEOUT 60 LABELS e2e)

# Config files and flags of `morphd serve`: the shipped example parses; errors name the field.
add_test(NAME server.config_example_checks
         COMMAND morphd serve --config ${PROJECT_SOURCE_DIR}/server/configs/default.txtpb --check)
set_tests_properties(server.config_example_checks PROPERTIES PASS_REGULAR_EXPRESSION "config ok")
add_test(NAME server.config_unknown_field
         COMMAND morphd serve --config ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_field.txtpb --check)
set_tests_properties(server.config_unknown_field PROPERTIES
                     PASS_REGULAR_EXPRESSION "bad_field.txtpb:2.*max_batc")
add_test(NAME server.config_bad_values
         COMMAND morphd serve --scheduler.sampler ddpm --scheduler.steps 10 --check)
set_tests_properties(server.config_bad_values PROPERTIES PASS_REGULAR_EXPRESSION "scheduler.steps: ddpm runs the model.s K = 60 steps, got 10")
# Safe defaults: no plaintext listener beyond loopback (the default bind is 0.0.0.0).
add_test(NAME server.refuses_open_bind_without_tls
         COMMAND morphd serve --tcp_port 0 --udp_port 0 --metrics_port -1)
set_tests_properties(server.refuses_open_bind_without_tls PROPERTIES
                     PASS_REGULAR_EXPRESSION "reaches beyond loopback but no TLS material")
add_test(NAME server.flag_unknown COMMAND morphd serve --scheduler.max_batc 3)
set_tests_properties(server.flag_unknown PROPERTIES PASS_REGULAR_EXPRESSION "unknown flag --scheduler.max_batc")
