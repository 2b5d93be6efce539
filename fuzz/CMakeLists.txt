# The libFuzzer targets as a project of their own, built with clang (libFuzzer, ASan, UBSan).
# The top level adds it through ExternalProject (fuzz/fuzz.cmake) when clang++ can link
# -fsanitize=fuzzer; it compiles the few sources each target needs straight from the tree.
# MORPHD_ROOT: the source tree.
cmake_minimum_required(VERSION 3.25)
project(morphd_fuzz CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(Threads REQUIRED)
find_package(Protobuf 3.21 REQUIRED)
find_package(spdlog REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(sodium REQUIRED IMPORTED_TARGET libsodium)

set(R ${MORPHD_ROOT})
file(GLOB protos ${R}/proto/*.proto)
set(PROJECT_VERSION fuzz)
set(MORPHD_GIT_REVISION fuzz)
configure_file(${R}/proto/version.h.in ${PROJECT_BINARY_DIR}/proto/version.h @ONLY)

set(flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
          -fno-omit-frame-pointer -g -O1)
add_library(fuzz_support STATIC ${protos}
  ${R}/proto/textproto.cc ${R}/proto/logging.cc ${R}/proto/robot.cc ${R}/proto/wire.cc
  ${R}/proto/dataset_file.cc ${R}/models/model_file.cc ${R}/models/layout.cc ${R}/models/schedule.cc)
protobuf_generate(TARGET fuzz_support LANGUAGE cpp IMPORT_DIRS ${R}/proto
                  PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/proto)
target_include_directories(fuzz_support PUBLIC ${R} ${PROJECT_BINARY_DIR})
target_link_libraries(fuzz_support PUBLIC protobuf::libprotobuf spdlog::spdlog PkgConfig::sodium
                      Threads::Threads)
target_compile_options(fuzz_support PRIVATE ${flags})

foreach(t frame_reader datagram textproto model_file dataset)
  add_executable(fuzz_${t} ${t}.cc)
  target_compile_options(fuzz_${t} PRIVATE ${flags})
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${t} PRIVATE fuzz_support)
endforeach()
