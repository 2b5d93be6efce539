# The top floor's own code: the controller factory behind `morphd eval` / `morphd plot`.
morphd_test(app_test
  SOURCES eval_cli_test.cc server_bench_test.cc
  DEPS morphd::app GTest::gmock GTest::gtest_main)
# `morphd report`'s command lines, figures and refusals.
morphd_test(app_report_test
  SOURCES report_test.cc
  DEPS morphd::app GTest::gmock GTest::gtest_main)

# The CI test of `morphd report`: a --quick report on the shipped models (1 seed, short
# episodes, one robot in most sections), then what it wrote is checked (output_check_test.cc).
add_test(NAME cli.report_quick
         COMMAND morphd report --quick --out ${CMAKE_CURRENT_BINARY_DIR}/report_quick)
# Its time: about 135 s at load 7 on 2 cores, 490 s in the full suite (-j2) at load 10-13; the
# limit is a hang guard above that.
set_tests_properties(cli.report_quick PROPERTIES FIXTURES_SETUP report_quick TIMEOUT 900
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*report.md and [0-9]+ more files")
# The demo's output: ctest's cli.demo_short (tests/CMakeLists.txt) writes it.
add_executable(app_output_check output_check_test.cc)
target_link_libraries(app_output_check PRIVATE morphd::app GTest::gtest GTest::gmock GTest::gtest_main)
# --sections into that folder: report.md keeps the other sections and its head (a copy of the
# file before goes to report.before.md; the output check compares the two).
add_test(NAME cli.report_quick_sections
         COMMAND sh -c "cp \"$1/report.md\" \"$1/report.before.md\" && exec \"$2\" report --quick --sections transitions --out \"$1\""
                 _ ${CMAKE_CURRENT_BINARY_DIR}/report_quick $<TARGET_FILE:morphd>)
set_tests_properties(cli.report_quick_sections PROPERTIES FIXTURES_REQUIRED report_quick
                     FIXTURES_SETUP report_quick_updated TIMEOUT 300
                     PASS_REGULAR_EXPRESSION "updated [^\n]*report.md \\(transitions\\)")
add_test(NAME cli.report_quick_output COMMAND app_output_check --gtest_filter=ReportOutput.*)
set_tests_properties(cli.report_quick_output PROPERTIES FIXTURES_REQUIRED "report_quick;report_quick_updated"
                     ENVIRONMENT MORPHD_REPORT_OUT=${CMAKE_CURRENT_BINARY_DIR}/report_quick LABELS unit)
add_test(NAME cli.demo_short_output COMMAND app_output_check --gtest_filter=DemoOutput.*)
set_tests_properties(cli.demo_short_output PROPERTIES FIXTURES_REQUIRED demo_short
                     ENVIRONMENT MORPHD_DEMO_OUT=${PROJECT_BINARY_DIR}/tests/demo_short LABELS unit)

# The pages (index.html) of both in a real headless browser (page_check_test.cc): every image
# decodes, the demo's screenshot shows robots.png, and a copy without robots.png is caught.
# Without Chromium the binary exits 77: ctest reports the tests as skipped, not passed.
add_executable(app_page_check page_check_test.cc)
target_link_libraries(app_page_check PRIVATE morphd::app morphd::test_support GTest::gtest GTest::gmock)
add_test(NAME cli.demo_short_page COMMAND app_page_check --gtest_filter=PageCheck.Demo*)
set_tests_properties(cli.demo_short_page PROPERTIES FIXTURES_REQUIRED demo_short SKIP_RETURN_CODE 77 TIMEOUT 400
                     ENVIRONMENT "MORPHD_DEMO_OUT=${PROJECT_BINARY_DIR}/tests/demo_short;MORPHD_PAGE_CHECK_DIR=${CMAKE_CURRENT_BINARY_DIR}/page_check")
add_test(NAME cli.report_quick_page COMMAND app_page_check --gtest_filter=PageCheck.Report*)
set_tests_properties(cli.report_quick_page PROPERTIES FIXTURES_REQUIRED "report_quick;report_quick_updated" SKIP_RETURN_CODE 77 TIMEOUT 400
                     ENVIRONMENT "MORPHD_REPORT_OUT=${CMAKE_CURRENT_BINARY_DIR}/report_quick;MORPHD_PAGE_CHECK_DIR=${CMAKE_CURRENT_BINARY_DIR}/page_check")
# `morphd drill`, short: replicas killed, restarted, drained under three walking robots
# (drill_short.sh says what it asserts). Real time on a shared machine: run alone.
if(EXISTS ${PROJECT_SOURCE_DIR}/sim/robots/go1.txtpb)
  add_test(NAME app.drill_short COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/drill_short.sh $<TARGET_FILE:morphd>)
  set_tests_properties(app.drill_short PROPERTIES PASS_REGULAR_EXPRESSION "drill PASSED"
                       TIMEOUT 120 RUN_SERIAL TRUE)
  add_test(NAME app.drill_names_a_bad_flag COMMAND morphd drill --replicas 1)
  set_tests_properties(app.drill_names_a_bad_flag PROPERTIES
                       PASS_REGULAR_EXPRESSION "replicas must be in 2..16, got 1")
endif()
# `morphd bench server` names a bad --min_requests (before loading anything).
add_test(NAME app.bench_server_names_a_bad_flag COMMAND morphd bench server --min_requests -5)
set_tests_properties(app.bench_server_names_a_bad_flag PROPERTIES
                     PASS_REGULAR_EXPRESSION "--min_requests must be in \\[0, 1000000\\], got -5")
# ... and a --shards outside the server's own range (server::ResolveShards).
add_test(NAME app.bench_server_refuses_too_many_shards COMMAND morphd bench server --shards 65)
set_tests_properties(app.bench_server_refuses_too_many_shards PROPERTIES
                     PASS_REGULAR_EXPRESSION "--shards: scheduler.shards must be in 0..64 \\(0 = one per CPU\\), got 65")
