# The simulated world and everything that runs on it; the top of the dependency graph.
# The `morphd` CLI lives here because it is the one binary that may see every module.
morphd_executable(morphd
  SOURCES cli/main.cc cli/verbs.cc
  DEPS morphd::proto Eigen3::Eigen
)
