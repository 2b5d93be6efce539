# Unit tests mirror the source tree (tests/<folder>/<file>_test.cc); end-to-end tests start real
# binaries on 127.0.0.1. Every test derives from morphd::testing::LogCheckedTest.
add_library(morphd_test_support STATIC support/log_checked_test.cc)
add_library(morphd::test_support ALIAS morphd_test_support)
target_link_libraries(morphd_test_support PUBLIC morphd::proto GTest::gtest)
target_include_directories(morphd_test_support PUBLIC ${PROJECT_SOURCE_DIR})

# One CMakeLists per mirrored folder (tests/models/, tests/sim/world/, ...), each owning its tests.
file(GLOB_RECURSE _morphd_test_dirs LIST_DIRECTORIES false CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
list(SORT _morphd_test_dirs)
foreach(f ${_morphd_test_dirs})
  get_filename_component(d ${f} DIRECTORY)
  add_subdirectory(${d})
endforeach()

# The CLI binary itself: --help lists the verbs, unknown verbs are refused.
add_test(NAME cli.help COMMAND morphd --help)
set_tests_properties(cli.help PROPERTIES PASS_REGULAR_EXPRESSION "verbs:.*version")
add_test(NAME cli.unknown_verb COMMAND morphd no-such-verb)
set_tests_properties(cli.unknown_verb PROPERTIES PASS_REGULAR_EXPRESSION "unknown verb .no-such-verb.")

# The build refuses a lean target (robot side or morphd-server) that would link Simbody.
add_test(NAME build.thin_targets_refuse_simbody
  COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR} -B ${PROJECT_BINARY_DIR}/thin_probe
          -G ${CMAKE_GENERATOR} -DMORPHD_THIN_PROBE=ON -DMORPHD_BUILD_TESTS=OFF)
set_tests_properties(build.thin_targets_refuse_simbody PROPERTIES
  PASS_REGULAR_EXPRESSION "Lean target 'morphd_thin_probe' links")

# The README's main job, shortened: every stage runs and the demo ends cleanly.
add_test(NAME cli.demo_short COMMAND morphd demo --farm_seconds 4 --render_seconds 1 --serve_robots 3 --serve_seconds 1 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_short)
set_tests_properties(cli.demo_short PROPERTIES PASS_REGULAR_EXPRESSION "demo finished in [0-9]+ s\n"
                     TIMEOUT 300 FIXTURES_SETUP demo_short)
add_test(NAME cli.demo_bad_flag COMMAND morphd demo --farm_seconds -1)
set_tests_properties(cli.demo_bad_flag PROPERTIES PASS_REGULAR_EXPRESSION "demo flags out of range")
