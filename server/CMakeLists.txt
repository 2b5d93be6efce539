# The policy server: sessions, scheduler (continuous batching, deadlines), transport, metrics.
# May use models/, proto/, Asio and spdlog.
morphd_library(server
  SOURCES metrics.cc session.cc scheduler.cc data_plane.cc control.cc server.cc cli.cc
  DEPS morphd::models morphd::proto morphd::tls morphd::asio spdlog::spdlog PkgConfig::sodium
)
set_property(GLOBAL APPEND PROPERTY MORPHD_CLI_LIBS morphd::server)
