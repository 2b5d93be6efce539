#include "proto/cli.h"
#include "sim/experts/collector.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "proto/dataset_file.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "sim/eval/labelled_execution.h"
#include "sim/eval/policy_controller.h"
#include "sim/eval/runner.h"
#include "sim/experts/expert_controller.h"
#include "sim/world/world.h"

namespace morphd::experts {
namespace {

std::vector<std::string> Split(const std::string& s) { return cli::SplitList(s); }

uint64_t Mix(uint64_t x) {  // splitmix64
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

struct Cell {
  std::string robot;
  uint32_t robot_index = 0;
  Gait gait = Gait::kTrot;
  proto::RobotDescription description;
  int64_t wanted = 0;     // samples still to collect
  int64_t in_flight = 0;  // samples of episodes running now (upper bound)
  int64_t have = 0;       // samples in the file
  int empty_episodes = 0; // consecutive episodes that gave no sample (a broken expert)
};

}  // namespace

CollectStats Collect(const proto::CollectConfig& config, const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  auto log = log::Get("collect");
  if (config.samples() <= 0) throw ConfigError("--samples must be > 0");
  if (config.episode_s() < 1.0) throw ConfigError("--episode_s must be >= 1");
  if (config.flat_fraction() < 0 || config.flat_fraction() > 1)
    throw ConfigError("--flat_fraction must be in [0, 1]");
  if (config.max_slope() < 0 || config.max_slope() > 30)
    throw ConfigError("--max_slope must be in [0, 30] degrees");
  if (config.min_slope() < 0 || config.min_slope() > config.max_slope())
    throw ConfigError("--min_slope must be in [0, --max_slope]");
  if (config.downhill_fraction() < 0 || config.downhill_fraction() > 1)
    throw ConfigError("--downhill_fraction must be in [0, 1]");
  std::vector<int> axes;  // indices into the command's velocity (vx, vy, wz)
  for (const auto& a : Split(config.axes())) {
    const int i = a == "vx" ? 0 : a == "vy" ? 1 : a == "wz" ? 2 : -1;
    if (i < 0) throw ConfigError("--axes: unknown axis '" + a + "' (vx, vy, wz)");
    if (std::find(axes.begin(), axes.end(), i) != axes.end())
      throw ConfigError("--axes: '" + a + "' named twice");
    axes.push_back(i);
  }
  if (axes.empty()) throw ConfigError("--axes is empty");
  proto::ExpertConfig expert_config = DefaultExpertConfig();
  // A file is merged over the built-in config (its overrides apply after the built-in ones).
  if (!config.expert_config().empty()) LoadTextProtoFile(config.expert_config(), &expert_config);
  if (config.description_gains()) expert_config.set_description_gains(true);

  // Cells (robot x gait) and their targets.
  const auto all_robots = sim::RobotNames();
  const auto robots = Split(config.robots());
  const auto gaits = Split(config.gaits());
  if (robots.empty()) throw ConfigError("--robots is empty");
  if (gaits.empty()) throw ConfigError("--gaits is empty");
  std::vector<Cell> cells;
  for (const auto& r : robots) {
    const auto it = std::find(all_robots.begin(), all_robots.end(), r);
    if (it == all_robots.end()) throw ConfigError("--robots: unknown robot '" + r + "'");
    const proto::RobotDescription d = sim::LoadRobot(r);
    const int64_t per_gait = config.samples() / static_cast<int64_t>(gaits.size());
    for (size_t g = 0; g < gaits.size(); ++g) {
      const auto gait = GaitFromName(gaits[g]);
      if (!gait) throw ConfigError("--gaits: unknown gait '" + gaits[g] + "'");
      Cell c;
      c.robot = r;
      c.robot_index = static_cast<uint32_t>(it - all_robots.begin());
      c.gait = *gait;
      c.description = d;
      // The remainder of an uneven split goes to the first gaits.
      c.wanted = per_gait + (static_cast<int64_t>(g) < config.samples() % static_cast<int64_t>(gaits.size()));
      cells.push_back(c);
    }
  }

  // Cells whose expert runs other PD gains than the description's: their targets assume those.
  std::string scaled;
  for (const auto& c : cells)
    for (double slope : {0.0, config.max_slope()}) {
      if (slope > 0 && config.flat_fraction() >= 1) continue;
      const double s = ResolveParams(expert_config, c.robot, c.gait, slope).kp_scale();
      if (s != 1.0)
        scaled += fmt::format("{}{} {} {} (kp x{:.2f})", scaled.empty() ? "" : ", ", c.robot,
                              GaitName(c.gait), slope > 0 ? "slope" : "flat", s);
    }
  if (!scaled.empty() && !expert_config.gain_equivalent_targets())
    log->warn("the expert scales the PD gains in {}: those samples' targets assume the scaled "
              "gains, which a policy run at the description's gains does not get "
              "(--description_gains avoids it)", scaled);

  std::ostringstream desc;
  desc << "morphd collect: expert " << config.robots() << " x " << config.gaits() << ", "
       << config.samples() << " samples/robot, episodes " << config.episode_s()
       << " s, flat fraction " << config.flat_fraction() << ", slopes " << config.min_slope() << "-" << config.max_slope()
       << " deg (" << config.downhill_fraction() << " of them down), axes " << config.axes()
       << ", randomize " << (config.randomize() ? "on" : "off")
       << (expert_config.description_gains() ? ", description gains" : "")
       << (expert_config.gain_equivalent_targets() ? ", gain-equivalent targets" : "")
       << (config.action_noise() > 0 ? fmt::format(", action noise {} rad", config.action_noise()) : "")
       << (config.hold_probability() > 0 ? fmt::format(", holds {}", config.hold_probability()) : "")
       << (config.learner_model().empty() ? ""
                                          : fmt::format(", DAgger {} x {}", config.learner_fraction(),
                                                        config.learner_model()));
  dataset::Writer writer(config.out(), dataset::Writer::Mode::kCreateOrAppend, desc.str(),
                         config.chunk_samples());
  CollectStats stats;
  stats.existing = writer.existing().n_samples;
  for (auto& c : cells) {
    auto it = writer.existing().counts.find({c.robot, static_cast<uint32_t>(c.gait)});
    c.have = it == writer.existing().counts.end() ? 0 : static_cast<int64_t>(it->second);
    c.wanted = std::max<int64_t>(0, c.wanted - c.have);
  }
  int64_t total_wanted = 0;
  for (const auto& c : cells) total_wanted += c.wanted;
  if (stats.existing > 0)
    log->info("{}: {} samples already there; collecting {} more", config.out(), stats.existing,
              total_wanted);

  std::mutex mu;  // guards cells, writer, stats, episode counter
  uint64_t episode_counter = stats.existing;  // distinct seeds across resumed runs
  std::atomic<uint64_t> done{0};
  std::exception_ptr failure;
  const int ticks_per_episode = static_cast<int>(std::lround(config.episode_s() / 0.02));

  // What the world executes while the expert labels: DART noise, held ticks, DAgger.
  eval::ExecutionOptions exec;
  exec.noise_std = config.action_noise();
  exec.hold_probability = config.hold_probability();
  exec.learner_fraction = config.learner_model().empty() ? 0.0 : config.learner_fraction();
  exec.seed = config.seed();
  std::shared_ptr<const models::Policy> learner;
  eval::PolicyControllerOptions learner_options;
  if (!config.learner_model().empty()) {
    learner_options.model_path = config.learner_model();
    learner_options.sampler = eval::SamplerFromName(config.learner_sampler());
    learner_options.steps = config.learner_steps();
    learner = eval::LoadPolicyForEval(learner_options);
    log->info("DAgger: {} of the ticks execute {} ({} {} steps), the expert labels every tick",
              config.learner_fraction(), learner->identity(), config.learner_sampler(),
              config.learner_steps());
  }
  // Validates the options once, before any worker starts.
  eval::LabelledExecution(std::make_unique<ExpertController>(expert_config),
                          learner ? std::make_unique<eval::PolicyController>(learner, learner_options)
                                  : nullptr,
                          exec);

  auto worker = [&](int id) {
    try {
      std::unique_ptr<sim::World> world;
      eval::LabelledExecution expert(
          std::make_unique<ExpertController>(expert_config),
          learner ? std::make_unique<eval::PolicyController>(learner, learner_options) : nullptr,
          exec);
      while (true) {
        // Pick the cell that most needs samples.
        Cell* cell = nullptr;
        uint64_t episode = 0;
        {
          std::lock_guard<std::mutex> lock(mu);
          if (failure) return;
          int64_t best = 0;
          for (auto& c : cells) {
            const int64_t need = c.wanted - c.in_flight;
            if (need > best) {
              best = need;
              cell = &c;
            }
          }
          if (!cell) return;
          cell->in_flight += ticks_per_episode;
          episode = episode_counter++;
        }
        // The episode: seeded terrain, command, randomisation.
        const uint64_t seed = Mix(config.seed() * 0x100000001B3ull + episode);
        std::mt19937_64 rng(seed);
        std::uniform_real_distribution<double> U(0.0, 1.0);
        eval::EpisodeSpec spec;
        spec.world.robot = cell->description;
        spec.world.seed = seed;
        spec.world.randomize = config.randomize();
        spec.world.slope_deg =
            U(rng) < config.flat_fraction()
                ? 0.0
                : config.min_slope() + U(rng) * (config.max_slope() - config.min_slope());
        if (spec.world.slope_deg > 0 && U(rng) < config.downhill_fraction())
          spec.world.slope_deg = -spec.world.slope_deg;
        spec.duration_s = config.episode_s();
        spec.keep_ticks = false;
        eval::CommandSegment seg;
        seg.command.gait = cell->gait;
        seg.command.theta = GaitTheta(cell->gait);
        const int n_axes = static_cast<int>(axes.size());
        const int axis = axes[static_cast<int>(U(rng) * n_axes) % n_axes];
        const double v = axis == 0 ? config.vx_min() + U(rng) * (config.vx_max() - config.vx_min())
                         : axis == 1 ? (2 * U(rng) - 1) * config.vy_max()
                                     : (2 * U(rng) - 1) * config.wz_max();
        seg.command.velocity[axis] = static_cast<float>(v);
        seg.gait_frequency =
            ResolveParams(expert_config, cell->robot, cell->gait, spec.world.slope_deg).frequency();
        spec.commands.push_back(seg);
        if (!world) world = std::make_unique<sim::World>(spec.world);

        std::vector<dataset::Sample> samples;
        samples.reserve(ticks_per_episode);
        const eval::EpisodeResult res = eval::RunEpisode(
            *world, expert, spec,
            [&](const sim::SensorReading&, const obs::PolicyInput& in, const eval::Command&,
                const obs::Action&, int step) {
              dataset::Sample s;
              s.input = in;
              s.action = expert.label();  // the clean expert action, whatever was executed
              s.robot = cell->robot;
              s.robot_index = cell->robot_index;
              s.gait = static_cast<uint32_t>(cell->gait);
              s.slope_deg = static_cast<float>(spec.world.slope_deg);
              s.episode_seed = seed;
              s.step = static_cast<uint32_t>(step);
              samples.push_back(s);
              return true;
            });
        const bool fell = !res.metrics.survived;
        if (fell) {
          const size_t drop = static_cast<size_t>(config.drop_before_fall_s() / 0.02);
          samples.resize(samples.size() > drop ? samples.size() - drop : 0);
        }
        {
          std::lock_guard<std::mutex> lock(mu);
          cell->in_flight -= ticks_per_episode;
          const int64_t keep = std::min<int64_t>(cell->wanted, static_cast<int64_t>(samples.size()));
          for (int64_t i = 0; i < keep; ++i) writer.Add(samples[i]);
          cell->wanted -= keep;
          cell->empty_episodes = samples.empty() ? cell->empty_episodes + 1 : 0;
          if (cell->empty_episodes >= 20 && !failure)
            failure = std::make_exception_ptr(std::runtime_error(
                "collect: 20 episodes in a row of " + cell->robot + " " +
                std::string(GaitName(cell->gait)) + " fell before giving a sample (last: " +
                res.fall_reason + "); the expert does not work there"));
          cell->have += keep;
          stats.samples += keep;
          stats.episodes += 1;
          stats.falls += fell;
          done += keep;
          if (fell)
            log->debug("worker {}: {} {} slope {:.1f} fell at {:.1f} s ({})", id, cell->robot,
                       GaitName(cell->gait), spec.world.slope_deg, res.metrics.fall_time,
                       res.fall_reason);
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!failure) failure = std::current_exception();
    }
  };

  int n_workers = config.workers() > 0 ? config.workers()
                                       : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> threads;
  for (int i = 0; i < n_workers; ++i) threads.emplace_back(worker, i);
  // Progress from this thread while the workers run.
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::atomic<bool> finished{false};
  std::thread reporter([&] {
    while (!finished) {
      if (progress) progress(done.load(), static_cast<uint64_t>(total_wanted), elapsed());
      for (int i = 0; i < 10 && !finished; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  for (auto& t : threads) t.join();
  finished = true;
  reporter.join();
  if (progress) progress(done.load(), static_cast<uint64_t>(total_wanted), elapsed());
  if (failure) std::rethrow_exception(failure);
  writer.Close();
  stats.wall_s = elapsed();
  stats.samples_per_s = stats.wall_s > 0 ? stats.samples / stats.wall_s : 0;
  for (const auto& c : cells) stats.per_cell[c.robot + "/" + std::string(GaitName(c.gait))] = c.have;
  return stats;
}

}  // namespace morphd::experts
