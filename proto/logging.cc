#include "proto/logging.h"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/dist_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <mutex>

#include "proto/textproto.h"

namespace morphd::log {
namespace {

constexpr const char* kPattern = "%Y-%m-%dT%H:%M:%S.%e %^%-5l%$ [%n] %v";

struct Registry {
  std::mutex mu;
  std::shared_ptr<spdlog::sinks::dist_sink_mt> dist = [] {
    auto d = std::make_shared<spdlog::sinks::dist_sink_mt>();
    auto err = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    err->set_pattern(kPattern);
    d->add_sink(err);
    return d;
  }();
  spdlog::sink_ptr file;
  spdlog::level::level_enum level = spdlog::level::info;
};

Registry& R() {
  static Registry* r = new Registry();  // never destroyed: loggers may log during exit
  return *r;
}

}  // namespace

void Setup(const proto::LogConfig& config) {
  const auto level = spdlog::level::from_str(config.level());
  if (level == spdlog::level::off && config.level() != "off")
    throw ConfigError("unknown log level '" + config.level() +
                      "' (trace, debug, info, warn, error, critical, off)");
  Registry& r = R();
  std::lock_guard<std::mutex> lock(r.mu);
  r.level = level;
  if (r.file) {
    r.dist->remove_sink(r.file);
    r.file.reset();
  }
  if (!config.file().empty()) {
    try {
      r.file = std::make_shared<spdlog::sinks::basic_file_sink_mt>(config.file());
    } catch (const spdlog::spdlog_ex& e) {
      throw ConfigError("cannot open log file '" + config.file() + "': " + e.what());
    }
    r.file->set_pattern(kPattern);
    r.dist->add_sink(r.file);
  }
  spdlog::apply_all([&](const std::shared_ptr<spdlog::logger>& l) { l->set_level(level); });
}

std::shared_ptr<spdlog::logger> Get(const std::string& component) {
  Registry& r = R();
  std::lock_guard<std::mutex> lock(r.mu);
  if (auto l = spdlog::get(component)) return l;
  auto l = std::make_shared<spdlog::logger>(component, r.dist);
  l->set_level(r.level);
  l->flush_on(spdlog::level::warn);
  spdlog::register_logger(l);
  return l;
}

void AddSink(const spdlog::sink_ptr& sink) { R().dist->add_sink(sink); }
void RemoveSink(const spdlog::sink_ptr& sink) { R().dist->remove_sink(sink); }

std::string SessionTag(uint64_t session_id) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "s=%08llx", static_cast<unsigned long long>(session_id));
  return buf;
}

}  // namespace morphd::log
