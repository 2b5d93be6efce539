#include "server/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

namespace morphd::server {
namespace {

std::vector<double> LatencyBounds() {
  // seconds, 50 us .. 100 ms, roughly log spaced
  return {50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3, 7e-3, 8e-3,
          9e-3,  10e-3,  12e-3,  15e-3,  20e-3, 30e-3, 50e-3, 100e-3};
}

void Line(std::string* out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void Line(std::string* out, const char* fmt, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  const int n = std::vsnprintf(buf, sizeof(buf), fmt, ap);
  va_end(ap);
  if (n > 0) out->append(buf, std::min<size_t>(n, sizeof(buf) - 1));
  out->push_back('\n');
}

}  // namespace

Histogram::Histogram(std::vector<double> upper_bounds)
    : bounds_(std::move(upper_bounds)),
      buckets_(new std::atomic<uint64_t>[bounds_.size() + 1]) {
  for (size_t i = 0; i <= bounds_.size(); ++i) buckets_[i].store(0);
}

void Histogram::Observe(double v) {
  size_t i = 0;
  while (i < bounds_.size() && v > bounds_[i]) ++i;
  buckets_[i].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  if (std::isfinite(v) && v > 0)
    sum_micro_.fetch_add(static_cast<uint64_t>(v * 1e6), std::memory_order_relaxed);
}

double Histogram::Quantile(double q) const {
  const uint64_t n = count();
  if (n == 0) return 0;
  const double target = q * static_cast<double>(n);
  uint64_t cum = 0;
  for (size_t i = 0; i < bounds_.size(); ++i) {
    cum += buckets_[i].load(std::memory_order_relaxed);
    if (static_cast<double>(cum) >= target) return bounds_[i];
  }
  return INFINITY;
}

void Histogram::Render(const std::string& name, const std::string& help, std::string* out) const {
  Line(out, "# HELP %s %s", name.c_str(), help.c_str());
  Line(out, "# TYPE %s histogram", name.c_str());
  uint64_t cum = 0;
  for (size_t i = 0; i < bounds_.size(); ++i) {
    cum += buckets_[i].load(std::memory_order_relaxed);
    Line(out, "%s_bucket{le=\"%g\"} %llu", name.c_str(), bounds_[i],
         static_cast<unsigned long long>(cum));
  }
  cum += buckets_[bounds_.size()].load(std::memory_order_relaxed);
  Line(out, "%s_bucket{le=\"+Inf\"} %llu", name.c_str(), static_cast<unsigned long long>(cum));
  Line(out, "%s_sum %.6f", name.c_str(),
       static_cast<double>(sum_micro_.load(std::memory_order_relaxed)) * 1e-6);
  Line(out, "%s_count %llu", name.c_str(), static_cast<unsigned long long>(cum));
}

const char* DropReasonName(DropReason r) {
  switch (r) {
    case DropReason::kTooShort: return "too_short";
    case DropReason::kTooLong: return "too_long";
    case DropReason::kBadMagic: return "bad_magic";
    case DropReason::kBadVersion: return "bad_version";
    case DropReason::kBadKind: return "bad_kind";
    case DropReason::kUnknownSession: return "unknown_session";
    case DropReason::kBadMac: return "bad_mac";
    case DropReason::kMalformed: return "malformed";
    case DropReason::kReplay: return "replay";
    case DropReason::kStale: return "stale";
    case DropReason::kSendFailed: return "send_failed";
    case DropReason::kBadToken: return "bad_token";
    case DropReason::kCount: break;
  }
  return "unknown";
}

DropReason FromDatagramError(wire::DatagramError e) {
  switch (e) {
    case wire::DatagramError::kTooShort: return DropReason::kTooShort;
    case wire::DatagramError::kTooLong: return DropReason::kTooLong;
    case wire::DatagramError::kBadMagic: return DropReason::kBadMagic;
    case wire::DatagramError::kBadVersion: return DropReason::kBadVersion;
    case wire::DatagramError::kBadKind: return DropReason::kBadKind;
    case wire::DatagramError::kBadMac: return DropReason::kBadMac;
    case wire::DatagramError::kNone: break;
  }
  return DropReason::kMalformed;
}

Metrics::Metrics()
    : batch_rows({1, 2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128, 256}),
      queue_seconds(LatencyBounds()),
      compute_seconds(LatencyBounds()),
      total_seconds(LatencyBounds()),
      steps_used({1, 2, 3, 5, 10, 20, 30, 40, 50, 59, 60, 100, 1000}) {}

void Metrics::CountReply(proto::ActionStatus status) {
  const int s = static_cast<int>(status);
  if (s >= 0 && s < kStatuses) replies_[s].fetch_add(1, std::memory_order_relaxed);
}

uint64_t Metrics::replies(proto::ActionStatus status) const {
  const int s = static_cast<int>(status);
  return (s >= 0 && s < kStatuses) ? replies_[s].load(std::memory_order_relaxed) : 0;
}

uint64_t Metrics::total_drops() const {
  uint64_t n = 0;
  for (const auto& d : drops_) n += d.load(std::memory_order_relaxed);
  return n;
}

std::string Metrics::Render() const {
  std::string out;
  out.reserve(8192);
  auto counter = [&](const char* name, const char* help, uint64_t v) {
    Line(&out, "# HELP %s %s", name, help);
    Line(&out, "# TYPE %s counter", name);
    Line(&out, "%s %llu", name, static_cast<unsigned long long>(v));
  };
  auto gauge = [&](const char* name, const char* help, int64_t v) {
    Line(&out, "# HELP %s %s", name, help);
    Line(&out, "# TYPE %s gauge", name);
    Line(&out, "%s %lld", name, static_cast<long long>(v));
  };
  counter("morphd_requests_total", "Observations accepted and handed to the scheduler.",
          requests.load());
  Line(&out, "# HELP morphd_replies_total Replies sent, by action status.");
  Line(&out, "# TYPE morphd_replies_total counter");
  for (int s = 1; s < kStatuses; ++s) {
    std::string name = proto::ActionStatus_Name(static_cast<proto::ActionStatus>(s));
    Line(&out, "morphd_replies_total{status=\"%s\"} %llu", name.c_str(),
         static_cast<unsigned long long>(replies_[s].load()));
  }
  counter("morphd_degraded_total", "Replies finished with fewer DDIM steps to meet the deadline.",
          replies_[proto::ACTION_DEGRADED].load());
  counter("morphd_shed_total", "Requests refused under overload (SHED or DEADLINE_EXCEEDED).",
          replies_[proto::ACTION_SHED].load() + replies_[proto::ACTION_DEADLINE_EXCEEDED].load());
  counter("morphd_deadline_misses_total", "Replies sent after their deadline.",
          deadline_misses.load());
  Line(&out, "# HELP morphd_dropped_packets_total Datagrams dropped unanswered, by reason.");
  Line(&out, "# TYPE morphd_dropped_packets_total counter");
  for (int r = 0; r < static_cast<int>(DropReason::kCount); ++r)
    Line(&out, "morphd_dropped_packets_total{reason=\"%s\"} %llu",
         DropReasonName(static_cast<DropReason>(r)),
         static_cast<unsigned long long>(drops_[r].load()));
  counter("morphd_iterations_total", "Batched denoising passes.", iterations.load());
  counter("morphd_row_steps_total", "Rows advanced by one denoising step, summed.", row_steps.load());
  counter("morphd_model_reloads_total", "Hot model reloads.", model_reloads.load());
  counter("morphd_refusals_total", "Hellos refused.", refusals.load());
  counter("morphd_accept_errors_total", "Control-plane accept() failures (descriptors, memory).",
          accept_errors.load());
  counter("morphd_connections_refused_total",
          "Connections refused at once: too many awaiting a Hello (per address or in total).",
          connections_refused.load());
  counter("morphd_tls_failures_total",
          "TLS handshakes that failed (unknown, expired or revoked certificate, not TLS, ...).",
          tls_failures.load());
  gauge("morphd_pending_connections", "Control connections that have not opened a session yet.",
        pending_connections.load());
  gauge("morphd_sessions", "Open sessions.", sessions.load());
  gauge("morphd_token_sessions",
        "Sessions served from a session token another replica issued (no control connection).",
        token_sessions.load());
  gauge("morphd_in_flight_rows", "Rows in the batch now.", in_flight.load());
  gauge("morphd_queued_requests", "Requests waiting for a row.", queued.load());
  batch_rows.Render("morphd_batch_rows", "Rows per batched denoising pass.", &out);
  queue_seconds.Render("morphd_queue_seconds", "Receipt to first denoising step.", &out);
  compute_seconds.Render("morphd_compute_seconds", "First denoising step to reply.", &out);
  total_seconds.Render("morphd_request_seconds", "Receipt to reply.", &out);
  steps_used.Render("morphd_steps_used", "Denoising steps per answered request.", &out);
  return out;
}

}  // namespace morphd::server
