# Unit tests mirror the source tree (tests/<folder>/<file>_test.cc); end-to-end tests start real
# binaries on 127.0.0.1. Every test derives from morphd::testing::LogCheckedTest.
add_library(morphd_test_support STATIC support/log_checked_test.cc)
add_library(morphd::test_support ALIAS morphd_test_support)
target_link_libraries(morphd_test_support PUBLIC morphd::proto GTest::gtest)
target_include_directories(morphd_test_support PUBLIC ${PROJECT_SOURCE_DIR})

morphd_test(proto_test
  SOURCES proto/textproto_test.cc proto/logging_test.cc proto/observation_test.cc
          proto/robot_test.cc proto/gait_test.cc
  DEPS morphd::proto GTest::gtest_main)

# The CLI binary itself: --help lists the verbs, unknown verbs are refused.
add_test(NAME cli.help COMMAND morphd --help)
set_tests_properties(cli.help PROPERTIES PASS_REGULAR_EXPRESSION "verbs:.*version")
add_test(NAME cli.unknown_verb COMMAND morphd no-such-verb)
set_tests_properties(cli.unknown_verb PROPERTIES PASS_REGULAR_EXPRESSION "unknown verb .no-such-verb.")

# The build refuses a thin client target that would link Simbody.
add_test(NAME build.thin_targets_refuse_simbody
  COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR} -B ${PROJECT_BINARY_DIR}/thin_probe
          -G ${CMAKE_GENERATOR} -DMORPHD_THIN_PROBE=ON -DMORPHD_BUILD_TESTS=OFF)
set_tests_properties(build.thin_targets_refuse_simbody PROPERTIES
  PASS_REGULAR_EXPRESSION "Thin robot-side target 'morphd_thin_probe' links")
