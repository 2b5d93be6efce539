# The policy server: sessions, scheduler (continuous batching, deadlines), transport, metrics.
# May use models/, proto/, Asio and spdlog.
morphd_library(server
  SOURCES metrics.cc session.cc session_token.cc scheduler.cc scheduler_rule.cc data_plane.cc control.cc server.cc cli.cc
  DEPS morphd::models morphd::proto morphd::tls morphd::asio spdlog::spdlog PkgConfig::sodium
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::server)

# `morphd-server`: the production server alone (`morphd serve` without the simulator, the
# experts or the trainer linked in). THIN: the configure step fails if it would link Simbody or
# the trainer. deploy/morphd-server.service runs it.
morphd_executable(morphd-server THIN
  SOURCES morphd_server_main.cc
  DEPS morphd::server
)
