// The one interface every robot backend implements (Go1 over Unitree's low-level UDP, Stoch 5
// over its UDP link, and through them the simulated robots of sim/bridge/). The daemon's 50 Hz
// loop reads the latest state and writes joint commands; a backend relays them to the robot at
// its own inner rate (Go1: 500 Hz) on its own thread.
//
// Thread-safety: ReadState and WriteCommand may be called from one control thread while the
// backend's inner thread runs; Start/Stop from the owner only.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "clients/safety.h"
#include "proto/robot.h"

namespace morphd::clients {

// The robot's latest measured state, in morphd's joint order and units.
struct RobotState {
  double receive_time_s = 0;                 // monotonic, when the packet arrived
  std::array<float, 4> quaternion{1, 0, 0, 0};  // w, x, y, z, trunk in world
  std::array<float, 3> gyro{};               // rad/s, trunk frame
  std::array<float, 3> rpy{};                // rad
  JointArray q{}, dq{};                      // rad, rad/s
  JointArray tau{};                          // N m, estimated
  std::array<float, 4> foot_force{};         // sensor units, legs FL, FR, RL, RR
  uint64_t robot_clock = 0;                  // the robot's own counter, raw (Go1 tick, Stoch 5 us)
  uint64_t packets = 0;                      // state packets accepted so far
};

struct LinkCounters {
  uint64_t sent = 0;           // command packets sent
  uint64_t received = 0;       // state packets accepted
  uint64_t bad_packets = 0;    // dropped: size, head, checksum
  uint64_t send_errors = 0;
};

class RobotBackend {
 public:
  virtual ~RobotBackend() = default;
  virtual std::string name() const = 0;
  // Opens the link and starts the inner loop. Throws std::runtime_error naming what failed.
  virtual void Start() = 0;
  virtual void Stop() = 0;
  // Copies the latest state; false when none has arrived within the state timeout.
  virtual bool ReadState(RobotState* out) = 0;
  // Sets the command the inner loop relays from now on.
  virtual void WriteCommand(const JointCommand& cmd) = 0;
  virtual LinkCounters counters() const = 0;
  // Non-empty once the link refuses the robot (its state packets never decode, e.g. an unknown
  // firmware variant): says why. The daemon then leaves the motors in damping and stops.
  virtual std::string link_error() const { return ""; }
  // The state format the link speaks or detected ("" while not yet known).
  virtual std::string state_variant() const { return ""; }
};

}  // namespace morphd::clients
