# The root of the dependency graph: wire and file messages, their codec helpers, and the few
# conventions everything shares (joint order, observation layout, gaits, config files, logging).
# Every .proto in this folder is compiled (add a file, re-run cmake).
file(GLOB MORPHD_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.proto)
list(TRANSFORM MORPHD_PROTOS REPLACE "^${CMAKE_CURRENT_SOURCE_DIR}/(.*)\\.proto$"
     "${PROJECT_BINARY_DIR}/proto/\\1.pb.cc" OUTPUT_VARIABLE MORPHD_PROTO_SOURCES)
configure_file(version.h.in ${PROJECT_BINARY_DIR}/proto/version.h @ONLY)

morphd_library(proto THIN
  SOURCES ${MORPHD_PROTOS} cli.cc json.cc textproto.cc logging.cc robot.cc wire.cc
  DEPS protobuf::libprotobuf spdlog::spdlog Threads::Threads PkgConfig::sodium
)
protobuf_generate(TARGET morphd_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/proto)
# .proto files import each other by bare name ("robot.proto"); C++ includes "proto/robot.pb.h".
# Generated code is not ours to warn about.
set_source_files_properties(${MORPHD_PROTO_SOURCES} PROPERTIES COMPILE_OPTIONS "-w")

# Analytic leg kinematics and the trunk-velocity estimate of observation layout 3 (the
# simulator, the experts and the robot daemons share it).
morphd_library(leg_kinematics THIN SOURCES leg_kinematics.cc DEPS morphd::proto Eigen3::Eigen)

# TLS 1.3 for the control plane: fleet certificates, contexts, the robot-side channel (tls.h).
morphd_library(tls THIN SOURCES tls.cc DEPS morphd::proto OpenSSL::SSL OpenSSL::Crypto)

# The expert dataset file format (dataset_file.h): written by `morphd collect`, read by the trainer.
morphd_library(dataset SOURCES dataset_file.cc DEPS morphd::proto)
