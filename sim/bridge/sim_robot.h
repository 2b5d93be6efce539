// A simulated robot behind its real robot's wire: a sim::World (Simbody) stepped in real time
// that answers UDP exactly as the hardware's low-level controller does, so `morphd-robot`
// drives it with the code path it uses on hardware:
//   go1:    Unitree low-level UDP, LowCmd (614 bytes, SDK checksum) in, LowState out in the
//           firmware variant SimRobotOptions.go1_state names (807 bytes with the SDK's XOR
//           checksum, free-dog-sdk's; 820 bytes with a plain checksum, SDK 3.8.6's; or the
//           other two combinations), one state per command (clients/go1_wire.h); its tick
//           counts milliseconds (clients/README.md says why);
//   stoch5: morphd's Stoch 5 UDP layout (clients/stoch5_wire.h).
// Each command sets the absolute joint targets and PD gains (kp, kd per joint) that the world's
// PD holds from the next 20 ms control step on (World::StepAbsolute, World::SetPdGains); the
// state answered is the latest step's. Until the first command the robot holds its default
// posture with the description's gains (as if its own controller had stood it up), or, with
// `start_lying`, lies limp (zero stiffness, the description's damping) the way a Go1 in
// low-level mode lies before a program stands it up; commands
// whose gains are all zero (a link probing for the state) are answered but not applied until
// then. With `stream_to` set it also sends its state unasked at `stream_hz` to that address,
// the way a robot streams to a listener (what `morphd-robot --probe` hears).
// Not thread-safe apart from stats() and RequestStop(); Run() on one thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "proto/robot.pb.h"

namespace morphd::sim {

struct SimRobotOptions {
  std::string wire = "go1";          // go1 | stoch5
  std::string bind_host = "127.0.0.1";
  uint16_t port = 8007;              // UDP port the simulated controller listens on
  double duration_s = 0;             // wall seconds to run, 0 = until RequestStop()
  double slope_deg = 0;              // terrain incline
  uint64_t seed = 0;
  double status_every_s = 1.0;       // one status line this often (0 = never)
  bool start_lying = false;          // limp until the first command (else held standing)
  std::string go1_state = "807-xor";  // go1 only: LowState variant (clients/go1_wire.h names)
  std::string stream_to;             // "host:port": also stream states there unasked ("" = no)
  double stream_hz = 500;            // rate of that stream
};

struct SimRobotStats {
  double sim_time = 0;              // s simulated
  double wall_time = 0;             // s of running
  double base_height = 0;           // m, now
  double min_height = 1e9;          // m, lowest trunk height after the first command
  double engage_height = 0;         // m, trunk height when the first command arrived
  double max_tilt = 0;              // rad, largest |roll| or |pitch| so far
  double x = 0, y = 0;              // m, trunk position in the world now
  double start_x = 0;               // m, trunk x at the first command
  double vx_body = 0;               // m/s, forward velocity now (ground truth)
  bool engaged = false;             // a command with non-zero gains has arrived
  bool fallen = false;              // ever fallen this run (sticky; a lying start is one)
  std::string fall_reason;
  uint64_t commands = 0, bad_packets = 0, steps = 0;
  double max_kp = 0;                // N m/rad, largest stiffness of the last command
};

class SimRobot {
 public:
  // Throws std::invalid_argument / ConfigError on a bad robot or wire, std::runtime_error
  // when the port cannot be bound.
  SimRobot(const SimRobotOptions& options, const proto::RobotDescription& robot);
  ~SimRobot();
  void Run();
  void RequestStop() { stop_ = true; }
  SimRobotStats stats() const;
  uint16_t port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  SimRobotStats stats_;  // guarded by mu_
};

}  // namespace morphd::sim
