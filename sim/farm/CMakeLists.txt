# The client farm: simulated robots, each through the real robot daemon, against a policy
# server (in-process or external), with fault injection and latency/tracking reports; and the
# `morphd farm` verb. The physics-free load generator it shares with the benches is loadgen/.
# The worlds apart from the server: see farm_world.h (AVX flags and Eigen alignment).
morphd_library(farm_world
  SOURCES farm_world.cc
  DEPS morphd::robot_client morphd::sim_world morphd::eval_metrics morphd::proto Eigen3::Eigen
)
morphd_library(farm
  SOURCES farm.cc farm_config.cc farm_server.cc farm_link.cc farm_report.cc farm_cli.cc
  DEPS morphd::farm_world morphd::loadgen morphd::robot_client morphd::server
       morphd::models morphd::eval_metrics morphd::proto Eigen3::Eigen Threads::Threads
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::farm)
