#include "app/report.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "app/eval_cli.h"
#include "app/report_figures.h"
#include "app/server_bench.h"
#include "models/policy.h"
#include "proto/cli.pb.h"
#include "proto/farm.pb.h"
#include "proto/json.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "proto/version.h"
#include "sim/eval/plot.h"
#include "sim/eval/runner.h"
#include "sim/eval/table.h"
#include "sim/farm/farm.h"
#include "sim/world/world.h"

#include "app/report_internal.h"

namespace morphd::app {

namespace pb = google::protobuf;
namespace fs = std::filesystem;
using namespace report_detail;

namespace {

// ------------------------------------------------------------------------------ models

// A model flag: as given, else the shipped file. Relative defaults are looked for from the
// working directory, then from the binary's source tree (build/bin -> models/policies).
std::string ResolveModel(const std::string& flag, const std::string& file) {
  if (!flag.empty()) return flag;
  const std::string rel = "models/policies/" + file;
  std::error_code ec;
  if (fs::exists(rel, ec)) return rel;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path p = exe.parent_path() / "../.." / rel;
    if (fs::exists(p, ec)) return fs::weakly_canonical(p, ec).string();
  }
  return rel;
}

Models LoadModels(const proto::ReportFlags& f) {
  Models m;
  m.ddpm = ResolveModel(f.model(), "default.model");
  m.bc = ResolveModel(f.bc_model(), "bc_baseline.model");
  m.zero_shot = ResolveModel(f.zero_shot_model(), "zero_shot_no_stoch4_trot.model");
  auto load = [](const std::string& path, const char* flag) {
    std::error_code ec;
    if (!fs::exists(path, ec))
      throw ConfigError(fmt::format("--{}: no model file {}", flag, path));
    return models::Policy::LoadFile(path);
  };
  const auto ddpm = load(m.ddpm, "model");
  if (!ddpm->is_diffusion()) throw ConfigError("--model " + m.ddpm + " is not a diffusion policy");
  m.ddpm_id = ddpm->identity();
  m.bc_id = load(m.bc, "bc_model")->identity();
  std::error_code ec;
  if (fs::exists(m.zero_shot, ec)) {
    const auto zs = load(m.zero_shot, "zero_shot_model");
    m.zero_shot_id = zs->identity();
    m.zero_shot_note = zs->meta().provenance().note();
    m.have_zero_shot = true;
  } else if (!f.zero_shot_model().empty()) {
    throw ConfigError("--zero_shot_model: no model file " + m.zero_shot);
  }
  return m;
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d %H:%M UTC", std::gmtime(&t));
  return buf;
}

using SectionFn = void (*)(Ctx&);
const std::vector<std::pair<std::string, SectionFn>>& SectionTable() {
  static const std::vector<std::pair<std::string, SectionFn>> t = {
      {"tracking", SectionTracking},         {"gaits", SectionGaits},
      {"transitions", SectionTransitions},   {"zero_shot", SectionZeroShot},
      {"interpolation", SectionInterpolation}, {"sampling", SectionSampling},
      {"robustness", SectionRobustness}};
  return t;
}

int RunReport(const std::vector<std::string>& args) {
  proto::ReportFlags flags;
  const cli::VerbUsage usage{
      "report", "[--out DIR] [--quick] [--sections a,b] [--model F] [--bc_model F] [--zero_shot_model F]",
      "  Runs the paper's experiments on the given (default: shipped) models and writes DIR/report.md\n"
      "  with SVG figures and the JSON of every table: velocity tracking (Fig. 3), all gaits,\n"
      "  gait transitions (Fig. 4), zero-shot, velocity interpolation, sampling cost against\n"
      "  quality, robustness (pushes, friction, mass; the farm under loss, delay, a restart).\n"
      "  --quick is a short test of the command (1 seed, 5 s, Go1), not the figures; the full\n"
      "  report's time is in its report.md (docs/report/report.md).\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, nullptr, &flags)) return *rc;
  Ctx c;
  c.flags = flags;
  c.quick = flags.quick();
  c.seeds = flags.seeds() > 0 ? flags.seeds() : c.quick ? 1 : 3;
  c.duration = flags.duration() > 0 ? flags.duration() : c.quick ? 5 : 12;
  c.plot_s = c.quick ? 5 : 8;
  if (c.quick) c.robots = {"go1"};  // the CI test: one robot where a section runs all three
  c.workers = flags.workers() > 0 ? flags.workers()
                                  : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (c.seeds > 50) return cli::UsageError(usage, "--seeds must be in 1..50");
  if (c.duration < 4 || c.duration > 120) return cli::UsageError(usage, "--duration must be in [4, 120] s");
  if (c.workers > 64) return cli::UsageError(usage, "--workers must be in 0..64");
  std::vector<std::pair<std::string, SectionFn>> todo;
  if (flags.sections().empty()) {
    todo = SectionTable();
  } else {
    for (const auto& name : cli::SplitList(flags.sections())) {
      auto it = std::find_if(SectionTable().begin(), SectionTable().end(),
                             [&](const auto& s) { return s.first == name; });
      if (it == SectionTable().end()) {
        std::string known;
        for (const auto& s : SectionTable()) known += (known.empty() ? "" : ", ") + s.first;
        return cli::UsageError(usage, "--sections: unknown section '" + name + "' (known: " + known + ")");
      }
      todo.push_back(*it);
    }
  }
  try {
    c.models = LoadModels(flags);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd report: %s\n", e.what());
    return 2;
  }
  proto::LogConfig quiet;
  quiet.set_level("warn");
  log::Setup(quiet);
  c.out = flags.out();
  std::error_code ec;
  fs::create_directories(c.out, ec);
  if (ec) {
    std::fprintf(stderr, "morphd report: cannot create %s: %s\n", c.out.c_str(), ec.message().c_str());
    return 1;
  }
  const std::string load0 = LoadAverage();
  const std::string started = UtcNow();
  Say(c, "writing {} ({} sections, {} seeds x {:.0f} s per cell{}, {} threads)", (c.out / "report.md").string(),
      todo.size(), c.seeds, c.duration, c.quick ? ", QUICK" : "", c.workers);
  std::vector<std::pair<std::string, double>> timings;
  try {
    for (const auto& [name, fn] : todo) {
      const double t = Since(c);
      Say(c, "section {}", name);
      fn(c);
      c.md += "\n";
      timings.emplace_back(name, Since(c) - t);
      // Written after every section, so that a long run shows what it has.
      WriteText(c.out / "report.md", c.md);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd report: %s\n", e.what());
    return 1;
  }
  const double total = Since(c);
  std::string head = "# MorphDLoco on morphd: the paper's experiments\n\n";
  if (c.quick)
    head += "> **QUICK run** (`--quick`: " + std::to_string(c.seeds) +
            " seed(s), short episodes, fewer cells): a test of the command, not the paper's "
            "figures.\n\n";
  std::string sections;
  for (const auto& [name, s] : timings) sections += fmt::format("{}{} {:.0f} s", sections.empty() ? "" : ", ", name, s);
  head += fmt::format(
      "Made by `{}` on {} (source revision {}), in **{:.0f} s wall** ({}) on {} cores with {} episode "
      "threads; load average (1, 5, 15 min) {} at the start, {} at the end (other jobs shared the "
      "machine; the simulation runs lockstep, so load changes the wall time, not the figures, "
      "except the measured times per action of section 6).\n\n",
      CommandLine("report", flags), started, kSourceRevision, total, sections,
      std::thread::hardware_concurrency(), c.workers, load0, LoadAverage());
  head += fmt::format(
      "| model | file | identity |\n|---|---|---|\n| DDPM policy | `{}` | {} |\n| BC baseline | `{}` | {} |\n"
      "| zero-shot (no Stoch 4 trot) | `{}` | {} |\n\n",
      c.models.ddpm, c.models.ddpm_id, c.models.bc, c.models.bc_id, c.models.zero_shot,
      c.models.have_zero_shot ? c.models.zero_shot_id : "**missing**");
  head += fmt::format(
      "Tables: {} seeds per cell from seed {} (domain randomisation: ground and joint friction, "
      "restitution, added trunk mass, centre-of-mass offset; sim/world/params.h), {:.0f} s per "
      "episode. Figures: single episodes, named by the command under each. Everything is "
      "simulated (Simbody, sim/world); no real robot is involved. The policies see only what a "
      "robot's client sends the server (4-step history, profile, commands).\n\n",
      c.seeds, flags.seed(), c.duration);
  WriteText(c.out / "report.md", head + c.md);
  Say(c, "wrote {} and {} more files in {:.0f} s", (c.out / "report.md").string(), c.files, total);
  return 0;
}

}  // namespace

const std::vector<std::string>& ReportSections() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& s : SectionTable()) n.push_back(s.first);
    return n;
  }();
  return names;
}


std::string CommandLine(const std::string& verb, const pb::Message& m) {
  std::string out = "morphd " + verb;
  AppendFlags(m, "", &out);
  return out;
}

std::vector<cli::Verb> ReportVerbs() {
  return {{"report", "run the paper's experiments, write a Markdown report with figures", RunReport}};
}

}  // namespace morphd::app
