// `morphd-robot --probe`: the first command a user with a real robot runs. Listens on
// link.local_port for the robot's state packets WITHOUT SENDING ANYTHING, decodes them with the
// link's codec (Go1: the LowState variant detected, or the one link.go1_state names), and
// reports the layout and checksum rule, the packet rate, the robot's clock rate, the IMU, every
// joint and the fields beyond them. Thread-compatible; blocks for the listening time.
#pragma once

#include <string>

#include "proto/client.pb.h"

namespace morphd::clients {

struct ProbeOptions {
  double listen_s = 2.0;  // s of listening after the first packet
  double wait_s = 5.0;    // s to wait for a first packet
  std::string bind_host = "0.0.0.0";
};

// Fills `report` (several lines, ending in a newline) and returns 0 when state packets decoded,
// 1 when none arrived or none decoded (the report says which, and what was wrong). Throws
// ConfigError on a bad config (robot, link.go1_state, link.local_port 0), std::runtime_error
// when the port cannot be bound.
int RunProbe(const proto::RobotDaemonConfig& config, const ProbeOptions& options,
             std::string* report);

}  // namespace morphd::clients
