# The top floor's own code: the controller factory behind `morphd eval` / `morphd plot`.
morphd_test(app_test
  SOURCES eval_cli_test.cc
  DEPS morphd::app GTest::gmock GTest::gtest_main)
# `morphd report`'s command lines, figures and refusals.
morphd_test(app_report_test
  SOURCES report_test.cc
  DEPS morphd::app GTest::gmock GTest::gtest_main)

# The CI test of `morphd report`: a --quick report on the shipped models (1 seed, short
# episodes, one robot in most sections), then what it wrote is checked (output_check_test.cc).
add_test(NAME cli.report_quick
         COMMAND morphd report --quick --out ${CMAKE_CURRENT_BINARY_DIR}/report_quick)
set_tests_properties(cli.report_quick PROPERTIES FIXTURES_SETUP report_quick TIMEOUT 600
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*report.md and [0-9]+ more files")
# The demo's output: ctest's cli.demo_short (tests/CMakeLists.txt) writes it.
add_executable(app_output_check output_check_test.cc)
target_link_libraries(app_output_check PRIVATE morphd::app GTest::gtest GTest::gmock GTest::gtest_main)
add_test(NAME cli.report_quick_output COMMAND app_output_check --gtest_filter=ReportOutput.*)
set_tests_properties(cli.report_quick_output PROPERTIES FIXTURES_REQUIRED report_quick
                     ENVIRONMENT MORPHD_REPORT_OUT=${CMAKE_CURRENT_BINARY_DIR}/report_quick LABELS unit)
add_test(NAME cli.demo_short_output COMMAND app_output_check --gtest_filter=DemoOutput.*)
set_tests_properties(cli.demo_short_output PROPERTIES FIXTURES_REQUIRED demo_short
                     ENVIRONMENT MORPHD_DEMO_OUT=${PROJECT_BINARY_DIR}/tests/demo_short LABELS unit)
