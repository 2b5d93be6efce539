// `morphd sim` and `morphd bench sim`.
#include "sim/world/cli.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "proto/json.h"
#include "proto/results.pb.h"
#include "proto/sim.pb.h"
#include "proto/textproto.h"
#include "sim/world/bench.h"
#include "sim/world/motions.h"
#include "sim/world/render.h"
#include "sim/world/world.h"

namespace morphd::sim {
namespace {

struct RunSummary {
  double seconds = 0, wall = 0;
  double height_min = 1e9, height_max = -1e9, tilt_max = 0;
  Eigen::Vector3d start = Eigen::Vector3d::Zero(), end = Eigen::Vector3d::Zero();
  bool fallen = false;
  std::string fall_reason;
  double fall_time = -1;
  double max_q_violation = 0;  // rad beyond the joint limits, worst
};

int RunSim(const std::vector<std::string>& args) {
  proto::SimRunConfig cfg;
  const cli::VerbUsage usage{"sim", "[flags]",
                             "  Simulates one robot standing or trotting open-loop and prints "
                             "what happened.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &cfg)) return *rc;
  try {
    EpisodeConfig ep;
    ep.robot = LoadRobot(cfg.robot());
    ep.slope_deg = cfg.slope();
    ep.seed = cfg.seed();
    ep.randomize = cfg.randomize();
    ep.options.physics_dt = cfg.physics_dt();
    ep.options.drop_height = cfg.drop_height();
    const auto motion = MotionFromName(cfg.motion());
    if (!motion) {
      std::fprintf(stderr, "morphd sim: --motion must be stand or trot, not '%s'\n",
                   cfg.motion().c_str());
      return 2;
    }
    World world(ep);
    if (cfg.push() > 0) {
      // A single push is expressed through the randomisation fields (fixed values).
      ep.fixed.push_magnitude = cfg.push();
      ep.fixed.push_duration = 0.2;
      ep.fixed.push_interval = 1.0;
      ep.randomize = false;
      world.Reset(ep);
    }
    RunSummary sum;
    sum.start = world.reading().base_pos_world;
    const int ticks = static_cast<int>(std::lround(cfg.seconds() / world.control_dt()));
    const JointArray lo = JointLower(ep.robot), hi = JointUpper(ep.robot);
    // Frames for --render: at t = 0 and evenly after, the last at the end.
    std::vector<Snapshot> frames;
    const int n_frames = cfg.frames();
    if (!cfg.render().empty() && (n_frames < 1 || n_frames > 64))
      throw ConfigError("--frames must be in [1, 64]");
    std::vector<int> frame_ticks;  // tick index after which a frame is taken
    for (int i = 1; i < n_frames; ++i)
      frame_ticks.push_back(static_cast<int>(std::lround(static_cast<double>(i) * ticks / (n_frames - 1))) - 1);
    if (!cfg.render().empty()) frames.push_back(TakeSnapshot(world));
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < ticks; ++k) {
      const auto& r = world.StepAbsolute(MotionTargets(*motion, world, k * world.control_dt()));
      if (cfg.trace()) {
        std::printf("t %.2f x %.4f z %.4f h %.4f rpy %.3f %.3f %.3f |", r.time, r.base_pos_world.x(),
                    r.base_pos_world.z(), r.base_height, r.rpy.x(), r.rpy.y(), r.rpy.z());
        for (int leg = 0; leg < 4; ++leg)
          std::printf(" %s%d f(%.1f %.1f %.1f) px %.4f", std::string(kLegNames[leg]).c_str(),
                      r.foot_contact[leg] ? 1 : 0, r.foot_force_world[leg].x(),
                      r.foot_force_world[leg].y(), r.foot_force_world[leg].z(),
                      r.foot_pos_world[leg].x());
        std::printf(" | dq");
        for (int j = 0; j < kNumJoints; ++j) std::printf(" %.3f", r.step.joint_pos_rel[j]);
        std::printf(" | tau");
        for (int j = 0; j < kNumJoints; ++j) std::printf(" %.1f", r.tau[j]);
        std::printf("\n");
      }
      sum.height_min = std::min(sum.height_min, r.base_height);
      sum.height_max = std::max(sum.height_max, r.base_height);
      const double tilt = std::acos(std::clamp(
          world.TerrainNormal().dot(r.base_quat.toRotationMatrix().col(2)), -1.0, 1.0));
      sum.tilt_max = std::max(sum.tilt_max, tilt);
      for (int j = 0; j < kNumJoints; ++j)
        sum.max_q_violation = std::max({sum.max_q_violation, r.q[j] - hi[j], lo[j] - r.q[j]});
      if (!cfg.render().empty() &&
          std::find(frame_ticks.begin(), frame_ticks.end(), k) != frame_ticks.end())
        frames.push_back(TakeSnapshot(world));
      if (r.fallen && !sum.fallen) {
        sum.fallen = true;
        sum.fall_reason = r.fall_reason;
        sum.fall_time = r.time;
      }
    }
    sum.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    sum.seconds = world.reading().time;
    sum.end = world.reading().base_pos_world;
    const auto& dr = world.randomization();
    auto num = [](double v) { return json::Significant(v, 6); };
    proto::SimRun out;
    out.set_robot(cfg.robot());
    out.set_slope_deg(num(cfg.slope()));
    out.set_motion(cfg.motion());
    out.set_seed(static_cast<double>(cfg.seed()));
    out.set_sim_seconds(num(sum.seconds));
    out.set_wall_seconds(num(sum.wall));
    out.set_real_time_factor(num(sum.seconds / sum.wall));
    out.set_height_min(num(sum.height_min));
    out.set_height_max(num(sum.height_max));
    out.set_tilt_max_rad(num(sum.tilt_max));
    for (int i = 0; i < 3; ++i) out.add_displacement_m(num((sum.end - sum.start)[i]));
    out.set_max_joint_limit_violation_rad(num(sum.max_q_violation));
    out.set_fallen(sum.fallen);
    out.set_fall_reason(sum.fall_reason);
    out.set_fall_time(num(sum.fall_time));
    proto::SimRandomization* rnd = out.mutable_randomization();
    rnd->set_ground_friction(num(dr.ground_friction));
    rnd->set_joint_friction(num(dr.joint_friction));
    rnd->set_restitution(num(dr.restitution));
    rnd->set_added_base_mass(num(dr.added_base_mass));
    for (int i = 0; i < 3; ++i) rnd->add_com_offset(num(dr.com_offset[i]));
    rnd->set_push_magnitude(num(dr.push_magnitude));
    rnd->set_push_duration(num(dr.push_duration));
    rnd->set_push_interval(num(dr.push_interval));
    const std::string js = json::Print(out);
    std::printf("%s\n", js.c_str());
    if (!cfg.json().empty()) {
      std::ofstream(cfg.json()) << js << "\n";
    }
    if (!cfg.render().empty()) {
      const Image img = RenderStrip(frames, cfg.slope(), ep.robot.profile().body_length());
      WritePng(img, cfg.render());
      std::fprintf(stderr, "morphd sim: wrote %s (%d frames, %dx%d px)\n", cfg.render().c_str(),
                   static_cast<int>(frames.size()), img.width, img.height);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd sim: %s\n", e.what());
    return 1;
  }
}

}  // namespace

std::vector<cli::Verb> SimVerbs() {
  return {{"sim", "simulate a robot standing or trotting (--render out.png draws it)", RunSim}};
}

std::vector<cli::Verb> SimBenches() {
  return {{"sim", "simulator real-time factor per robot (stand, trot), slope creep vs a 10x finer step",
           RunSimBench}};
}

}  // namespace morphd::sim
