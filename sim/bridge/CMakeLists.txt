# Simulated robots behind their real robots' wires (sim::World + the clients' wire codecs), and
# the `morphd sim-robot` verb.
morphd_library(sim_bridge
  SOURCES sim_robot.cc cli.cc
  DEPS morphd::sim_world morphd::robot_client morphd::proto Eigen3::Eigen
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::sim_bridge)
