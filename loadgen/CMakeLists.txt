# The load generator: physics-free virtual robots that speak the real wire protocol to a policy
# server, open loop, and the latency histogram they record into. Used by `morphd loadgen`,
# `morphd bench server`, the demo and the farm (sim/farm). No physics, no model: proto/ only.
morphd_library(loadgen
  SOURCES loadgen.cc latency_histogram.cc
  DEPS morphd::proto Threads::Threads
)
