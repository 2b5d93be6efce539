// Server metrics: counters, gauges and fixed-bucket histograms, written from any thread with
// relaxed atomics and rendered in the Prometheus text exposition format (version 0.0.4).
// Thread-safety: every method may be called from any thread; Render() reads a consistent-
// enough snapshot (each value atomically, not all together). No allocation on the hot path.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::server {

// A cumulative histogram with fixed upper bounds (Prometheus `le` buckets) plus sum and count.
class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void Observe(double v);
  // Appends "# TYPE name histogram" and its bucket, sum and count lines.
  void Render(const std::string& name, const std::string& help, std::string* out) const;
  uint64_t count() const { return count_.load(std::memory_order_relaxed); }
  // Value below which `q` of the observations lie, from bucket bounds (upper bound estimate).
  double Quantile(double q) const;

 private:
  std::vector<double> bounds_;
  std::unique_ptr<std::atomic<uint64_t>[]> buckets_;  // bounds_.size() + 1 (the +Inf bucket)
  std::atomic<uint64_t> count_{0};
  std::atomic<uint64_t> sum_micro_{0};  // sum in millionths of the unit
};

// Drop reasons of unanswered datagrams (label `reason` of morphd_dropped_packets_total).
enum class DropReason : int {
  kTooShort = 0,
  kTooLong,
  kBadMagic,
  kBadVersion,
  kBadKind,
  kUnknownSession,
  kBadMac,
  kMalformed,
  kReplay,
  kStale,
  kSendFailed,  // a reply that the socket refused (buffer full)
  kBadToken,    // unknown session whose session token is missing, forged or malformed
  kCount
};
const char* DropReasonName(DropReason r);
DropReason FromDatagramError(wire::DatagramError e);

class Metrics {
 public:
  Metrics();
  // One reply sent, by status (ActionStatus numbers).
  void CountReply(proto::ActionStatus status);
  void CountDrop(DropReason r) { drops_[static_cast<int>(r)].fetch_add(1, std::memory_order_relaxed); }
  uint64_t drops(DropReason r) const { return drops_[static_cast<int>(r)].load(std::memory_order_relaxed); }
  uint64_t replies(proto::ActionStatus s) const;
  uint64_t total_drops() const;

  std::atomic<uint64_t> requests{0};        // observations accepted and handed to the scheduler
  std::atomic<uint64_t> deadline_misses{0}; // replies sent after their deadline
  std::atomic<uint64_t> iterations{0};      // batched denoising passes
  std::atomic<uint64_t> row_steps{0};       // rows advanced, summed over passes
  std::atomic<uint64_t> model_reloads{0};
  std::atomic<uint64_t> refusals{0};        // Hellos refused
  std::atomic<uint64_t> accept_errors{0};   // accept() failures (EMFILE, ENFILE, ...)
  std::atomic<uint64_t> connections_refused{0};  // over the bound on connections before Hello
  std::atomic<int64_t> pending_connections{0};   // connections without a session yet (gauge)
  std::atomic<uint64_t> tls_failures{0};    // TLS handshakes that failed (bad or revoked certificate, ...)
  std::atomic<int64_t> sessions{0};         // open sessions (gauge)
  std::atomic<int64_t> token_sessions{0};   // of the table: sessions made from tokens (gauge, 250 ms)
  std::atomic<int64_t> in_flight{0};        // rows in the batch (gauge)
  std::atomic<int64_t> queued{0};           // requests waiting for a row (gauge)
  Histogram batch_rows;      // rows per denoising pass
  Histogram queue_seconds;   // receipt -> first denoising step
  Histogram compute_seconds; // first denoising step -> reply
  Histogram total_seconds;   // receipt -> reply
  Histogram steps_used;      // denoising steps per answered request

  std::string Render() const;

 private:
  static constexpr int kStatuses = 9;
  std::array<std::atomic<uint64_t>, kStatuses> replies_{};
  std::array<std::atomic<uint64_t>, static_cast<int>(DropReason::kCount)> drops_{};
};

}  // namespace morphd::server
