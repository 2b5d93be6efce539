#include "sim/farm/cli.h"

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "sim/farm/farm_cli.h"
#include "sim/farm/loadgen.h"

namespace morphd::farm {
namespace {

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(std::stoi(item));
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
  if (cli::WantsHelp(argv)) {
    std::printf(
        "usage: morphd loadgen --tcp_port P [--host 127.0.0.1] [--credential C] [--robots N]\n"
        "       [--seconds S] [--rate_hz 50] [--usable_ms 10] [--deadline_ms D] [--seed K]\n"
        "       [--sweep 10,20,40,...] [--p99_ms 10] [--max_miss 0.001] [--patience 2]\n"
        "       [--json out.json]\n"
        "  N virtual robots (no physics) with Go1 / Stoch 4 / Stoch 5 profiles open sessions on a\n"
        "  running `morphd serve` and send synthetic observations open loop on a fixed schedule\n"
        "  with a random phase each; latency is measured from the intended send time (no\n"
        "  coordinated omission). --sweep runs each robot count in turn, prints the latency-vs-\n"
        "  robots curve and the knee (largest count with p99 <= --p99_ms and misses < --max_miss);\n"
        "  it stops after --patience failing counts in a row (a loaded machine fails some by noise).\n");
    return 0;
  }
  LoadgenConfig c;
  CapacityCriteria crit;
  std::string sweep, json;
  int patience = 2;
  try {
    for (size_t i = 0; i < argv.size(); ++i) {
      const std::string& a = argv[i];
      if (i + 1 >= argv.size()) {
        std::fprintf(stderr, "morphd loadgen: %s needs a value (or is unknown)\n", a.c_str());
        return 2;
      }
      const std::string v = argv[++i];
      if (a == "--host") c.host = v;
      else if (a == "--tcp_port") c.tcp_port = static_cast<uint16_t>(std::stoi(v));
      else if (a == "--credential") c.credential = v;
      else if (a == "--robots") c.robots = std::stoi(v);
      else if (a == "--seconds") c.seconds = std::stod(v);
      else if (a == "--rate_hz") c.rate_hz = std::stod(v);
      else if (a == "--usable_ms") c.usable_ms = std::stod(v);
      else if (a == "--deadline_ms") c.requested_deadline_ms = std::stod(v);
      else if (a == "--seed") c.seed = std::stoull(v);
      else if (a == "--sweep") sweep = v;
      else if (a == "--p99_ms") crit.p99_ms = std::stod(v);
      else if (a == "--max_miss") crit.max_miss_fraction = std::stod(v);
      else if (a == "--json") json = v;
      else if (a == "--patience") patience = std::stoi(v);
      else {
        std::fprintf(stderr, "morphd loadgen: unknown flag %s (see --help)\n", a.c_str());
        return 2;
      }
    }
  } catch (const std::exception&) {
    std::fprintf(stderr, "morphd loadgen: a flag value does not parse (see --help)\n");
    return 2;
  }
  if (patience < 1) {
    std::fprintf(stderr, "morphd loadgen: --patience must be >= 1\n");
    return 2;
  }
  if (c.robots < 1 || c.rate_hz <= 0 || c.seconds <= 0) {
    std::fprintf(stderr, "morphd loadgen: --robots, --rate_hz and --seconds must be positive\n");
    return 2;
  }
  const std::vector<int> counts = sweep.empty() ? std::vector<int>{c.robots} : ParseList(sweep);
  std::printf("%7s %9s %9s %9s %9s %8s %9s %7s %7s\n", "robots", "p50_ms", "p90_ms", "p99_ms",
              "p99.9_ms", "miss_%", "degr_%", "batch", "steps");
  const auto points = Sweep(c, counts, crit, sweep.empty() ? 1 : patience, PrintRow, nullptr);
  const int knee = Knee(points, crit);
  const int knee_strict = Knee(points, crit, /*strict=*/true);
  if (!sweep.empty())
    std::printf("knee: %d robots (p99 <= %.1f ms, misses < %.2f %%); strict (every smaller count "
                "passed too): %d\n", knee, crit.p99_ms, 100 * crit.max_miss_fraction, knee_strict);
  if (!json.empty()) {
    std::ofstream f(json);
    f << "{\"knee_robots\": " << knee << ", \"knee_robots_strict\": " << knee_strict
      << ", \"p99_ms\": " << crit.p99_ms << ", \"max_miss_fraction\": " << crit.max_miss_fraction
      << ", \"usable_ms\": " << c.usable_ms << ", \"seconds_per_point\": " << c.seconds
      << ", \"points\": [";
    for (size_t i = 0; i < points.size(); ++i) f << (i ? ", " : "") << PointJson(points[i]);
    f << "]}\n";
  }
  for (const auto& p : points)
    if (!p.error.empty()) return 1;
  return 0;
}

}  // namespace

std::vector<cli::Verb> FarmVerbs() {
  return {{"loadgen", "open-loop load of N virtual robots against a server; --sweep finds the knee",
           RunLoadgen},
          {"farm", "simulated robots through the real daemon against a server (latency, faults)",
           RunFarmVerb}};
}

}  // namespace morphd::farm
