# The client farm: the open-loop load generator (virtual robots without physics speaking the
# real wire protocol), the server capacity benchmark built on it, and the farm of simulated
# robots each through the real robot daemon (needs sim/world; without it `morphd farm` says why).
morphd_library(farm_loadgen
  SOURCES loadgen.cc latency_histogram.cc
  DEPS morphd::proto Threads::Threads
)
if(TARGET morphd_sim_world)
  # The worlds apart from the server: see farm_world.h (AVX flags and Eigen alignment).
  morphd_library(farm_world
    SOURCES farm_world.cc
    DEPS morphd::robot_client morphd::sim_world morphd::eval_metrics morphd::proto Eigen3::Eigen
  )
  morphd_library(farm
    SOURCES farm.cc farm_report.cc
    DEPS morphd::farm_world morphd::farm_loadgen morphd::robot_client morphd::server
         morphd::models morphd::eval_metrics morphd::proto Eigen3::Eigen Threads::Threads
  )
  set(_farm_cli_sources cli.cc server_bench.cc farm_cli.cc)
  set(_farm_cli_deps morphd::farm)
else()
  set(_farm_cli_sources cli.cc server_bench.cc farm_cli_stub.cc)
  set(_farm_cli_deps)
endif()
morphd_library(farm_cli
  SOURCES ${_farm_cli_sources}
  DEPS morphd::farm_loadgen morphd::server morphd::models ${_farm_cli_deps}
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::farm_cli)
