# The top floor's own code: the controller factory behind `morphd eval` / `morphd plot`.
morphd_test(app_test
  SOURCES eval_cli_test.cc
  DEPS morphd::app GTest::gmock GTest::gtest_main)
