# morphd: one morphology-aware diffusion locomotion policy served to a fleet of quadrupeds.
cmake_minimum_required(VERSION 3.25)
project(morphd VERSION 0.1.0 LANGUAGES CXX)

# --- Options (all prefixed MORPHD_) -------------------------------------------------------
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(_morphd_top_level ON)
else()
  set(_morphd_top_level OFF)
endif()
option(MORPHD_BUILD_TESTS "Build the unit and end-to-end tests" ${_morphd_top_level})
option(MORPHD_WERROR "Treat compiler warnings as errors" OFF)
set(MORPHD_SANITIZE "" CACHE STRING "Sanitizer build: '' (none), 'address' (address+undefined) or 'thread'")
set_property(CACHE MORPHD_SANITIZE PROPERTY STRINGS "" address thread)
# The observation layout every target is built for (proto/observation.h): 3, what the shipped
# models use, has the trunk-velocity estimate in each history step (issue 13); 2 (the models
# shipped until 2026-12-25, without it) still builds, for the earlier models and datasets. One
# value for the whole tree: a model, a dataset and a session all carry the layout and refuse another.
# A build folder configured before layout 3 shipped cached 2 (a STRING entry), the default then;
# it moves to 3, which the shipped models need, once. A -D on the command line makes an entry
# without a type and is kept; _MORPHD_OBS_LAYOUT_DEFAULT marks a cache made since the move.
get_property(_morphd_layout_type CACHE MORPHD_OBS_LAYOUT PROPERTY TYPE)
if(NOT DEFINED CACHE{_MORPHD_OBS_LAYOUT_DEFAULT} AND _morphd_layout_type STREQUAL "STRING"
   AND MORPHD_OBS_LAYOUT STREQUAL "2")
  message(STATUS "MORPHD_OBS_LAYOUT: this build folder cached 2, the default before layout 3 "
                 "shipped; now 3 (configure again with -DMORPHD_OBS_LAYOUT=2 to keep layout 2)")
  set_property(CACHE MORPHD_OBS_LAYOUT PROPERTY VALUE 3)
endif()
set(MORPHD_OBS_LAYOUT 3 CACHE STRING "Observation layout version: 3 (shipped) or 2 (no trunk-velocity estimate)")
set(_MORPHD_OBS_LAYOUT_DEFAULT 3 CACHE INTERNAL "MORPHD_OBS_LAYOUT's default when this cache was made")
set_property(CACHE MORPHD_OBS_LAYOUT PROPERTY STRINGS 2 3)
if(NOT MORPHD_OBS_LAYOUT MATCHES "^[23]$")
  message(FATAL_ERROR "MORPHD_OBS_LAYOUT must be 2 or 3, not '${MORPHD_OBS_LAYOUT}'")
endif()
add_compile_definitions(MORPHD_OBS_LAYOUT=${MORPHD_OBS_LAYOUT})

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(MorphdHelpers)

# --- Dependencies: Debian packages only, never downloaded ---------------------------------
find_package(Threads REQUIRED)
find_package(Protobuf 3.21 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(Simbody 3.7 REQUIRED CONFIG)
find_package(PNG 1.6 REQUIRED)  # sim/world/png.cc: rendered frames
find_package(PkgConfig REQUIRED)
pkg_check_modules(sodium REQUIRED IMPORTED_TARGET libsodium)
# TLS 1.3 on the control plane (libssl-dev).
find_package(OpenSSL 3.0 REQUIRED)
# Standalone Asio (libasio-dev) is header only.
find_path(MORPHD_ASIO_INCLUDE_DIR asio.hpp REQUIRED)
add_library(morphd_asio INTERFACE)
target_include_directories(morphd_asio SYSTEM INTERFACE ${MORPHD_ASIO_INCLUDE_DIR})
target_compile_definitions(morphd_asio INTERFACE ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(morphd_asio INTERFACE Threads::Threads)
add_library(morphd::asio ALIAS morphd_asio)
# Simbody's imported targets carry no namespace; give them one interface target.
add_library(morphd_simbody INTERFACE)
target_include_directories(morphd_simbody SYSTEM INTERFACE ${Simbody_INCLUDE_DIR})
target_link_libraries(morphd_simbody INTERFACE ${Simbody_LIBRARIES})
add_library(morphd::simbody ALIAS morphd_simbody)

# Source revision, baked into model files and `morphd version`.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE MORPHD_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT MORPHD_GIT_REVISION)
  set(MORPHD_GIT_REVISION "unknown")
endif()

# --- The tree, in dependency order: proto -> models -> server / clients -> loadgen -> sim -> app
add_subdirectory(proto)
add_subdirectory(models)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(loadgen)
add_subdirectory(sim)
add_subdirectory(app)

if(MORPHD_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
  # libFuzzer targets, built with clang when it is installed (optional; fuzz/README.md).
  include(fuzz/fuzz.cmake)
endif()

# Lean targets (the robot-side clients and the `morphd-server` binary) must never pull in
# Simbody or the trainer.
morphd_check_thin_targets()
