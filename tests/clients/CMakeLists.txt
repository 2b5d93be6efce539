morphd_test(clients_wire_test
  SOURCES go1_wire_test.cc
  DEPS morphd::robot_wire GTest::gtest_main)
# The byte vectors the wire test reads are what go1_vectors.py builds from the public layouts
# (Python 3 is optional: without it only this freshness check is skipped).
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME clients.go1_vectors_are_current
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/go1_vectors.py --check
            ${CMAKE_CURRENT_SOURCE_DIR}/go1_vectors.inc)
endif()
morphd_test(clients_stoch5_wire_test
  SOURCES stoch5_wire_test.cc
  DEPS morphd::robot_client GTest::gtest_main)
morphd_test(clients_probe_test
  SOURCES probe_test.cc
  DEPS morphd::robot_client GTest::gtest_main)
morphd_test(clients_safety_test
  SOURCES safety_test.cc
  DEPS morphd::safety GTest::gtest_main)
morphd_test(clients_session_test
  SOURCES session_test.cc
  DEPS morphd::robot_client morphd::server GTest::gtest_main)  # the server: TLS end to end
morphd_test(clients_robot_daemon_test
  SOURCES robot_daemon_test.cc
  DEPS morphd::robot_client GTest::gtest_main)

# The shipped deploy configs parse and validate (real robots' descriptions taken from the tree).
if(EXISTS ${PROJECT_SOURCE_DIR}/sim/robots/go1.txtpb)
foreach(cfg go1 stoch5 sim-go1 sim-stoch5)
  string(REGEX REPLACE "^sim-" "" _robot ${cfg})
  if(cfg MATCHES "^sim-")  # loopback, plaintext
    add_test(NAME clients.deploy_config_${cfg}
      COMMAND morphd-robot --check --config ${PROJECT_SOURCE_DIR}/deploy/${cfg}.txtpb
              --description=${PROJECT_SOURCE_DIR}/sim/robots/${_robot}.txtpb --log.file=)
  else()  # real robots: TLS, with certificates made at test time
    add_test(NAME clients.deploy_config_${cfg}
      COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_deploy_config.sh $<TARGET_FILE:morphd>
              $<TARGET_FILE:morphd-robot> ${PROJECT_SOURCE_DIR}/deploy/${cfg}.txtpb
              ${PROJECT_SOURCE_DIR}/sim/robots/${_robot}.txtpb)
  endif()
  set_tests_properties(clients.deploy_config_${cfg} PROPERTIES PASS_REGULAR_EXPRESSION "config ok")
endforeach()
add_test(NAME clients.probe_help_lists_it COMMAND morphd-robot --help)
set_tests_properties(clients.probe_help_lists_it PROPERTIES PASS_REGULAR_EXPRESSION "--probe ")
# Without TLS a daemon only talks to a server on this machine.
add_test(NAME clients.daemon_refuses_plaintext_beyond_loopback
  COMMAND morphd-robot --check --config ${PROJECT_SOURCE_DIR}/deploy/go1.txtpb
          --description=${PROJECT_SOURCE_DIR}/sim/robots/go1.txtpb --log.file=
          --session.tls.ca_file= --session.tls.cert_file= --session.tls.key_file=)
set_tests_properties(clients.daemon_refuses_plaintext_beyond_loopback PROPERTIES
  PASS_REGULAR_EXPRESSION "192.168.123.50 is not on this machine and session.tls is not configured")
add_test(NAME clients.daemon_names_a_bad_flag COMMAND morphd-robot --check --safety.ramp_s=0
         --description=${PROJECT_SOURCE_DIR}/sim/robots/go1.txtpb)
set_tests_properties(clients.daemon_names_a_bad_flag PROPERTIES
  PASS_REGULAR_EXPRESSION "ramp_s must be > 0")
endif()

# The fake server as a process (deploy/sim_demo.sh SERVER=fake): a stand-in policy for demos.
morphd_executable(morphd-fake-server
  SOURCES fake_server_main.cc
  DEPS morphd::robot_client)
target_include_directories(morphd-fake-server PRIVATE ${PROJECT_SOURCE_DIR})

# The session against the real `morphd serve` binary (spawned on ephemeral ports).
morphd_test(clients_real_server_test
  SOURCES real_server_test.cc
  DEPS morphd::robot_client GTest::gtest_main)
target_compile_definitions(clients_real_server_test PRIVATE MORPHD_BIN="$<TARGET_FILE:morphd>")
add_dependencies(clients_real_server_test morphd)

# Discovery: a name's every address, robots spread by rendezvous hash, failover at once.
morphd_test(clients_discovery_test
  SOURCES discovery_test.cc
  DEPS morphd::robot_client GTest::gtest_main)

# A session answered from its token by a replica that never answered its Hello (real servers).
morphd_test(clients_fleet_token_test
  SOURCES fleet_token_test.cc
  DEPS morphd::robot_client morphd::server GTest::gtest_main)
