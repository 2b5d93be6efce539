// One farm robot's simulated world behind the daemon's backend interface (clients/backend.h):
// a sim::World stepped in inner steps of `step_s` with the PD targets and gains of the daemon's
// latest joint command, as sim/bridge's SimRobot applies a decoded command packet.
//
// Kept in its own library, apart from the server code, and shows no Eigen type: the build now
// compiles every file with the same instruction set (top-level CMakeLists.txt), so the rule it
// was written for (no SensorReading across AVX and non-AVX files) no longer bites, but the
// farm's code stays free of the simulator's types all the same.
//
// Thread-safety: ReadState/WriteCommand (the daemon's thread) and Step (the world's thread) may
// run concurrently; FillTick and the accessors are safe from any thread.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "clients/backend.h"
#include "proto/robot.pb.h"
#include "sim/eval/metrics.h"

namespace morphd::farm {

// sim::LoadRobot / sim::RobotNames (sim/world/world.h), for code that must not include it.
proto::RobotDescription LoadFarmRobot(const std::string& name);
std::vector<std::string> FarmRobotNames();

class FarmWorld : public clients::RobotBackend {
 public:
  // Builds the world (robot at its default posture, holding it with the description's gains
  // until the first command). Throws std::invalid_argument for a bad description or options.
  FarmWorld(const proto::RobotDescription& robot, double slope_deg, bool randomize,
            uint64_t seed, double step_s, std::string name);
  ~FarmWorld() override;

  std::string name() const override { return name_; }
  void Start() override {}
  void Stop() override {}
  bool ReadState(clients::RobotState* out) override;
  void WriteCommand(const clients::JointCommand& cmd) override;
  clients::LinkCounters counters() const override;

  // One inner step (step_s of simulated time) with the latest command.
  void Step();
  double sim_time() const;  // s
  // Fills the measured part of a 50 Hz log entry from the latest state (time, velocities,
  // attitude, position, height, contacts, foot slip against the previous call over `dt`,
  // fallen). Returns true when this call saw a new fall (reason in *fall_reason).
  bool FillTick(eval::TickRecord* t, double dt, std::string* fall_reason);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string name_;
};

}  // namespace morphd::farm
