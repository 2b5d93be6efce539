# The client farm: the open-loop load generator (virtual robots without physics speaking the
# real wire protocol) and the server capacity benchmark built on it.
morphd_library(farm_loadgen
  SOURCES loadgen.cc latency_histogram.cc
  DEPS morphd::proto Threads::Threads
)
morphd_library(farm_cli
  SOURCES cli.cc server_bench.cc
  DEPS morphd::farm_loadgen morphd::server morphd::models
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::farm_cli)
