// The evaluation table of `morphd eval`: robot x gait x case (flat, slope, downhill, lateral,
// yaw, combined, transition), each cell a number of randomised seeds, run in parallel worker threads with one
// World and one controller per worker. Reused for the learned policy (pass another factory).
// Thread-safety: EvaluateTable is called from one thread; the factory is called from workers.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "proto/expert.pb.h"
#include "proto/results.pb.h"
#include "sim/eval/controller.h"

namespace morphd::eval {

// Makes a fresh controller for one worker thread.
using ControllerFactory = std::function<std::unique_ptr<Controller>()>;
// Reference gait frequency (Hz) for a robot, gait and slope (deg): the schedule the gait match
// compares with when the controller has no clock of its own, and the settle time's cycle.
using FrequencyFn = std::function<double(const std::string& robot, Gait gait, double slope_deg)>;

// One episode of a cell: its seed, the randomisation it drew and what it did.
struct EpisodeSummary {
  uint64_t seed = 0;
  double ground_friction = 0;   // static coefficient
  double joint_friction = 0;    // N m
  double added_base_mass = 0;   // kg
  bool survived = false;
  std::string fall_reason;      // empty when it survived
  double mean_velocity = 0;     // steady-part mean on the cell's axis
  double gait_match = 0;
  double action_rms = -1;       // rad, --action_error only
};

struct CellResult {
  std::string robot, gait, case_name;  // gait "sequence" for the transition case
  int axis = 0;                // commanded axis: 0 vx, 1 vy, 2 wz
  double command = 0;          // its value (m/s or rad/s)
  std::array<double, 3> command3{};  // the whole command (vx, vy, wz): combined sets all three
  std::array<double, 3> mean3{};     // mean over seeds of the steady-part mean on each axis
  double slope_deg = 0;        // < 0: downhill
  int seeds = 0, survived = 0;
  double mean_velocity = 0;    // mean over seeds of the steady-part mean on `axis`
  double mean_error = 0;       // mean_velocity - command
  double worst_error = 0;      // largest |seed mean - command|
  double rms_error = 0;        // mean over seeds of the per-seed RMS on `axis`
  double gait_match = 0;       // mean over seeds
  double gait_match_min = 0;   // worst seed
  double foot_slip = 0;        // m/s, mean over seeds
  double settle_cycles = -1;   // transition case: mean over seeds and changes
  double action_rms = -1;      // --action_error: mean over seeds of the policy's RMS action
                               // error against the shadow expert (rad); -1 when not measured
  double wall_s = 0;           // s of worker time in this cell
  bool pass = false;           // 100 % survival, |mean error| <= tolerance, match >= 0.85
  std::string why;             // what failed, when !pass
  std::vector<EpisodeSummary> episodes;  // in seed order
};

struct TableResult {
  std::vector<CellResult> cells;
  double wall_s = 0;
  double sim_s = 0;            // simulated seconds in total
  std::string model;           // the evaluated policy's identity, "" for the expert (the caller sets it)
};

TableResult EvaluateTable(const proto::EvalConfig& config, const ControllerFactory& factory,
                          const FrequencyFn& frequency);

std::string TableText(const TableResult& t, const proto::EvalConfig& config);
// The case column of the table: "slope15", "downhill15", else the case name.
std::string CaseLabel(const CellResult& c);
// The table as its result message (proto/results.proto EvalTable; figures to 5 significant
// digits) and as one line of JSON.
proto::EvalTable TableMessage(const TableResult& t, const proto::EvalConfig& config);
std::string TableJson(const TableResult& t, const proto::EvalConfig& config);

}  // namespace morphd::eval
