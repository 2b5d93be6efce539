#include "sim/world/realtime_runner.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace morphd::sim {

RealTimeRunner::RealTimeRunner(World* world, double speed) : world_(world), speed_(speed) {
  if (world == nullptr) throw std::invalid_argument("RealTimeRunner: world is null");
  if (!(speed > 0 && speed <= 100)) throw std::invalid_argument("RealTimeRunner: speed must be in (0, 100]");
}

RealTimeStats RealTimeRunner::Run(double seconds, const Controller& controller,
                                  const Observer& observer, bool stop_on_fall) {
  using Clock = std::chrono::steady_clock;
  stop_.store(false);
  RealTimeStats st;
  const auto period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(world_->control_dt() / speed_));
  const double t_start = world_->reading().time;
  const int64_t n_ticks = static_cast<int64_t>(std::llround(seconds / world_->control_dt()));
  const auto start = Clock::now();
  auto deadline = start;  // when the current tick is due
  double total_tick = 0;
  for (int64_t k = 0; k < n_ticks && !stop_.load(); ++k) {
    std::this_thread::sleep_until(deadline);
    const auto begin = Clock::now();
    st.max_late_s = std::max(st.max_late_s, std::chrono::duration<double>(begin - deadline).count());
    const SensorReading& r = world_->Step(controller(world_->reading()));
    if (observer) observer(r);
    const auto end = Clock::now();
    const double tick = std::chrono::duration<double>(end - begin).count();
    total_tick += tick;
    st.max_tick_s = std::max(st.max_tick_s, tick);
    ++st.ticks;
    deadline += period;
    if (end > deadline) {
      ++st.overruns;
      // Back onto the schedule: the next deadline still in the future.
      const int64_t behind = (end - deadline) / period;
      deadline += behind * period;
      st.skipped += behind;
      if (end > deadline) {
        deadline += period;
        ++st.skipped;
      }
    }
    if (stop_on_fall && r.fallen) break;
  }
  st.wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  st.sim_s = world_->reading().time - t_start;
  st.mean_tick_s = st.ticks > 0 ? total_tick / st.ticks : 0;
  return st;
}

}  // namespace morphd::sim
