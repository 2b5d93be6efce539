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

// ------------------------------------------------------------------------------ 1 tracking

void SectionTracking(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 1. Velocity tracking (the paper's Fig. 3)\n\n"
          "Trot at vx = 0.5 m/s on all three robots, on flat ground and up a 15 degree slope, "
          "under the expert that made the training data, the DDPM policy and the BC baseline.\n\n";
  struct Ctl { std::string name, controller, model, colour; };
  const std::vector<Ctl> ctls = {{"expert", "expert", "", fig::kExpertColour},
                                 {"DDPM", "policy", m.ddpm, fig::kDdpmColour},
                                 {"BC", "policy", m.bc, fig::kBcColour}};
  std::vector<EvalRun> runs;
  for (const Ctl& k : ctls) {
    proto::EvalConfig e = EvalOf(k.controller, k.model);
    e.set_robots(Join(c.robots));
    e.set_gaits("trot");
    e.set_cases("flat,slope");
    e.set_slope(15);
    e.set_vx(0.5);
    runs.push_back(Eval(c, e, "tracking_" + (k.name == "expert" ? std::string("expert") : k.name == "DDPM" ? "ddpm" : "bc")));
  }
  c.md += "| robot | terrain | controller | survived | mean vx | mean error | RMS error | gait match | result |\n"
          "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : c.robots)
    for (const std::string cs : {"flat", "slope"})
      for (size_t k = 0; k < ctls.size(); ++k)
        c.md += fmt::format("| {} | {} | {} {}|\n", r, cs == "flat" ? "flat" : "up 15 deg",
                            ctls[k].name, CellColumns(FindCell(runs[k], r, "trot", cs)));
  c.md += fmt::format("\n{} {} seeds x {:.0f} s per cell, domain randomisation on (ground and "
                      "joint friction, restitution, trunk mass, centre of mass), no pushes. Commands (JSON beside each):\n\n",
                      kPassRule, c.seeds, c.duration);
  std::vector<std::string> cmds;
  for (const auto& r : runs) cmds.push_back(r.command);
  c.md += Code(cmds);

  // Figures: one episode per robot x controller x terrain, the nominal robot (no randomisation).
  for (const double slope : {0.0, 15.0}) {
    std::vector<Job> jobs;
    for (const auto& r : c.robots)
      for (const Ctl& k : ctls) {
        proto::PlotConfig p = Plot(k.controller, k.model, r, c.plot_s);
        p.set_vx(0.5);
        p.set_gaits("trot");
        if (slope != 0) p.set_slope(slope);
        jobs.push_back(PlotJob(c, p));
      }
    const std::string terrain = slope == 0 ? "flat" : "up15";
    RunJobs(c, jobs, "tracking figure " + terrain);
    std::vector<fig::Panel> panels;
    for (size_t ri = 0; ri < c.robots.size(); ++ri) {
      fig::Panel panel;
      panel.y_label = "vx (m/s)";
      panel.title = c.robots[ri] + (slope == 0 ? ", flat" : ", up 15 deg") + ":";
      panel.series.push_back(AxisSeries(jobs[ri * 3].result.ticks, 0, "command", fig::kCommandColour, true));
      for (size_t k = 0; k < ctls.size(); ++k) {
        const auto& res = jobs[ri * 3 + k].result;
        panel.series.push_back(AxisSeries(res.ticks, 0, ctls[k].name, ctls[k].colour));
        panel.title += fmt::format(" {} {}{}", ctls[k].name, Num(res.metrics.mean_velocity[0], 2),
                                   res.metrics.survived ? "" : " FELL");
      }
      panels.push_back(panel);
    }
    const std::string file = WriteFigure(
        c, "tracking_" + terrain + ".svg",
        fig::LinePanelsSvg(fmt::format("Trot at vx 0.5 m/s, {}: measured forward velocity (steady-part mean in each title)",
                                       slope == 0 ? "flat ground" : "up 15 degrees"),
                           panels, "time (s)"));
    c.md += fmt::format("\n![tracking {}]({})\n\nOne episode per curve ({:.0f} s, seed 1, the "
                        "nominal robot: no randomisation), made by:\n\n",
                        terrain, file, c.plot_s);
    std::vector<std::string> pc;
    for (const auto& j : jobs) pc.push_back(j.command);
    c.md += Code(pc);
  }
}

// ------------------------------------------------------------------------------ 2 gaits

void SectionGaits(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 2. All four gaits on all three robots\n\n"
          "Flat ground, vx = 0.5 m/s, each gait commanded from the start; the expert beside the DDPM "
          "policy.\n\n";
  proto::EvalConfig ex = EvalOf("expert", "");
  proto::EvalConfig dd = EvalOf("policy", m.ddpm);
  for (auto* e : {&ex, &dd}) {
    e->set_robots(Join(c.robots));
    e->set_gaits("trot,pronk,bound,pace");
    e->set_cases("flat");
  }
  const EvalRun rex = Eval(c, ex, "gaits_expert");
  const EvalRun rdd = Eval(c, dd, "gaits_ddpm");
  c.md += "| robot | gait | expert survived | expert vx | expert match | DDPM survived | DDPM mean vx | DDPM error | DDPM RMS | DDPM match | DDPM result |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|\n";
  int pass = 0, cells = 0;
  for (const auto& r : c.robots)
    for (const std::string g : {"trot", "pronk", "bound", "pace"}) {
      const auto* e = FindCell(rex, r, g, "flat");
      const auto* d = FindCell(rdd, r, g, "flat");
      c.md += fmt::format("| {} | {} | {} | {} | {} {}|\n", r, g,
                          e ? fmt::format("{}/{}", e->survived, e->seeds) : "-",
                          e ? Num(e->mean_velocity) : "-", e ? Num(e->gait_match, 2) : "-",
                          CellColumns(d));
      if (d) pass += d->pass, ++cells;
    }
  c.md += fmt::format("\nDDPM: {}/{} cells pass. {} {} seeds x {:.0f} s per cell, randomised. "
                      "Commands:\n\n",
                      pass, cells, kPassRule, c.seeds, c.duration);
  c.md += Code({rex.command, rdd.command});

  // One contact diagram per robot: the four gaits, the last 2 s of one DDPM episode each.
  std::vector<Job> jobs;
  const std::vector<std::string> gaits = {"trot", "pronk", "bound", "pace"};
  for (const auto& r : c.robots)
    for (const auto& g : gaits) {
      proto::PlotConfig p = Plot("policy", m.ddpm, r, c.quick ? 6 : 8);
      p.set_gaits(g);
      jobs.push_back(PlotJob(c, p));
    }
  RunJobs(c, jobs, "gait contact figures");
  std::vector<std::string> pc;
  for (const auto& j : jobs) pc.push_back(j.command);
  for (size_t ri = 0; ri < c.robots.size(); ++ri) {
    std::vector<fig::ContactGroup> groups;
    for (size_t gi = 0; gi < gaits.size(); ++gi) {
      const auto& res = jobs[ri * gaits.size() + gi].result;
      const double end = res.ticks.empty() ? 0 : res.ticks.back().time + 0.02;
      fig::ContactGroup grp;
      grp.label = fmt::format("{}: vx {}, match {}{}", gaits[gi], Num(res.metrics.mean_velocity[0], 2),
                              Num(res.metrics.gait_match, 2), FellNote(res));
      grp.ticks = res.metrics.survived ? Window(res.ticks, end - 2.0, end) : std::vector<eval::TickRecord>{};
      groups.push_back(grp);
    }
    const std::string file = WriteFigure(
        c, "contacts_" + c.robots[ri] + ".svg",
        fig::ContactGroupsSvg(c.robots[ri] + ": foot contacts of the DDPM policy, last 2 s of each gait", groups));
    c.md += fmt::format("\n![{} contacts]({})\n", c.robots[ri], file);
  }
  c.md += fmt::format("\nEach diagram: one DDPM episode per gait ({:.0f} s, seed 1, nominal robot), "
                      "the last 2 s drawn; made by:\n\n", c.quick ? 6.0 : 8.0);
  c.md += Code(pc);
}

// ------------------------------------------------------------------------------ 3 transitions

void SectionTransitions(Ctx& c) {
  const Models& m = c.models;
  const double switch_s = c.quick ? 2.5 : 5.0;
  const double duration = 4 * switch_s;
  c.md += fmt::format(
      "## 3. Gait transitions (the paper's Fig. 4)\n\n"
      "Go1 and Stoch 5 at vx = 0.5 m/s on flat ground, the gait command changed every {:.0f} "
      "steps ({:.1f} s): bound -> pronk -> trot -> pace. Settling time = gait cycles (of the new "
      "gait's reference frequency) from the switch until three consecutive one-cycle windows match "
      "the new gait at >= 0.8 (sim/eval/metrics.h); 'never' = not within its {:.1f} s.\n\n",
      switch_s * 50, switch_s, switch_s);
  const std::vector<std::string> robots =
      c.quick ? std::vector<std::string>{"go1"} : std::vector<std::string>{"go1", "stoch5"};
  struct Ctl { std::string name, controller, model; };
  const std::vector<Ctl> ctls = {{"DDPM", "policy", m.ddpm}, {"expert", "expert", ""}};
  std::vector<Job> jobs;
  for (const auto& r : robots)
    for (const Ctl& k : ctls)
      for (int s = 0; s < c.seeds; ++s) {
        proto::PlotConfig p = Plot(k.controller, k.model, r, duration);
        p.set_gaits("bound,pronk,trot,pace");
        p.set_switch_s(switch_s);
        p.set_vx(0.5);
        p.set_randomize(true);
        p.set_seed(c.flags.seed() + s);
        jobs.push_back(PlotJob(c, p));
      }
  RunJobs(c, jobs, "transitions");
  const std::vector<std::string> switches = {"bound -> pronk", "pronk -> trot", "trot -> pace"};
  c.md += "| robot | switch | DDPM settle (cycles) | DDPM settled | expert settle (cycles) | expert settled |\n"
          "|---|---|---|---|---|---|\n";
  for (size_t ri = 0; ri < robots.size(); ++ri)
    for (size_t w = 0; w < switches.size(); ++w) {
      std::string cols;
      for (size_t k = 0; k < ctls.size(); ++k) {
        double sum = 0;
        int settled = 0, n = 0;
        for (int s = 0; s < c.seeds; ++s) {
          const auto& res = jobs[(ri * ctls.size() + k) * c.seeds + s].result;
          ++n;
          if (w < res.metrics.settle_each.size() && std::isfinite(res.metrics.settle_each[w])) {
            sum += res.metrics.settle_each[w];
            ++settled;
          }
        }
        cols += fmt::format("| {} | {}/{} ", settled ? Num(sum / settled, 2) : "never", settled, n);
      }
      c.md += fmt::format("| {} | {} {}|\n", robots[ri], switches[w], cols);
    }
  c.md += "\nSurvival over the whole sequence: ";
  for (size_t ri = 0; ri < robots.size(); ++ri)
    for (size_t k = 0; k < ctls.size(); ++k) {
      int surv = 0;
      for (int s = 0; s < c.seeds; ++s) surv += jobs[(ri * ctls.size() + k) * c.seeds + s].result.metrics.survived;
      c.md += fmt::format("{} {} {}/{}{}", robots[ri], ctls[k].name, surv, c.seeds,
                          ri + 1 == robots.size() && k + 1 == ctls.size() ? ".\n" : "; ");
    }
  c.md += fmt::format("Mean over {} randomised seeds (a switch counts only in episodes that "
                      "reached it and settled). Figures: the first seed's DDPM episode.\n",
                      c.seeds);
  for (size_t ri = 0; ri < robots.size(); ++ri) {
    const auto& res = jobs[ri * ctls.size() * c.seeds].result;
    const std::string title = fmt::format(
        "{} DDPM, bound -> pronk -> trot -> pace every {:.1f} s, seed {}: settle {}{}",
        robots[ri], switch_s, c.flags.seed(),
        [&] {
          std::string s;
          for (double v : res.metrics.settle_each) s += (s.empty() ? "" : ", ") + (std::isfinite(v) ? Num(v, 1) : std::string("never"));
          return s.empty() ? std::string("-") : s;
        }() + " cycles",
        FellNote(res));
    const std::string file = WriteFigure(c, "transitions_" + robots[ri] + ".svg",
                                         eval::ContactSvg(res.ticks, title));
    c.md += fmt::format("\n![{} transitions]({})\n", robots[ri], file);
  }
  std::vector<std::string> pc;
  for (const auto& j : jobs) pc.push_back(j.command);
  c.md += "\nEvery episode of the table (the figures are the first DDPM line of each robot):\n\n" + Code(pc);
}

// ------------------------------------------------------------------------------ 4 zero-shot

void SectionZeroShot(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 4. Zero-shot: Stoch 4 trot left out of training\n\n";
  if (!m.have_zero_shot) {
    c.md += fmt::format(
        "**Not run: the zero-shot model file `{}` is missing.** It is a model trained on the same "
        "data as the DDPM policy minus the Stoch 4 trot samples (`morphd train --data FILE "
        "--exclude stoch4:trot ...`, models/README.md). No figure or number is shown for this "
        "experiment until that file exists; rerun `morphd report --sections zero_shot` then.\n\n",
        m.zero_shot);
    Say(c, "zero_shot: {} is missing: section says so, nothing run", m.zero_shot);
    return;
  }
  c.md += fmt::format(
      "The zero-shot model `{}` ({}; {}) never saw Stoch 4 trot. Evaluated on Stoch 4 trot at vx "
      "0.5 m/s (flat and up 15 degrees) beside the full model, with the cells it did see as a check "
      "that it is otherwise the same policy.\n\n",
      m.zero_shot, m.zero_shot_id, m.zero_shot_note);
  proto::EvalConfig full = EvalOf("policy", m.ddpm), zs = EvalOf("policy", m.zero_shot);
  for (auto* e : {&full, &zs}) {
    e->set_robots(c.quick ? "stoch4" : "go1,stoch4,stoch5");
    e->set_gaits("trot");
    e->set_cases(c.quick ? "flat" : "flat,slope");
    e->set_slope(15);
  }
  const EvalRun rf = Eval(c, full, "zero_shot_full");
  const EvalRun rz = Eval(c, zs, "zero_shot_model");
  c.md += "| robot | gait | terrain | in zero-shot training | model | survived | mean vx | mean error | RMS error | gait match | result |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const std::string r : {"stoch4", "go1", "stoch5"})
    for (const std::string g : {"trot"})
      for (const std::string cs : {"flat", "slope"}) {
        if (!FindCell(rf, r, g, cs)) continue;
        const bool held_out = r == "stoch4" && g == "trot";
        for (int k = 0; k < 2; ++k)
          c.md += fmt::format("| {} | {} | {} | {} | {} {}|\n", r, g, cs == "flat" ? "flat" : "up 15 deg",
                              held_out ? "**no**" : "yes", k == 0 ? "full" : "zero-shot",
                              CellColumns(FindCell(k == 0 ? rf : rz, r, g, cs)));
      }
  c.md += fmt::format("\n{} {} seeds x {:.0f} s per cell, randomised. Commands:\n\n", kPassRule,
                      c.seeds, c.duration);
  c.md += Code({rf.command, rz.command});
  std::vector<Job> jobs;
  for (const auto& model : {m.ddpm, m.zero_shot}) {
    proto::PlotConfig p = Plot("policy", model, "stoch4", c.plot_s);
    p.set_vx(0.5);
    jobs.push_back(PlotJob(c, p));
  }
  {
    proto::PlotConfig p = Plot("expert", "", "stoch4", c.plot_s);
    p.set_vx(0.5);
    jobs.push_back(PlotJob(c, p));
  }
  RunJobs(c, jobs, "zero-shot figure");
  fig::Panel panel;
  panel.title = fmt::format("stoch4 trot, flat: full {} / zero-shot {} / expert {} m/s", Num(jobs[0].result.metrics.mean_velocity[0], 2),
                            Num(jobs[1].result.metrics.mean_velocity[0], 2), Num(jobs[2].result.metrics.mean_velocity[0], 2));
  panel.y_label = "vx (m/s)";
  panel.series = {AxisSeries(jobs[0].result.ticks, 0, "command", fig::kCommandColour, true),
                  AxisSeries(jobs[2].result.ticks, 0, "expert", fig::kExpertColour),
                  AxisSeries(jobs[0].result.ticks, 0, "full DDPM", fig::kDdpmColour),
                  AxisSeries(jobs[1].result.ticks, 0, "zero-shot DDPM", fig::kZeroShotColour)};
  const std::string file = WriteFigure(c, "zero_shot_stoch4_trot.svg",
                                       fig::LinePanelsSvg("Stoch 4 trot (held out of the zero-shot model's data)", {panel}, "time (s)"));
  c.md += fmt::format("\n![zero-shot]({})\n\nOne episode per curve ({:.0f} s, seed 1, nominal robot):\n\n", file, c.plot_s);
  std::vector<std::string> pc;
  for (const auto& j : jobs) pc.push_back(j.command);
  c.md += Code(pc);
}

// ------------------------------------------------------------------------------ 5 interpolation

void SectionInterpolation(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 5. Velocity interpolation: vx = vy = 0.5 m/s and wz = 0.5 rad/s at once\n\n"
          "The training data commands one axis at a time; here all three at once (trot, flat; "
          "`morphd eval --cases combined`), per robot, DDPM against BC and the expert. Per axis: "
          "the steady-part mean of the measured value, averaged over the seeds; the cell passes "
          "only when every axis is within 0.1 of its command (and survival and gait match pass).\n\n";
  struct Ctl { std::string name, controller, model, colour; };
  const std::vector<Ctl> ctls = {{"expert", "expert", "", fig::kExpertColour},
                                 {"DDPM", "policy", m.ddpm, fig::kDdpmColour},
                                 {"BC", "policy", m.bc, fig::kBcColour}};
  std::vector<EvalRun> runs;
  for (const Ctl& k : ctls) {
    proto::EvalConfig e = EvalOf(k.controller, k.model);
    e.set_robots(Join(c.robots));
    e.set_gaits("trot");
    e.set_cases("combined");
    e.set_vx(0.5);
    e.set_combined_vy(0.5);
    e.set_wz(0.5);
    runs.push_back(Eval(c, e, "interpolation_" + (k.name == "expert" ? std::string("expert") : k.name == "DDPM" ? "ddpm" : "bc")));
  }
  c.md += "| robot | controller | survived | vx mean | vy mean | wz mean | largest axis error | gait match | result |\n"
          "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : c.robots)
    for (size_t k = 0; k < ctls.size(); ++k) {
      const auto* cell = FindCell(runs[k], r, "trot", "combined");
      if (!cell) continue;
      double worst = 0;
      for (int a = 0; a < 3; ++a) worst = std::max(worst, std::abs(cell->mean3[a] - cell->command3[a]));
      c.md += fmt::format("| {} | {} | {}/{} | {} | {} | {} | {} | {} | {} |\n", r, ctls[k].name,
                          cell->survived, cell->seeds, Num(cell->mean3[0]), Num(cell->mean3[1]),
                          Num(cell->mean3[2]), Num(worst), Num(cell->gait_match, 2),
                          cell->pass ? "pass" : "FAIL: " + TableSafe(cell->why));
    }
  c.md += fmt::format("\nCommand 0.5 on each axis; {} randomised seeds x {:.0f} s (no pushes). Commands:\n\n",
                      c.seeds, c.duration);
  std::vector<std::string> cmds;
  for (const auto& r : runs) cmds.push_back(r.command);
  c.md += Code(cmds);
  std::vector<Job> jobs;
  for (const auto& r : c.robots)
    for (const Ctl& k : ctls) {
      proto::PlotConfig p = Plot(k.controller, k.model, r, c.plot_s);
      p.set_vx(0.5);
      p.set_vy(0.5);
      p.set_wz(0.5);
      jobs.push_back(PlotJob(c, p));
    }
  RunJobs(c, jobs, "interpolation figures");
  for (size_t ri = 0; ri < c.robots.size(); ++ri) {
    std::vector<fig::Panel> panels;
    const char* names[3] = {"vx (m/s)", "vy (m/s)", "wz (rad/s)"};
    for (int a = 0; a < 3; ++a) {
      fig::Panel p;
      p.title = names[a];
      p.y_label = names[a];
      p.series.push_back(AxisSeries(jobs[ri * ctls.size()].result.ticks, a, "command", fig::kCommandColour, true));
      for (size_t k = 0; k < ctls.size(); ++k) {
        const auto& res = jobs[ri * ctls.size() + k].result;
        p.series.push_back(AxisSeries(res.ticks, a, ctls[k].name + FellNote(res), ctls[k].colour));
      }
      panels.push_back(p);
    }
    const std::string file = WriteFigure(
        c, "interpolation_" + c.robots[ri] + ".svg",
        fig::LinePanelsSvg(c.robots[ri] + ": trot with vx = vy = 0.5 m/s and wz = 0.5 rad/s commanded together",
                           panels, "time (s)"));
    c.md += fmt::format("\n![{} interpolation]({})\n", c.robots[ri], file);
  }
  std::vector<std::string> pc;
  for (const auto& j : jobs) pc.push_back(j.command);
  c.md += fmt::format("\nOne episode per curve ({:.0f} s, seed 1, nominal robot):\n\n", c.plot_s) + Code(pc);
}

// ------------------------------------------------------------------------------ 6 sampling

void SectionSampling(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 6. Sampling cost against quality: DDPM 60 steps against DDIM 30, 10, 5\n\n"
          "The same DDPM model sampled four ways (DDIM deterministic, eta 0), trot at vx 0.5 m/s "
          "on flat ground; the BC baseline (one forward pass) beside them. Time per action = one "
          "robot's action alone (batch 1) in this process; capacity = the batched sampler's "
          "actions/s (64 rows stepped together, as the server's scheduler does) / 50 Hz: the "
          "compute bound of robots one core can serve, not a server sweep (`morphd bench server` "
          "measures the server over sockets).\n\n";
  struct Smp { std::string name, model, sampler; int steps; std::string colour; };
  const std::vector<Smp> smps = {{"DDPM 60", m.ddpm, "ddpm", 0, fig::kDdpmColour},
                                 {"DDIM 30", m.ddpm, "ddim", 30, "#3f7fe0"},
                                 {"DDIM 10", m.ddpm, "ddim", 10, "#6f9fe8"},
                                 {"DDIM 5", m.ddpm, "ddim", 5, "#9fbff0"},
                                 {"BC", m.bc, "ddpm", 0, fig::kBcColour}};
  const std::string robots = Join(c.robots);
  std::vector<EvalRun> runs;
  struct Cost { double ms = 0, capacity = 0; };
  std::vector<Cost> costs;
  for (const Smp& s : smps) {
    proto::EvalConfig e = EvalOf("policy", s.model);
    if (s.sampler != "ddpm") e.set_sampler(s.sampler);
    if (s.steps) e.set_steps(s.steps);
    e.set_robots(robots);
    e.set_gaits("trot");
    e.set_cases("flat");
    runs.push_back(Eval(c, e, "sampling_" + (s.name == "BC" ? std::string("bc") : s.sampler + std::to_string(s.steps ? s.steps : 60))));
    const auto policy = models::Policy::LoadFile(s.model);
    const auto opts = models::ResolveSampleOptions(
        *policy, s.sampler == "ddim" ? models::SamplerKind::kDdim : models::SamplerKind::kDdpm, s.steps, 0.f);
    const Roofline roof = MeasureRoofline(*policy, opts, 64, c.quick ? 0.2 : 1.5);
    costs.push_back({1000.0 / roof.single_actions_per_s, roof.batched_actions_per_s / 50.0});
    Say(c, "  {}: {:.3f} ms per action (batch 1), {:.0f} robots at 50 Hz (batch 64)", s.name,
        costs.back().ms, costs.back().capacity);
  }
  c.md += "| sampler | time per action (ms, batch 1) | capacity (robots at 50 Hz, one core) | survived | mean \\|error\\| | mean RMS error | gait match | cells passing |\n"
          "|---|---|---|---|---|---|---|---|\n";
  fig::BarPanel pt{"time per action (batch 1)", "ms", {}}, pcap{"capacity, one core", "robots at 50 Hz", {}},
      perr{"mean |vx error| over robots", "m/s", {}}, pmatch{"gait match", "fraction", {}};
  for (size_t i = 0; i < smps.size(); ++i) {
    int surv = 0, seeds = 0, pass = 0;
    double err = 0, rms = 0, match = 0;
    for (const auto& cell : runs[i].table.cells) {
      surv += cell.survived;
      seeds += cell.seeds;
      pass += cell.pass;
      err += std::abs(cell.mean_error) / runs[i].table.cells.size();
      rms += cell.rms_error / runs[i].table.cells.size();
      match += cell.gait_match / runs[i].table.cells.size();
    }
    c.md += fmt::format("| {} | {} | {:.0f} | {}/{} | {} | {} | {} | {}/{} |\n", smps[i].name,
                        Num(costs[i].ms), costs[i].capacity, surv, seeds, Num(err), Num(rms),
                        Num(match, 2), pass, runs[i].table.cells.size());
    pt.bars.push_back({smps[i].name, costs[i].ms, smps[i].colour, Num(costs[i].ms, 2)});
    pcap.bars.push_back({smps[i].name, costs[i].capacity, smps[i].colour, fmt::format("{:.0f}", costs[i].capacity)});
    perr.bars.push_back({smps[i].name, err, smps[i].colour, Num(err, 2)});
    pmatch.bars.push_back({smps[i].name, match, smps[i].colour, Num(match, 2)});
  }
  const std::string file = WriteFigure(
      c, "sampling.svg",
      fig::BarPanelsSvg(fmt::format("Sampling cost against quality (trot, vx 0.5, flat; {})", robots),
                        {pt, pcap, perr, pmatch}));
  c.md += fmt::format("\n![sampling]({})\n\nTimes measured in this run on this machine (load "
                      "average {} when the section ended); {} seeds x {:.0f} s per cell. Commands "
                      "(the timings are this report's; `morphd bench policy` and `morphd bench "
                      "server` measure them on their own):\n\n",
                      file, LoadAverage(), c.seeds, c.duration);
  std::vector<std::string> cmds;
  for (const auto& r : runs) cmds.push_back(r.command);
  c.md += Code(cmds);
}

// ------------------------------------------------------------------------------ 7 robustness

void SectionRobustness(Ctx& c) {
  const Models& m = c.models;
  c.md += "## 7. Robustness\n\n### Pushes, low friction, added mass\n\n"
          "Trot at vx 0.5 m/s on flat ground under the expert, the DDPM policy and the BC baseline "
          "(the same episodes, seeds and conditions for all three), randomised as in the tables "
          "above, with one condition changed: `pushes` = every episode is pushed (random horizontal pushes of 0.2-1 x 2 m/s^2 x "
          "the robot's mass, 0.05-0.25 s long, every 2-5 s: the eval's push randomisation with "
          "probability 1 instead of 0.5); `friction 0.3` = ground friction 0.3 in every episode "
          "(training: 0.4-1.0); `mass +30 %` = 30 % of the trunk mass added (training: -10 % to "
          "+20 %). The same cells without the change are section 1's flat rows (same seeds).\n\n";
  struct Cond { std::string name; std::function<void(sim::RandomizationRanges&)> set; };
  const std::vector<Cond> conds = {
      {"pushes", [](sim::RandomizationRanges& r) { r.push_probability = 1; }},
      {"friction 0.3", [](sim::RandomizationRanges& r) {
         r.push_probability = 0;
         r.ground_friction_min = r.ground_friction_max = 0.3;
       }},
      {"mass +30 %", [](sim::RandomizationRanges& r) {
         r.push_probability = 0;
         r.added_mass_min = r.added_mass_max = 0.3;
       }}};
  struct Ctl { std::string name, controller, model; };
  const std::vector<Ctl> ctls = {
      {"expert", "expert", ""}, {"DDPM", "policy", m.ddpm}, {"BC", "policy", m.bc}};
  std::vector<Job> jobs;
  for (const Cond& cond : conds)
    for (const auto& r : c.robots)
      for (const Ctl& k : ctls)
        for (int s = 0; s < c.seeds; ++s) {
          proto::PlotConfig p = Plot(k.controller, k.model, r, c.duration);
          p.set_vx(0.5);
          p.set_randomize(true);
          p.set_seed(c.flags.seed() + s);
          Job j = PlotJob(c, p);
          cond.set(j.spec.world.ranges);
          jobs.push_back(std::move(j));
        }
  RunJobs(c, jobs, "robustness");
  c.md += "| condition | robot | expert survived | expert vx | expert RMS err | DDPM survived | DDPM vx "
          "| DDPM RMS err | BC survived | BC vx | BC RMS err |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|\n";
  size_t idx = 0;
  for (const Cond& cond : conds)
    for (const auto& r : c.robots) {
      std::string row = fmt::format("| {} | {} ", cond.name, r);
      for (size_t k = 0; k < ctls.size(); ++k) {
        int surv = 0;
        double vx = 0, rms = 0;
        std::string falls;
        for (int s = 0; s < c.seeds; ++s, ++idx) {
          const auto& res = jobs[idx].result;
          surv += res.metrics.survived;
          vx += res.metrics.mean_velocity[0] / c.seeds;
          rms += res.metrics.rms_error[0] / c.seeds;
        }
        row += fmt::format("| {}/{} | {} | {} ", surv, c.seeds, Num(vx), Num(rms));
      }
      c.md += row + "|\n";
    }
  c.md += fmt::format(
      "\n{} randomised seeds x {:.0f} s per row (mean vx over survivors' steady part; a fallen "
      "episode's mean is over the ticks before its fall). These episodes are `morphd plot "
      "--randomize` episodes with the randomisation ranges changed as above, which no flag of "
      "`morphd plot` sets: the command that makes them is `morphd report --sections robustness` "
      "(app/report.cc SectionRobustness). `morphd eval --pushes` is the eval's own push case "
      "(pushes in about half of the episodes).\n\n",
      c.seeds, c.duration);

  // The farm under faults: the real robot daemons (safety watchdog) against the policy server.
  c.md += "### The farm under faults: loss, delay, a server restart\n\n"
          "Go1, Stoch 4 and Stoch 5 each through the real robot daemon (`clients::RobotDaemon`: "
          "history, session, safety watchdog hold -> crouch -> blend back) with its own session "
          "against the policy server in the same process serving the DDPM model, then the same runs "
          "with it serving the BC baseline (the expert is not a policy the server can serve, so "
          "it has no rows here; `morphd farm`, "
          "sim/farm/README.md), lockstep clock (each world waits for its robot's answer up to 1 s), "
          "trot at vx 0.4 m/s. The load still counts: an answer slower than the daemon's 16 ms "
          "deadline is late (applied all the same), and a server that cannot keep up sheds "
          "requests (refused: the watchdog holds), so on a loaded machine the baseline already "
          "has late answers and holds; read each fault row against it.\n\n";
  const double farm_s = c.quick ? 4 : 12;
  struct Run { std::string name; std::function<void(proto::FarmConfig&)> set; };
  const std::vector<Run> runs = {
      {"baseline", [](proto::FarmConfig&) {}},
      {"20 % loss", [](proto::FarmConfig& f) { f.mutable_faults()->set_loss(0.2); }},
      {"delay 12 +- 6 ms", [](proto::FarmConfig& f) {
         f.mutable_faults()->set_delay_ms(12);
         f.mutable_faults()->set_jitter_ms(6);
       }},
      {"server restart", [&](proto::FarmConfig& f) {
         f.mutable_faults()->set_restart_at_s(farm_s / 3);
         f.mutable_faults()->set_restart_down_s(c.quick ? 1.0 : 2.0);
       }}};
  c.md += "| run | policy | sent | answered | late | lost | p50 ms | p99 ms | holds | crouches | resumes | falls | vx RMS err (mean of robots) |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::vector<std::string> cmds;
  std::string latency_file;
  const std::vector<std::pair<std::string, std::string>> served = {{"DDPM", m.ddpm}, {"BC", m.bc}};
  for (const auto& [policy, model] : served)
    for (const Run& run : runs) {
      proto::FarmConfig f;
      f.set_robots(c.quick ? "go1=1" : "go1=1,stoch4=1,stoch5=1");
      f.set_clock("lockstep");
      f.set_duration_s(farm_s);
      f.mutable_server()->set_model(model);
      run.set(f);
      const std::string name = "farm_" + std::to_string(cmds.size());
      f.set_json(name + ".json");
      f.set_summary(false);
      cmds.push_back(CommandLine("farm", f) + "   # " + run.name + ", " + policy);
      Say(c, "farm {} ({}): {} s, robots {}", run.name, policy, farm_s, f.robots());
      const auto t0 = Clock::now();
      const farm::FarmReport r = farm::RunFarm(f);
      WriteText(c.out / f.json(), farm::FarmJson(r));
      ++c.files;
      if (latency_file.empty()) latency_file = WriteFigure(c, "farm_latency.svg", farm::LatencySvg(r));
      double rms = 0;
      for (const auto& rb : r.robots) rms += rb.metrics.rms_error[0] / std::max<size_t>(1, r.robots.size());
      c.md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n", run.name, policy, r.sent,
                          r.answered, r.late, r.lost, Num(r.rtt.QuantileMs(0.5), 2),
                          r.rtt.QuantileMs(0.99) > 1e5 ? std::string("lost") : Num(r.rtt.QuantileMs(0.99), 2),
                          r.holds, r.crouches, r.resumes, r.falls, Num(rms));
      Say(c, "  farm {} ({}): answered {}/{}, holds {}, falls {}, {:.0f} s", run.name, policy, r.answered, r.sent,
          r.holds, r.falls, std::chrono::duration<double>(Clock::now() - t0).count());
    }
  c.md += fmt::format("\n{:.0f} s per run. Latency = round trip from the tick's intended send time "
                      "(lost = never answered, ranked last); a hold = the watchdog kept the last "
                      "targets for a tick without an answer. Latency of the baseline run (DDPM):\n\n"
                      "![farm latency]({})\n\nCommands (JSON beside each, `farm_N.json`):\n\n",
                      farm_s, latency_file);
  c.md += Code(cmds);
}

}  // namespace morphd::app::report_detail
