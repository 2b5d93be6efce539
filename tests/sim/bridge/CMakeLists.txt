if(NOT TARGET morphd_sim_world)
  return()  # the stub bridge has nothing to test
endif()
morphd_test(sim_bridge_test
  SOURCES sim_robot_test.cc
  DEPS morphd::sim_bridge morphd::robot_client morphd::sim_world GTest::gtest_main)
