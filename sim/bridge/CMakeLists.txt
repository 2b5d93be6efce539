# Simulated robots behind their real robots' wires (sim::World + the clients' wire codecs), and
# the `morphd sim-robot` verb. Without sim/world only the verb exists, saying why it cannot run.
if(NOT TARGET morphd_sim_world)
  morphd_library(sim_bridge SOURCES cli_stub.cc DEPS morphd::proto)
else()
  morphd_library(sim_bridge
    SOURCES sim_robot.cc cli.cc
    DEPS morphd::sim_world morphd::robot_client morphd::proto Eigen3::Eigen
  )
endif()
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::sim_bridge)
