# Each test runs simulated robots paced in real time: one at a time (two at once on a loaded
# 2-core machine starved the simulation and the daemon's 0.2 s state timeout stopped the robot).
morphd_test(sim_bridge_test
  SOURCES sim_robot_test.cc observation_agreement_test.cc
  DEPS morphd::sim_bridge morphd::robot_client morphd::sim_world GTest::gtest_main
  PROPERTIES RESOURCE_LOCK realtime_sim)
