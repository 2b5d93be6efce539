# Included by the top-level CMakeLists.txt: builds fuzz/ with clang when clang++ can link
# -fsanitize=fuzzer (Debian's clang + libclang-rt-dev; neither is required), and adds one
# short ctest per target (fuzz.<target>, MORPHD_FUZZ_SECONDS each, default 5).
option(MORPHD_FUZZ "Build and briefly run the libFuzzer targets when clang is available" ON)
set(MORPHD_FUZZ_SECONDS 5 CACHE STRING "Seconds each fuzz.<target> ctest runs")
if(NOT MORPHD_FUZZ OR NOT MORPHD_BUILD_TESTS)
  return()
endif()
find_program(MORPHD_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)
set(_fuzz_ok 1)
if(MORPHD_CLANGXX)
  set(_probe ${PROJECT_BINARY_DIR}/fuzz_probe)
  file(WRITE ${_probe}.cc
       "extern \"C\" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }\n")
  execute_process(COMMAND ${MORPHD_CLANGXX} -fsanitize=fuzzer,address ${_probe}.cc -o ${_probe}
                  RESULT_VARIABLE _fuzz_ok OUTPUT_QUIET ERROR_QUIET)
endif()
if(NOT MORPHD_CLANGXX OR NOT _fuzz_ok EQUAL 0)
  message(STATUS "fuzz/: no clang++ that links -fsanitize=fuzzer; fuzz targets not built")
  return()
endif()
message(STATUS "fuzz/: libFuzzer targets built with ${MORPHD_CLANGXX}")
include(ExternalProject)
set(MORPHD_FUZZ_TARGETS frame_reader datagram textproto model_file dataset)
set(_byproducts "")
foreach(t ${MORPHD_FUZZ_TARGETS})
  list(APPEND _byproducts ${PROJECT_BINARY_DIR}/fuzz/fuzz_${t})
endforeach()
ExternalProject_Add(morphd_fuzz
  SOURCE_DIR ${PROJECT_SOURCE_DIR}/fuzz
  BINARY_DIR ${PROJECT_BINARY_DIR}/fuzz
  CMAKE_GENERATOR ${CMAKE_GENERATOR}
  CMAKE_ARGS -DCMAKE_CXX_COMPILER=${MORPHD_CLANGXX} -DMORPHD_ROOT=${PROJECT_SOURCE_DIR}
             -DCMAKE_BUILD_TYPE=RelWithDebInfo
             -DCMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
  BUILD_ALWAYS ON
  BUILD_BYPRODUCTS ${_byproducts}
  INSTALL_COMMAND "")
foreach(t ${MORPHD_FUZZ_TARGETS})
  add_test(NAME fuzz.${t}
           COMMAND sh ${PROJECT_SOURCE_DIR}/fuzz/run.sh ${PROJECT_BINARY_DIR}/fuzz/fuzz_${t}
                   ${PROJECT_SOURCE_DIR}/fuzz/corpus/${t} ${MORPHD_FUZZ_SECONDS})
  # Alone: a fuzzer takes a whole core, and the realtime farm / daemon tests beside it would
  # see that as load.
  set_tests_properties(fuzz.${t} PROPERTIES LABELS fuzz TIMEOUT 300 RUN_SERIAL TRUE)
endforeach()
