# The simulated world: Simbody models of the robots in sim/robots/, terrain, actuation, sensing,
# randomisation, rendering and the real-time runner; plus the `morphd sim` and `bench sim` verbs.

# The Simbody system itself, C++17: Simbody 3.7's headers do not compile as C++20 (see params.h).
morphd_library(sim_model
  SOURCES robot_system.cc
  DEPS morphd::proto morphd::simbody Eigen3::Eigen
)
set_target_properties(morphd_sim_model PROPERTIES CXX_STANDARD 17)
# Debian builds Simbody without NDEBUG; its inline header code must see the same definitions.
target_compile_options(morphd_sim_model PRIVATE -UNDEBUG)

morphd_library(sim_world
  SOURCES world.cc motions.cc png.cc render.cc realtime_runner.cc
  DEPS morphd::proto morphd::leg_kinematics Eigen3::Eigen
  PRIVATE_DEPS morphd::sim_model PNG::PNG
)
target_compile_definitions(morphd_sim_world PRIVATE MORPHD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

morphd_library(sim_world_cli
  SOURCES cli.cc bench.cc
  DEPS morphd::sim_world morphd::proto
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::sim_world_cli)
