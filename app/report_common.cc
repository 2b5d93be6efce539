#include "app/report_internal.h"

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
#include "app/report.h"

namespace morphd::app::report_detail {

std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  if (!(f >> a >> b >> c)) return "unknown";
  return fmt::format("{:.2f} {:.2f} {:.2f}", a, b, c);
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  if (!f) throw std::runtime_error("cannot write " + path.string());
}

// A figure file in the report folder; returns its name relative to report.md.
std::string WriteFigure(Ctx& c, const std::string& name, const std::string& svg) {
  WriteText(c.out / name, svg);
  ++c.files;
  return name;
}

std::string Num(double v, int decimals) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (std::isnan(v)) return "nan";
  return fmt::format("{:.{}f}", v, decimals);
}
std::string Signed(double v, int decimals) {
  if (!std::isfinite(v)) return Num(v, decimals);
  return fmt::format("{:+.{}f}", v, decimals);
}

std::string Join(const std::vector<std::string>& items) {
  std::string o;
  for (const auto& i : items) o += (o.empty() ? "" : ",") + i;
  return o;
}

std::string Code(const std::vector<std::string>& lines) {
  std::string o = "```sh\n";
  for (const auto& l : lines) o += l + "\n";
  return o + "```\n";
}

// ------------------------------------------------------------------------------ commands

std::string FieldValue(const pb::Message& m, const pb::FieldDescriptor* f) {
  const pb::Reflection* r = m.GetReflection();
  switch (f->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_STRING: return r->GetString(m, f);
    case pb::FieldDescriptor::CPPTYPE_DOUBLE: return fmt::format("{:g}", r->GetDouble(m, f));
    case pb::FieldDescriptor::CPPTYPE_FLOAT: return fmt::format("{:g}", r->GetFloat(m, f));
    case pb::FieldDescriptor::CPPTYPE_INT32: return std::to_string(r->GetInt32(m, f));
    case pb::FieldDescriptor::CPPTYPE_INT64: return std::to_string(r->GetInt64(m, f));
    case pb::FieldDescriptor::CPPTYPE_UINT32: return std::to_string(r->GetUInt32(m, f));
    case pb::FieldDescriptor::CPPTYPE_UINT64: return std::to_string(r->GetUInt64(m, f));
    case pb::FieldDescriptor::CPPTYPE_ENUM: return r->GetEnum(m, f)->name();
    default: return "";
  }
}

void AppendFlags(const pb::Message& m, const std::string& prefix, std::string* out) {
  std::vector<const pb::FieldDescriptor*> fields;
  m.GetReflection()->ListFields(m, &fields);
  for (const auto* f : fields) {
    if (f->is_repeated()) continue;  // not a flag (ParseVerbArgs sets scalars only)
    const std::string name = prefix + f->name();
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      AppendFlags(m.GetReflection()->GetMessage(m, f), name + ".", out);
    } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_BOOL) {
      *out += m.GetReflection()->GetBool(m, f) ? " --" + name : " --" + name + "=false";
    } else {
      const std::string v = FieldValue(m, f);
      *out += " --" + name + " " + (v.empty() ? "''" : v);
    }
  }
}

// ------------------------------------------------------------------------------ runs

// The controller of a PlotConfig / EvalConfig: expert, or a policy file with its sampler.
std::string FactoryKey(const std::string& controller, const std::string& model,
                       const std::string& sampler, int steps) {
  return controller == "expert" ? "expert" : fmt::format("{}|{}|{}", model, sampler, steps);
}

eval::ControllerFactory& Factory(Ctx& c, const proto::PlotConfig& p) {
  const std::string key = FactoryKey(p.controller(), p.model(), p.sampler(), p.steps());
  auto it = c.factories.find(key);
  if (it == c.factories.end())
    it = c.factories
             .emplace(key, MakeControllerFactory(p.controller(), p.expert_config(), PolicyOptions(p)))
             .first;
  return it->second;
}


// Runs the jobs on the workers (one World and one controller per job), printing progress.
void RunJobs(Ctx& c, std::vector<Job>& jobs, const std::string& what) {
  const auto t0 = Clock::now();
  double sim_s = 0;
  for (const Job& j : jobs) sim_s += j.spec.duration_s;
  Say(c, "{}: {} episodes, {:.0f} s simulated, on {} threads", what, jobs.size(), sim_s, c.workers);
  std::atomic<size_t> next{0}, done{0};
  std::mutex mu;
  std::exception_ptr failure;
  size_t reported = 0;
  auto worker = [&] {
    try {
      while (true) {
        const size_t k = next++;
        if (k >= jobs.size()) return;
        auto controller = (*jobs[k].factory)();
        sim::World world(jobs[k].spec.world);
        jobs[k].result = eval::RunEpisode(world, *controller, jobs[k].spec);
        const size_t d = ++done;
        std::lock_guard<std::mutex> lock(mu);
        if (d == jobs.size() || d >= reported + std::max<size_t>(1, jobs.size() / 5)) {
          reported = d;
          Say(c, "  {}: {}/{} episodes", what, d, jobs.size());
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!failure) failure = std::current_exception();
      next = jobs.size();
    }
  };
  std::vector<std::thread> threads;
  for (int i = 0; i < std::min<int>(c.workers, static_cast<int>(jobs.size())); ++i)
    threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  Say(c, "  {}: done in {:.0f} s", what, wall);
}

Job PlotJob(Ctx& c, const proto::PlotConfig& p) {
  Job j;
  j.spec = PlotEpisodeSpec(p);
  j.factory = &Factory(c, p);
  j.command = CommandLine("plot", p);
  return j;
}

proto::PlotConfig Plot(const std::string& controller, const std::string& model,
                       const std::string& robot, double duration) {
  proto::PlotConfig p;
  p.set_controller(controller);
  if (controller != "expert") p.set_model(model);
  p.set_robot(robot);
  p.set_duration(duration);
  return p;
}


EvalRun Eval(Ctx& c, proto::EvalConfig config, const std::string& name) {
  if (!config.has_seeds()) config.set_seeds(c.seeds);
  if (!config.has_duration()) config.set_duration(c.duration);
  if (!config.has_seed()) config.set_seed(c.flags.seed());
  EvalRun run;
  run.json = name + ".json";
  config.set_json(run.json);
  run.command = CommandLine("eval", config);
  proto::EvalConfig exec = config;
  exec.set_workers(c.workers);
  const auto t0 = Clock::now();
  Say(c, "{}: morphd eval --controller {} {} ({} robots x {} gaits x {} cases x {} seeds x {:.0f} s)",
      name, config.controller(), config.model(), cli::SplitList(config.robots()).size(),
      cli::SplitList(config.gaits()).size(), cli::SplitList(config.cases()).size(), config.seeds(),
      config.duration());
  const auto factory = MakeControllerFactory(exec.controller(), exec.expert_config(),
                                             PolicyOptions(exec), exec.action_error(),
                                             ExecutionOf(exec));
  run.table = eval::EvaluateTable(exec, factory, MakeFrequencyFn(exec.expert_config()));
  WriteText(c.out / run.json, eval::TableJson(run.table, config));
  ++c.files;
  int pass = 0;
  for (const auto& cell : run.table.cells) pass += cell.pass;
  Say(c, "  {}: {}/{} cells pass, {:.0f} s", name, pass, run.table.cells.size(),
      std::chrono::duration<double>(Clock::now() - t0).count());
  run.config = config;
  return run;
}

proto::EvalConfig EvalOf(const std::string& controller, const std::string& model) {
  proto::EvalConfig e;
  e.set_controller(controller);
  if (controller != "expert") e.set_model(model);
  return e;
}

const eval::CellResult* FindCell(const EvalRun& r, const std::string& robot,
                                 const std::string& gait, const std::string& case_name) {
  for (const auto& cell : r.table.cells)
    if (cell.robot == robot && cell.gait == gait && cell.case_name == case_name) return &cell;
  return nullptr;
}

// Text inside a Markdown table cell: its pipes escaped.
std::string TableSafe(const std::string& s) {
  std::string o;
  for (char ch : s) o += ch == '|' ? std::string("\\|") : std::string(1, ch);
  return o;
}

std::string CellColumns(const eval::CellResult* cell) {
  if (!cell) return "| - | - | - | - | - | - ";
  return fmt::format("| {}/{} | {} | {} | {} | {} | {} ", cell->survived, cell->seeds,
                     Num(cell->mean_velocity), Signed(cell->mean_error), Num(cell->rms_error),
                     Num(cell->gait_match, 2), cell->pass ? "pass" : "FAIL: " + TableSafe(cell->why));
}

// Ticks [from, to) s of an episode (for contact windows).
std::vector<eval::TickRecord> Window(const std::vector<eval::TickRecord>& ticks, double from,
                                     double to) {
  std::vector<eval::TickRecord> w;
  for (const auto& t : ticks)
    if (t.time >= from - 1e-9 && t.time < to - 1e-9) w.push_back(t);
  return w;
}

fig::Series AxisSeries(const std::vector<eval::TickRecord>& ticks, int axis, const std::string& name,
                       const std::string& colour, bool command) {
  fig::Series s;
  s.name = name;
  s.colour = colour;
  s.dashed = command;
  s.width = command ? 1.6 : 1.3;
  for (const auto& t : ticks) {
    s.x.push_back(t.time);
    s.y.push_back(command ? t.command[axis]
                          : axis == 0 ? t.lin_vel_body.x()
                          : axis == 1 ? t.lin_vel_body.y()
                                      : t.ang_vel_body.z());
  }
  return s;
}

std::string FellNote(const eval::EpisodeResult& r) {
  return r.metrics.survived ? "" : fmt::format(" (fell at {:.1f} s)", r.metrics.fall_time);
}

extern const char* const kPassRule;
const char* const kPassRule =
    "A cell passes at 100 % survival, |mean velocity - command| <= 0.1 and gait match >= 0.85 "
    "(sim/eval/table.cc). Mean and RMS error are over the steady part (after 3 s) of each "
    "episode, then averaged over the seeds; gait match is the fraction of (tick, leg) whose "
    "contact equals the gait's schedule (phase aligned per 2 s window for a policy).";

}  // namespace morphd::app::report_detail
