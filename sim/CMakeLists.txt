# The simulated world and everything that runs on it; the top of the dependency graph.
# Sub-folders (world/, experts/, farm/, ...) each define their libraries and append what the
# `morphd` CLI needs to the global property MORPHD_CLI_LIBS
# (set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::x)). models/, server/ and clients/
# do the same for their verbs.
foreach(sub world experts farm eval bridge)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()

# The `morphd` CLI lives here because it is the one binary that may see every module.
get_property(_cli_libs GLOBAL PROPERTY MORPHD_CLI_LIBS)
morphd_executable(morphd
  SOURCES cli/main.cc cli/verbs.cc cli/demo.cc
  DEPS morphd::proto Eigen3::Eigen ${_cli_libs}
       morphd::server morphd::farm_loadgen morphd::sim_world morphd::eval morphd::experts
)
