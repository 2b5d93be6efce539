// Logging on spdlog. Every component gets a named logger ("server", "scheduler", "client",
// "sim", ...); all of them write through one shared sink list, so a test can capture every
// line (tests/support/log_capture.h). Lines read:
//   2026-12-13T08:49:58.123 info  [server] s=3f2a91c0 session opened (go1, 192.0.2.1:5000)
// Session-scoped lines carry "s=<id>" via SessionTag(). Thread-safe: loggers and sinks are the
// _mt variants; Setup() and AddSink() may be called from any thread.
#pragma once

#include <spdlog/logger.h>
#include <spdlog/sinks/sink.h>

#include <cstdint>
#include <memory>
#include <string>

#include "proto/config.pb.h"

namespace morphd::log {

// Applies a LogConfig (level, optional file). Throws ConfigError on a bad level name or an
// unwritable file. May be called again to change the level.
void Setup(const proto::LogConfig& config);

// The logger for a component, created on first use. Never null.
std::shared_ptr<spdlog::logger> Get(const std::string& component);

// Adds or removes a sink that receives every line of every logger (tests use this).
void AddSink(const spdlog::sink_ptr& sink);
void RemoveSink(const spdlog::sink_ptr& sink);

// "s=0000002a", the tag that session-scoped lines start with.
std::string SessionTag(uint64_t session_id);

}  // namespace morphd::log
