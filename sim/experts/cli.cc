#include "sim/experts/cli.h"

#include <unistd.h>

#include <cstdio>

#include "proto/dataset_file.h"
#include "proto/expert.pb.h"
#include "proto/json.h"
#include "proto/results.pb.h"
#include "proto/textproto.h"
#include "sim/experts/collector.h"

namespace morphd::experts {
namespace {

std::string Clock(double s) {
  const int t = static_cast<int>(s + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%d:%02d:%02d", t / 3600, (t / 60) % 60, t % 60);
  return buf;
}

void Bar(uint64_t done, uint64_t wanted, double elapsed) {
  const double frac = wanted ? static_cast<double>(done) / wanted : 1.0;
  const int width = 30, fill = static_cast<int>(frac * width);
  const double rate = elapsed > 0 ? done / elapsed : 0;
  const double eta = rate > 0 ? (wanted - done) / rate : 0;
  std::fprintf(stderr, "\r[%.*s%*s] %3.0f%% %llu/%llu samples  %.0f samples/s  ETA %s ", fill,
               "##############################", width - fill, "", 100 * frac,
               static_cast<unsigned long long>(done), static_cast<unsigned long long>(wanted),
               rate, rate > 0 ? Clock(eta).c_str() : "?");
  if (done >= wanted) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

int RunCollect(const std::vector<std::string>& args) {
  proto::CollectConfig config;
  const cli::VerbUsage usage{"collect", "[--config file.txtpb] [flags]",
                             "  Runs expert episodes in parallel and writes (or resumes) a dataset "
                             "file\n  (proto/dataset_file.h).\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &config)) return *rc;
  try {
    const bool bar = config.progress() && isatty(fileno(stderr));
    uint64_t last_print = 0;
    const CollectStats s = Collect(config, [&](uint64_t done, uint64_t wanted, double t) {
      if (bar) {
        Bar(done, wanted, t);
      } else if (config.progress() && (done - last_print >= 20000 || done == wanted)) {
        last_print = done;
        std::fprintf(stderr, "collect: %llu/%llu samples, %.0f samples/s\n",
                     static_cast<unsigned long long>(done), static_cast<unsigned long long>(wanted),
                     t > 0 ? done / t : 0.0);
      }
    });
    proto::CollectSummary out;
    out.set_out(config.out());
    out.set_samples(static_cast<double>(s.samples));
    out.set_existing(static_cast<double>(s.existing));
    out.set_episodes(static_cast<double>(s.episodes));
    out.set_falls(static_cast<double>(s.falls));
    out.set_wall_s(json::Fixed(s.wall_s, 1));
    out.set_samples_per_s(json::Fixed(s.samples_per_s, 1));
    for (const auto& [k, v] : s.per_cell) (*out.mutable_cells())[k] = static_cast<double>(v);
    std::printf("%s\n", json::Print(out).c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd collect: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

std::vector<cli::Verb> ExpertVerbs() {
  return {{"collect", "collect an expert dataset in parallel workers (morphd collect --help)", RunCollect}};
}

}  // namespace morphd::experts
