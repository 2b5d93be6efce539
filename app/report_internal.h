// The parts of `morphd report` (app/report.h) its sections share: the run's context (flags,
// output folder, models, report.md as it grows), episode and table runs on worker threads, and
// the Markdown helpers. report.cc drives the run, report_sections.cc writes the seven sections,
// report_common.cc holds what is declared here. Internal to app/.
#pragma once

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <google/protobuf/message.h>

#include "app/report_figures.h"
#include "proto/cli.pb.h"
#include "proto/expert.pb.h"
#include "sim/eval/runner.h"
#include "sim/eval/table.h"

namespace morphd::app::report_detail {

namespace pb = google::protobuf;
namespace fs = std::filesystem;
namespace fig = figures;

using Clock = std::chrono::steady_clock;

// ------------------------------------------------------------------------------ context

struct Models {
  std::string ddpm, bc, zero_shot;           // paths as the commands name them
  std::string ddpm_id, bc_id, zero_shot_id;  // identities (policy->identity())
  std::string zero_shot_note;                // provenance note of the zero-shot model
  bool have_zero_shot = false;
};

struct Ctx {
  proto::ReportFlags flags;
  fs::path out;
  Models models;
  int seeds = 3;
  double duration = 20;      // s, table episodes
  double plot_s = 10;        // s, figure episodes
  int workers = 2;
  bool quick = false;
  Clock::time_point t0 = Clock::now();
  std::string md;            // report.md
  std::vector<std::string> robots{"go1", "stoch4", "stoch5"};
  std::map<std::string, eval::ControllerFactory> factories;  // by FactoryKey
  int files = 0;
};

inline double Since(const Ctx& c) { return std::chrono::duration<double>(Clock::now() - c.t0).count(); }

template <typename... Args>
void Say(const Ctx& c, fmt::format_string<Args...> f, Args&&... args) {
  std::printf("[report %5.0f s] %s\n", Since(c), fmt::format(f, std::forward<Args>(args)...).c_str());
  std::fflush(stdout);
}

// One episode to run: its spec, its controller, and the command line that reproduces it.
struct Job {
  eval::EpisodeSpec spec;
  eval::ControllerFactory* factory = nullptr;
  std::string command;
  eval::EpisodeResult result;
};

struct EvalRun {
  proto::EvalConfig config;
  eval::TableResult table;
  std::string command, json;
};

std::string LoadAverage();  // /proc/loadavg's three figures, or "unknown"
void WriteText(const fs::path& path, const std::string& text);
// A figure file in the report folder; returns its name relative to report.md.
std::string WriteFigure(Ctx& c, const std::string& name, const std::string& svg);
std::string Num(double v, int decimals = 3);
std::string Signed(double v, int decimals = 3);
std::string Join(const std::vector<std::string>& items);
std::string Code(const std::vector<std::string>& lines);  // a ```sh block
// The flags of every set field of `m` (nested messages dotted) appended to `out`.
void AppendFlags(const pb::Message& m, const std::string& prefix, std::string* out);
// The controller factory of a plot's controller, made once per (model, sampler, steps).
eval::ControllerFactory& Factory(Ctx& c, const proto::PlotConfig& p);
// Runs the episodes on c.workers threads with a progress line.
void RunJobs(Ctx& c, std::vector<Job>& jobs, const std::string& what);
Job PlotJob(Ctx& c, const proto::PlotConfig& p);
proto::PlotConfig Plot(const std::string& controller, const std::string& model,
                       const std::string& robot, double duration);
// One `morphd eval` table, written as <name>.json beside report.md.
EvalRun Eval(Ctx& c, proto::EvalConfig config, const std::string& name);
proto::EvalConfig EvalOf(const std::string& controller, const std::string& model);
const eval::CellResult* FindCell(const EvalRun& r, const std::string& robot,
                                 const std::string& gait, const std::string& case_name);
std::string TableSafe(const std::string& s);  // pipes escaped for a Markdown table cell
std::string CellColumns(const eval::CellResult* cell);
// Ticks [from, to) s of an episode (for contact windows).
std::vector<eval::TickRecord> Window(const std::vector<eval::TickRecord>& ticks, double from,
                                     double to);
fig::Series AxisSeries(const std::vector<eval::TickRecord>& ticks, int axis, const std::string& name,
                       const std::string& colour, bool command = false);
std::string FellNote(const eval::EpisodeResult& r);
extern const char* const kPassRule;

// The sections (report_sections.cc), in the report's order.
void SectionTracking(Ctx& c);
void SectionGaits(Ctx& c);
void SectionTransitions(Ctx& c);
void SectionZeroShot(Ctx& c);
void SectionInterpolation(Ctx& c);
void SectionSampling(Ctx& c);
void SectionRobustness(Ctx& c);

}  // namespace morphd::app::report_detail
