#include "app/report.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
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
#include "app/html.h"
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

// index.html beside report.md: the same text as a static page (app/html.h) a browser opens.
void WriteIndexHtml(Ctx& c) {
  std::ifstream in(c.out / "report.md");
  std::stringstream md;
  md << in.rdbuf();
  WriteText(c.out / "index.html",
            html::Page("MorphDLoco on morphd: the paper's experiments",
                       html::FromMarkdown(md.str()) +
                           "<hr>\n<p>This page is <a href=\"report.md\">report.md</a> as HTML "
                           "(written with it by <code>morphd report</code>; the figures and the "
                           "JSON of every table lie beside it).</p>\n"));
  ++c.files;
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
      "  DIR/index.html is the same report as a static page for a browser. --sections a,b into a\n"
      "  DIR that has a report.md replaces only those sections in it (the others are kept).\n"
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
  // --sections with a report.md already in DIR: only those sections are replaced in it, the
  // others and the head (the run that made them) are kept, and a note under the title says
  // what was rerun, when and how. Without one, report.md holds just the sections run.
  const fs::path md_path = c.out / "report.md";
  ReportParts parts;
  parts.sections.assign(SectionTable().size(), "");
  bool merge = false;
  if (!flags.sections().empty() && fs::exists(md_path, ec)) {
    std::ifstream in(md_path);
    std::stringstream text;
    text << in.rdbuf();
    parts = SplitReport(text.str());
    if (!parts.ok) {
      std::fprintf(stderr,
                   "morphd report: %s is not a morphd report (no '# MorphDLoco on morphd' title); "
                   "--sections updates a report in place: move that file or choose another --out\n",
                   md_path.c_str());
      return 2;
    }
    const bool was_quick = parts.head.find("**QUICK run**") != std::string::npos;
    if (was_quick != c.quick) {
      std::fprintf(stderr,
                   "morphd report: %s is a %s report; rerunning sections %s would mix quick and "
                   "full sections: %s, or choose another --out\n",
                   md_path.c_str(), was_quick ? "--quick" : "full",
                   c.quick ? "with --quick" : "without --quick",
                   was_quick ? "add --quick" : "drop --quick");
      return 2;
    }
    merge = true;
  }
  const std::string load0 = LoadAverage();
  const std::string started = UtcNow();
  Say(c, "{} {} ({} sections, {} seeds x {:.0f} s per cell{}, {} threads)",
      merge ? "updating" : "writing", md_path.string(), todo.size(), c.seeds, c.duration,
      c.quick ? ", QUICK" : "", c.workers);
  std::vector<std::pair<std::string, double>> timings;
  try {
    for (const auto& [name, fn] : todo) {
      const double t = Since(c);
      Say(c, "section {}", name);
      const size_t from = c.md.size();
      fn(c);
      c.md += "\n";
      timings.emplace_back(name, Since(c) - t);
      const size_t index = std::find_if(SectionTable().begin(), SectionTable().end(),
                                        [&](const auto& s) { return s.first == name; }) -
                           SectionTable().begin();
      parts.sections[index] = c.md.substr(from);
      // Written after every section, so that a long run shows what it has.
      WriteText(md_path, merge ? JoinReport(parts) : c.md);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd report: %s\n", e.what());
    return 1;
  }
  const double total = Since(c);
  std::string sections;
  for (const auto& [name, s] : timings) sections += fmt::format("{}{} {:.0f} s", sections.empty() ? "" : ", ", name, s);
  if (merge) {
    // The note goes under the title line, newest first.
    const std::string note = fmt::format(
        "> **Updated**: section(s) {} rerun by `{}` on {} (source revision {}; {:.0f} s wall: {}; "
        "{} seeds x {:.0f} s per cell; models {}, {}, {}; load average {} at the start, {} at the "
        "end); the other sections are from the run described below.\n\n",
        flags.sections(), CommandLine("report", flags), started, kSourceRevision, total, sections,
        c.seeds, c.duration, c.models.ddpm_id, c.models.bc_id,
        c.models.have_zero_shot ? c.models.zero_shot_id : "no zero-shot model", load0, LoadAverage());
    size_t at = parts.head.find('\n');
    at = at == std::string::npos ? parts.head.size() : at + 1;
    if (at < parts.head.size() && parts.head[at] == '\n') ++at;
    parts.head.insert(at, note);
    WriteText(md_path, JoinReport(parts));
    WriteIndexHtml(c);
    Say(c, "updated {} ({}) and wrote {} more files in {:.0f} s", md_path.string(), flags.sections(),
        c.files, total);
    return 0;
  }
  std::string head = "# MorphDLoco on morphd: the paper's experiments\n\n";
  if (c.quick)
    head += "> **QUICK run** (`--quick`: " + std::to_string(c.seeds) +
            " seed(s), short episodes, fewer cells): a test of the command, not the paper's "
            "figures.\n\n";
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
  WriteText(md_path, head + c.md);
  WriteIndexHtml(c);
  Say(c, "wrote {} and {} more files in {:.0f} s", (c.out / "report.md").string(), c.files, total);
  return 0;
}

}  // namespace

ReportParts SplitReport(const std::string& md) {
  ReportParts p;
  p.sections.assign(SectionTable().size(), "");
  std::string* into = &p.head;
  bool fence = false;
  for (size_t pos = 0; pos < md.size();) {
    size_t end = md.find('\n', pos);
    end = end == std::string::npos ? md.size() : end + 1;
    const std::string line = md.substr(pos, end - pos);
    pos = end;
    if (line.rfind("```", 0) == 0) {
      fence = !fence;
    } else if (!fence && line.rfind("## ", 0) == 0) {
      size_t k = 3;
      size_t n = 0;
      while (k < line.size() && k < 6 && std::isdigit(static_cast<unsigned char>(line[k])))
        n = n * 10 + (line[k++] - '0');
      if (k > 3 && k < line.size() && line[k] == '.' && n >= 1 && n <= p.sections.size())
        into = &p.sections[n - 1];
    } else if (!fence && into == &p.head && line.rfind("# MorphDLoco on morphd", 0) == 0) {
      p.ok = true;
    }
    *into += line;
  }
  return p;
}

std::string JoinReport(const ReportParts& parts) {
  std::string md = parts.head;
  for (const auto& s : parts.sections) md += s;
  return md;
}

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
