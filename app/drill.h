// `morphd drill` (issue 19): the fleet's failure drill on one machine. A fleet of policy
// server replicas, each a separate `morphd-server` process on its own loopback address
// (127.0.0.1, .2, .3 ...) with the same ports, as pods are; a farm of simulated robots
// (sim/farm/farm.h, real time) walking through their real daemons against the fleet's name,
// which a hosts-format file maps to every replica (session.hosts_file, as a headless Service's
// DNS name on Kubernetes); then, while they walk:
//   kill     the replica serving the most robots gets SIGKILL (a lost pod or node);
//   restart  it is started again at restart_at_s and must say ready on /readyz;
//   drain    the replica serving the most robots then gets SIGTERM (a rolling update), must
//            exit by itself; replace: it is started again (the update's new pod).
// Per event and robot: whether the robot was on the target, the time from the signal to its
// first in-time answer from another replica, the ticks without an answer; per robot: ticks
// held by the safety watchdog, crouches, falls. The drill passes when no robot falls, every
// event moved at least one robot, each within failover_bound_s, and every replica came back.
//
// Blocking; owns its child processes (killed on every way out) and a temporary directory.
#pragma once

#include <string>
#include <vector>

#include "proto/cli.h"
#include "proto/farm.pb.h"
#include "proto/results.pb.h"

namespace morphd::app {

// Runs the drill. Throws ConfigError for a bad config, std::runtime_error when a replica does
// not start (the message carries the tail of its log).
proto::DrillResult RunDrill(const proto::DrillConfig& config);
// The table printed by the verb.
std::string DrillSummary(const proto::DrillResult& result);

std::vector<cli::Verb> DrillVerbs();

}  // namespace morphd::app
