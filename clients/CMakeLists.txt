# Robot-side client library and daemons. Every target here is THIN: it may use proto/, Asio and
# spdlog, and the build fails if it would link Simbody or the trainer (cmake/MorphdHelpers.cmake).

# Self-check of the rule above (tests/CMakeLists.txt configures with this on and expects failure).
if(MORPHD_THIN_PROBE)
  morphd_library(thin_probe THIN SOURCES ${PROJECT_SOURCE_DIR}/proto/robot.cc
    DEPS morphd::proto morphd::simbody)
endif()

# Wire formats of the robots' low-level links (pure codecs, no I/O).
morphd_library(robot_wire THIN
  SOURCES go1_wire.cc
  DEPS morphd::proto)

# Joint-target safety and the server watchdog.
morphd_library(safety THIN
  SOURCES safety.cc
  DEPS morphd::proto)

# Robot backends (Go1 and Stoch 5 low-level UDP links), the client session with the policy
# server, the 50 Hz daemon loop.
morphd_library(robot_client THIN
  SOURCES stoch5_wire.cc udp_socket.cc udp_link.cc discovery.cc session.cc robot_daemon.cc probe.cc
  DEPS morphd::robot_wire morphd::safety morphd::leg_kinematics morphd::proto morphd::tls
       Threads::Threads)

# The daemon: `morphd-robot --config deploy/go1.txtpb`.
morphd_executable(morphd-robot THIN
  SOURCES morphd_robot_main.cc
  DEPS morphd::robot_client)
