// The controller-agnostic episode runner: resets a World, then at every 50 Hz tick builds the
// policy input (proto/observation.h HistoryBuilder, the robot profile, the commands), asks the
// Controller for an action, logs a TickRecord and steps the World. The expert, the learned
// policy and the collector all run episodes through here, so they see identical observations.
// Not thread-safe: one runner call per World (use one World per thread).
#pragma once

#include <functional>
#include <optional>
#include <vector>

#include "sim/eval/controller.h"
#include "sim/eval/metrics.h"
#include "sim/world/world.h"

namespace morphd::eval {

struct CommandSegment {
  double start_s = 0;            // s, this command applies from here on
  Command command;
  double gait_frequency = 3.0;   // Hz, of this gait's reference schedule (metrics)
};

struct EpisodeSpec {
  sim::EpisodeConfig world;             // robot, slope, seed, randomisation
  double duration_s = 20.0;             // s simulated (stops early on a fall)
  std::vector<CommandSegment> commands; // at least one, sorted by start_s (first at 0)
  MetricsOptions metrics;
  bool keep_ticks = true;               // keep the per-tick log in the result
};

struct EpisodeResult {
  EpisodeMetrics metrics;
  std::vector<TickRecord> ticks;        // empty unless keep_ticks
  sim::DomainRandomization randomization;
  std::string fall_reason;
  double wall_s = 0;                    // s of wall-clock time the episode took
  int n_ticks = 0;
  double action_rms = -1;               // Controller::action_error_rms() at the end, -1 if none
};

// Called at each tick after the controller acted, before the world steps: the reading the action
// was computed from, the policy input, the command, the action, and the tick index. Return false
// to stop the episode.
using TickCallback = std::function<bool(const sim::SensorReading&, const obs::PolicyInput&,
                                        const Command&, const obs::Action&, int)>;

// Runs one episode. Throws std::invalid_argument for an empty command list; simulator errors
// propagate.
EpisodeResult RunEpisode(sim::World& world, Controller& controller, const EpisodeSpec& spec,
                         const TickCallback& on_tick = {});

}  // namespace morphd::eval
