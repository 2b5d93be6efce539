if(NOT TARGET morphd_sim_bridge)
  return()
endif()
morphd_test(sim_bridge_test
  SOURCES sim_robot_test.cc
  DEPS morphd::sim_bridge morphd::robot_client morphd::sim_world GTest::gtest_main)
