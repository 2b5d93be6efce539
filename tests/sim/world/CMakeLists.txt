morphd_test(sim_world_test
  SOURCES world_test.cc render_test.cc realtime_runner_test.cc
  DEPS morphd::sim_world GTest::gtest_main)
