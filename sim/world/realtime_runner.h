// Real-time paced driving of a World, for the client farm and anything that must look like a
// robot on a wall clock: one control tick (controller + World::Step) per period of the
// monotonic clock (std::chrono::steady_clock), deadlines on an absolute schedule (tick k is due
// at start + k period / speed, so sleeps do not accumulate drift), never catching up by bursts:
// a tick that ends past the next deadline is an overrun; the schedule then skips to the next
// future deadline and counts the skipped periods. The simulated time then lags the wall clock by
// skipped x period (reported), as a robot's controller that missed those ticks would.
//
// Thread-safety: Run() blocks the calling thread; stop() may be called from any thread.
// The World and the controller are used only on the calling thread.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>

#include "proto/observation.h"
#include "sim/world/world.h"

namespace morphd::sim {

struct RealTimeStats {
  int64_t ticks = 0;          // control ticks run
  int64_t overruns = 0;       // ticks that ended after the next tick's deadline
  int64_t skipped = 0;        // periods dropped to get back onto the schedule
  double max_tick_s = 0;      // s, longest controller + Step
  double mean_tick_s = 0;     // s
  double max_late_s = 0;      // s, worst lateness of a tick's start against its deadline
  double wall_s = 0;          // s, wall time of the run
  double sim_s = 0;           // s, simulated time advanced
};

class RealTimeRunner {
 public:
  // Decides the action at each tick from the latest reading.
  using Controller = std::function<obs::Action(const SensorReading&)>;
  // Called after every tick with the new reading (e.g. to publish it); may be empty.
  using Observer = std::function<void(const SensorReading&)>;

  // `speed`: wall clock rate multiple (1 = real time, 2 = twice as fast). The World must
  // outlive the runner. Throws std::invalid_argument on speed outside (0, 100].
  explicit RealTimeRunner(World* world, double speed = 1.0);

  // Runs ticks until `seconds` of simulated time have passed, stop() is called, or the robot
  // has fallen when `stop_on_fall`. Returns the timing statistics.
  RealTimeStats Run(double seconds, const Controller& controller, const Observer& observer = {},
                    bool stop_on_fall = false);
  void stop() { stop_.store(true); }

 private:
  World* world_;
  double speed_;
  std::atomic<bool> stop_{false};
};

}  // namespace morphd::sim
