#include "proto/cli.h"
#include "sim/eval/table.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>

#include <fmt/format.h>

#include "proto/json.h"
#include "proto/textproto.h"
#include "sim/eval/runner.h"
#include "sim/world/world.h"

namespace morphd::eval {
namespace {

std::vector<std::string> Split(const std::string& s) { return cli::SplitList(s); }

constexpr double kVelocityTolerance = 0.1;  // m/s (rad/s for yaw): |mean - command|
constexpr double kMatchBar = 0.85;

struct Job {
  size_t cell = 0;
  uint64_t seed = 0;
};

}  // namespace

TableResult EvaluateTable(const proto::EvalConfig& config, const ControllerFactory& factory,
                          const FrequencyFn& frequency) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto robots = Split(config.robots());
  const auto gaits = Split(config.gaits());
  const auto cases = Split(config.cases());
  if (config.seeds() < 1) throw ConfigError("--seeds must be >= 1");
  if (config.duration() < 4) throw ConfigError("--duration must be >= 4 s");
  for (const auto& g : gaits)
    if (!GaitFromName(g)) throw ConfigError("--gaits: unknown gait '" + g + "'");
  for (const auto& c : cases)
    if (c != "flat" && c != "slope" && c != "downhill" && c != "lateral" && c != "yaw" &&
        c != "combined" && c != "transition")
      throw ConfigError("--cases: unknown case '" + c +
                        "' (flat, slope, downhill, lateral, yaw, combined, transition)");
  std::vector<proto::RobotDescription> descriptions;
  for (const auto& r : robots) descriptions.push_back(sim::LoadRobot(r));

  // Cells and their specs (the seed is filled per job).
  TableResult result;
  std::vector<EpisodeSpec> specs;
  for (const auto& c : cases)
    for (size_t r = 0; r < robots.size(); ++r) {
      std::vector<std::string> cell_gaits = gaits;
      if (c == "transition") cell_gaits = {"sequence"};
      for (const auto& g : cell_gaits) {
        CellResult cell;
        cell.robot = robots[r];
        cell.gait = g;
        cell.case_name = c;
        EpisodeSpec spec;
        spec.world.robot = descriptions[r];
        spec.world.randomize = config.randomize();
        if (!config.pushes()) spec.world.ranges.push_probability = 0.0;
        spec.duration_s = config.duration();
        spec.keep_ticks = false;
        cell.axis = c == "lateral" ? 1 : c == "yaw" ? 2 : 0;
        cell.command = c == "lateral" ? config.vy() : c == "yaw" ? config.wz() : config.vx();
        cell.command3[cell.axis] = cell.command;
        if (c == "combined") cell.command3 = {config.vx(), config.combined_vy(), config.wz()};
        cell.slope_deg = c == "slope" ? config.slope() : c == "downhill" ? -config.slope() : 0.0;
        spec.world.slope_deg = cell.slope_deg;
        std::vector<Gait> seq;
        if (c == "transition") {
          seq = {Gait::kBound, Gait::kPronk, Gait::kTrot, Gait::kPace};
          spec.duration_s = std::max(config.duration(), 4 * config.transition_s());
        } else {
          seq = {*GaitFromName(g)};
        }
        for (size_t k = 0; k < seq.size(); ++k) {
          CommandSegment s;
          s.start_s = k * config.transition_s();
          s.command.gait = seq[k];
          s.command.theta = GaitTheta(seq[k]);
          for (int a = 0; a < 3; ++a) s.command.velocity[a] = static_cast<float>(cell.command3[a]);
          s.gait_frequency = frequency(robots[r], seq[k], cell.slope_deg);
          spec.commands.push_back(s);
        }
        result.cells.push_back(cell);
        specs.push_back(spec);
      }
    }

  std::vector<Job> jobs;
  for (size_t c = 0; c < result.cells.size(); ++c)
    for (int s = 0; s < config.seeds(); ++s) jobs.push_back({c, config.seed() + s});
  // Per cell: (seed, result) of each episode, in the order the workers finished them.
  std::vector<std::vector<std::pair<uint64_t, EpisodeResult>>> per_cell(result.cells.size());
  std::atomic<size_t> next{0};
  std::mutex mu;
  std::exception_ptr failure;
  auto worker = [&] {
    try {
      std::unique_ptr<Controller> controller = factory();
      std::unique_ptr<sim::World> world;
      while (true) {
        const size_t j = next++;
        if (j >= jobs.size()) return;
        EpisodeSpec spec = specs[jobs[j].cell];
        spec.world.seed = jobs[j].seed;
        if (!world) world = std::make_unique<sim::World>(spec.world);
        EpisodeResult r = RunEpisode(*world, *controller, spec);
        std::lock_guard<std::mutex> lock(mu);
        per_cell[jobs[j].cell].emplace_back(jobs[j].seed, std::move(r));
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!failure) failure = std::current_exception();
      next = jobs.size();
    }
  };
  const int n = config.workers() > 0
                    ? config.workers()
                    : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> threads;
  for (int i = 0; i < n; ++i) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);

  // Aggregate.
  for (size_t c = 0; c < result.cells.size(); ++c) {
    CellResult& cell = result.cells[c];
    const auto& runs = per_cell[c];
    cell.seeds = static_cast<int>(runs.size());
    double settle = 0;
    int settle_n = 0;
    cell.gait_match_min = 1.0;
    for (const auto& [seed, r] : runs) {
      const auto& m = r.metrics;
      EpisodeSummary ep;
      ep.seed = seed;
      ep.ground_friction = r.randomization.ground_friction;
      ep.joint_friction = r.randomization.joint_friction;
      ep.added_base_mass = r.randomization.added_base_mass;
      ep.survived = m.survived;
      ep.fall_reason = r.fall_reason;
      ep.mean_velocity = m.mean_velocity[cell.axis];
      ep.gait_match = m.gait_match;
      ep.action_rms = r.action_rms;
      if (r.action_rms >= 0) cell.action_rms = std::max(0.0, cell.action_rms) + r.action_rms / runs.size();
      cell.episodes.push_back(ep);
      cell.survived += m.survived;
      cell.mean_velocity += m.mean_velocity[cell.axis] / runs.size();
      for (int a = 0; a < 3; ++a) cell.mean3[a] += m.mean_velocity[a] / runs.size();
      cell.rms_error += m.rms_error[cell.axis] / runs.size();
      cell.worst_error = std::max(cell.worst_error, std::abs(m.mean_velocity[cell.axis] - cell.command));
      cell.gait_match += m.gait_match / runs.size();
      cell.gait_match_min = std::min(cell.gait_match_min, m.gait_match);
      cell.foot_slip += m.foot_slip / runs.size();
      cell.wall_s += r.wall_s;
      result.sim_s += r.ticks.empty() ? r.n_ticks * 0.02 : r.ticks.back().time;
      if (m.settle_cycles >= 0) {
        settle += m.settle_cycles;
        ++settle_n;
      }
    }
    std::sort(cell.episodes.begin(), cell.episodes.end(),
              [](const EpisodeSummary& a, const EpisodeSummary& b) { return a.seed < b.seed; });
    if (settle_n) cell.settle_cycles = settle / settle_n;
    cell.mean_error = cell.mean_velocity - cell.command;
    std::vector<std::string> why;
    if (cell.survived < cell.seeds) why.push_back(fmt::format("survival {}/{}", cell.survived, cell.seeds));
    if (cell.case_name == "combined") {
      // Every commanded axis must track, not only the reported one.
      const char* names[3] = {"vx", "vy", "wz"};
      for (int a = 0; a < 3; ++a)
        if (std::abs(cell.mean3[a] - cell.command3[a]) > kVelocityTolerance)
          why.push_back(fmt::format("|{} error| {:.3f} > {}", names[a],
                                    std::abs(cell.mean3[a] - cell.command3[a]), kVelocityTolerance));
    } else if (std::abs(cell.mean_error) > kVelocityTolerance) {
      why.push_back(fmt::format("|mean error| {:.3f} > {}", std::abs(cell.mean_error), kVelocityTolerance));
    }
    if (cell.gait_match < kMatchBar) why.push_back(fmt::format("match {:.3f} < {}", cell.gait_match, kMatchBar));
    cell.pass = why.empty();
    for (size_t i = 0; i < why.size(); ++i) cell.why += (i ? "; " : "") + why[i];
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

std::string CaseLabel(const CellResult& c) {
  if (c.case_name == "slope" || c.case_name == "downhill")
    return c.case_name + fmt::format("{:.0f}", std::abs(c.slope_deg));
  return c.case_name;
}

std::string TableText(const TableResult& t, const proto::EvalConfig& config) {
  std::string o = fmt::format(
      "morphd eval --controller {}: {} seeds x {:.0f} s per cell, randomize {}{}\n"
      "pass = 100 % survival, |mean - command| <= {} and gait match >= {}\n\n",
      config.controller(), config.seeds(), config.duration(), config.randomize() ? "on" : "off",
      config.action_noise() > 0 || config.hold_probability() > 0
          ? fmt::format(", executed with action noise {} rad and held ticks {}",
                        config.action_noise(), config.hold_probability())
          : "",
      kVelocityTolerance, kMatchBar);
  const bool act = config.action_error();
  o += fmt::format("{:<8} {:<9} {:<10} {:>4} {:>7} {:>8} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7}{}  {}\n",
                   "robot", "gait", "case", "axis", "cmd", "survive", "mean", "err", "rms",
                   "match", "slip", "settle", act ? fmt::format(" {:>7}", "act_rms") : "", "result");
  const char* axes[3] = {"vx", "vy", "wz"};
  int passed = 0;
  for (const auto& c : t.cells) {
    o += fmt::format("{:<8} {:<9} {:<10} {:>4} {:>7.2f} {:>5}/{:<2} {:>8.3f} {:>+7.3f} {:>7.3f} {:>7.3f} {:>7.3f} {:>7}{}  {}\n",
                     c.robot, c.gait, CaseLabel(c),
                     axes[c.axis], c.command, c.survived, c.seeds, c.mean_velocity, c.mean_error,
                     c.rms_error, c.gait_match, c.foot_slip,
                     c.settle_cycles < 0 ? std::string("-") : fmt::format("{:.2f}", c.settle_cycles),
                     act ? fmt::format(" {:>7.4f}", c.action_rms) : "",
                     c.pass ? "pass" : "FAIL: " + c.why);
    passed += c.pass;
  }
  bool any_combined = false;
  for (const auto& c : t.cells) {
    if (c.case_name != "combined") continue;
    if (!any_combined) o += "\ncombined command, every axis (mean over seeds; command in brackets):\n";
    any_combined = true;
    o += fmt::format("{:<8} {:<9} vx {:>6.3f} [{:.2f}]  vy {:>6.3f} [{:.2f}]  wz {:>6.3f} [{:.2f}]\n",
                     c.robot, c.gait, c.mean3[0], c.command3[0], c.mean3[1], c.command3[1],
                     c.mean3[2], c.command3[2]);
  }
  o += fmt::format("\n{}/{} cells pass; {:.0f} s simulated in {:.0f} s wall ({:.1f}x real time)\n",
                   passed, t.cells.size(), t.sim_s, t.wall_s, t.wall_s > 0 ? t.sim_s / t.wall_s : 0.0);
  return o;
}

proto::EvalTable TableMessage(const TableResult& t, const proto::EvalConfig& config) {
  auto num = [](double v) { return json::Significant(v, 5); };
  auto rms = [&](double v) { return v < 0 ? json::Null() : json::NumberOrNull(num(v)); };
  proto::EvalTable out;
  out.set_controller(config.controller());
  out.set_seeds(config.seeds());
  out.set_duration_s(config.duration());
  out.set_randomize(config.randomize());
  out.set_wall_s(num(t.wall_s));
  out.set_sim_s(num(t.sim_s));
  out.set_first_seed(static_cast<double>(config.seed()));
  out.set_model(t.model);
  out.set_action_noise(config.action_noise());
  out.set_hold_probability(config.hold_probability());
  if (config.controller() == "policy") {
    out.set_sampler(config.sampler());
    out.set_steps(config.steps());
    out.set_warm_start_steps(config.warm_start_steps());
  }
  for (const auto& c : t.cells) {
    proto::EvalCell* cell = out.add_cells();
    cell->set_robot(c.robot);
    cell->set_gait(c.gait);
    cell->set_case_(c.case_name);
    cell->set_axis(c.axis);
    cell->set_command(num(c.command));
    cell->set_slope_deg(num(c.slope_deg));
    for (int a = 0; a < 3; ++a) {
      cell->add_command_xyz(num(c.command3[a]));
      cell->add_mean_velocity_xyz(num(c.mean3[a]));
    }
    cell->set_seeds(c.seeds);
    cell->set_survived(c.survived);
    cell->set_mean_velocity(num(c.mean_velocity));
    cell->set_mean_error(num(c.mean_error));
    cell->set_worst_error(num(c.worst_error));
    cell->set_rms_error(num(c.rms_error));
    cell->set_gait_match(num(c.gait_match));
    cell->set_gait_match_min(num(c.gait_match_min));
    cell->set_foot_slip(num(c.foot_slip));
    cell->set_settle_cycles(num(c.settle_cycles));
    *cell->mutable_action_rms() = rms(c.action_rms);
    cell->set_pass(c.pass);
    cell->set_why(c.why);
    for (const auto& e : c.episodes) {
      proto::EvalEpisode* ep = cell->add_episodes();
      ep->set_seed(static_cast<double>(e.seed));
      ep->set_ground_friction(num(e.ground_friction));
      ep->set_joint_friction(num(e.joint_friction));
      ep->set_added_base_mass(num(e.added_base_mass));
      ep->set_survived(e.survived);
      ep->set_fall(e.fall_reason);
      ep->set_mean_velocity(num(e.mean_velocity));
      ep->set_gait_match(num(e.gait_match));
      *ep->mutable_action_rms() = rms(e.action_rms);
    }
  }
  return out;
}

std::string TableJson(const TableResult& t, const proto::EvalConfig& config) {
  return json::Print(TableMessage(t, config)) + "\n";
}

}  // namespace morphd::eval
