#include "app/loadgen_cli.h"

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "loadgen/loadgen.h"
#include "proto/cli.pb.h"
#include "proto/json.h"
#include "proto/textproto.h"

namespace morphd::app {

using namespace loadgen;  // NOLINT: this file is the load generator's front end

namespace {

// "10,20,40" -> {10, 20, 40}; throws ConfigError naming the item that is not a positive count.
std::vector<int> ParseCounts(const std::string& s) {
  std::vector<int> out;
  for (const std::string& item : cli::SplitList(s)) {
    size_t used = 0;
    int n = 0;
    try {
      n = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || n < 1)
      throw ConfigError("--sweep: '" + item + "' is not a positive robot count");
    out.push_back(n);
  }
  if (out.empty()) throw ConfigError("--sweep: no robot counts in '" + s + "'");
  return out;
}

void PrintRow(const LoadgenResult& r, void*) {
  std::printf("%7d %9.2f %9.2f %9.2f %9.2f %8.3f %9.3f %7.1f %7.1f%s%s\n", r.robots, r.p_ms(0.5),
              std::min(r.p_ms(0.9), 99999.0), std::min(r.p_ms(0.99), 99999.0),
              std::min(r.p_ms(0.999), 99999.0), 100 * r.miss_fraction(),
              100 * r.degraded_fraction(), r.mean_batch_rows, r.mean_steps,
              r.error.empty() ? "" : "  error: ", r.error.c_str());
  std::fflush(stdout);
}

int RunLoadgen(const std::vector<std::string>& argv) {
  const cli::VerbUsage usage{
      "loadgen", "--tcp_port P [--host 127.0.0.1] [--robots N] [--seconds S] [--sweep 10,20,...]\n"
      "       [--p99_ms 10] [--max_miss 0.001] [--patience 2] [--json out.json] [flags]",
      "  N virtual robots (no physics) with Go1 / Stoch 4 / Stoch 5 profiles open sessions on a\n"
      "  running `morphd serve` and send synthetic observations open loop on a fixed schedule\n"
      "  with a random phase each; latency is measured from the intended send time (no\n"
      "  coordinated omission). --sweep runs each robot count in turn, prints the latency-vs-\n"
      "  robots curve and the knee (largest count with p99 <= --p99_ms and misses < --max_miss);\n"
      "  it stops after --patience failing counts in a row (a loaded machine fails some by noise).\n"};
  proto::LoadgenFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, argv, nullptr, &flags)) return *rc;
  if (flags.patience() < 1) return cli::UsageError(usage, "--patience must be >= 1");
  if (flags.robots() < 1 || !(flags.rate_hz() > 0) || !(flags.seconds() > 0))
    return cli::UsageError(usage, "--robots, --rate_hz and --seconds must be positive");
  if (flags.tcp_port() < 1 || flags.tcp_port() > 65535)
    return cli::UsageError(usage, "--tcp_port must be 1..65535");
  LoadgenConfig c;
  c.host = flags.host();
  c.tcp_port = static_cast<uint16_t>(flags.tcp_port());
  c.credential = flags.credential();
  c.robots = flags.robots();
  c.seconds = flags.seconds();
  c.rate_hz = flags.rate_hz();
  c.usable_ms = flags.usable_ms();
  c.requested_deadline_ms = flags.deadline_ms();
  c.seed = flags.seed();
  c.keep_awake = flags.keep_awake();
  CapacityCriteria crit;
  crit.p99_ms = flags.p99_ms();
  crit.max_miss_fraction = flags.max_miss();
  const std::string sweep = flags.sweep(), json = flags.json();
  const int patience = flags.patience();
  std::vector<int> counts;
  try {
    counts = sweep.empty() ? std::vector<int>{c.robots} : ParseCounts(sweep);
  } catch (const ConfigError& e) {
    return cli::UsageError(usage, e.what());
  }
  std::printf("%7s %9s %9s %9s %9s %8s %9s %7s %7s\n", "robots", "p50_ms", "p90_ms", "p99_ms",
              "p99.9_ms", "miss_%", "degr_%", "batch", "steps");
  const auto points = Sweep(c, counts, crit, sweep.empty() ? 1 : patience, PrintRow, nullptr);
  const int knee = Knee(points, crit);
  const int knee_strict = Knee(points, crit, /*strict=*/true);
  if (!sweep.empty())
    std::printf("knee: %d robots (p99 <= %.1f ms, misses < %.2f %%); strict (every smaller count "
                "passed too): %d\n", knee, crit.p99_ms, 100 * crit.max_miss_fraction, knee_strict);
  if (!json.empty()) {
    proto::LoadgenSweep out;
    out.set_knee_robots(knee);
    out.set_knee_robots_strict(knee_strict);
    out.set_p99_ms(crit.p99_ms);
    out.set_max_miss_fraction(crit.max_miss_fraction);
    out.set_usable_ms(c.usable_ms);
    out.set_seconds_per_point(c.seconds);
    for (const auto& p : points) *out.add_points() = PointMessage(p);
    std::ofstream f(json);
    if (!(f << morphd::json::Print(out) << "\n")) {
      std::fprintf(stderr, "morphd loadgen: cannot write %s\n", json.c_str());
      return 1;
    }
  }
  for (const auto& p : points)
    if (!p.error.empty()) return 1;
  return 0;
}

}  // namespace

std::vector<cli::Verb> LoadgenVerbs() {
  return {{"loadgen", "open-loop load of N virtual robots against a server; --sweep finds the knee",
           RunLoadgen}};
}

}  // namespace morphd::app
