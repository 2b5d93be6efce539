# The policy server: sessions, scheduler (continuous batching, deadlines), transport, metrics.
# May use models/, proto/, Asio and spdlog.
