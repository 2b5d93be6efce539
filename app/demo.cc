#include "app/demo.h"

#include <cmath>
#include <cstdio>
#include <exception>

#include "proto/cli.h"
#include "proto/cli.pb.h"
#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/server.pb.h"
#include "proto/textproto.h"
#include "server/cli.h"
#include "server/server.h"
#include "sim/eval/policy_controller.h"
#include "sim/eval/runner.h"
#include "sim/experts/expert_controller.h"
#include "loadgen/loadgen.h"
#include "sim/world/world.h"

namespace morphd::app {
namespace {

// One flat-ground trot episode at vx = 0.5 m/s; prints a row of the stage-1 table.
bool WalkRow(const std::string& robot, const std::string& label, eval::Controller& controller,
             double frequency, double seconds) {
  eval::EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot(robot);
  spec.world.slope_deg = 0;
  spec.world.seed = 1;
  spec.duration_s = seconds;
  spec.keep_ticks = false;
  eval::CommandSegment seg;
  seg.command.velocity = {0.5f, 0.f, 0.f};
  seg.command.gait = Gait::kTrot;
  seg.command.theta = GaitTheta(Gait::kTrot);
  seg.gait_frequency = frequency;
  spec.commands.push_back(seg);
  sim::World world(spec.world);
  const eval::EpisodeResult r = eval::RunEpisode(world, controller, spec);
  const auto& m = r.metrics;
  std::printf("  %-7s %-16s %-9s %-9.3f %-10.2f %-11.1f %s\n", robot.c_str(), label.c_str(),
              m.survived ? "yes" : "NO", m.mean_velocity[0], m.gait_match,
              r.wall_s > 0 ? m.duration / r.wall_s : 0.0,
              r.fall_reason.empty() ? "-" : r.fall_reason.c_str());
  return m.survived;
}

// Stage 1: each robot trots at 0.5 m/s in the Simbody world, under the expert controller that
// made the training data and, when a trained policy is shipped, under that policy (DDPM, all
// K denoising steps, seeing only what a robot's client sends the server).
bool WalkStage(const proto::DemoFlags& f, const std::shared_ptr<const models::Policy>& policy,
               const std::string& model_path) {
  std::printf("\n[1/2] simulator: each robot trots at vx = 0.5 m/s on flat ground for %.0f s "
              "(lockstep Simbody world, sim/world + sim/experts + sim/eval)\n",
              f.walk_seconds());
  if (model_path.empty())
    std::printf("  no trained policy found under models/policies/: expert only\n");
  std::printf("  %-7s %-16s %-9s %-9s %-10s %-11s %s\n", "robot", "controller", "survived",
              "mean vx", "gait match", "real time x", "fall");
  bool all_ok = true;
  for (const std::string& name : sim::RobotNames()) {
    experts::ExpertController expert;
    const double frequency = expert.Frequency(Gait::kTrot);
    all_ok = WalkRow(name, "expert", expert, frequency, f.walk_seconds()) && all_ok;
    if (model_path.empty()) continue;
    eval::PolicyControllerOptions o;
    o.model_path = model_path;
    eval::PolicyController learned(policy, o);
    all_ok = WalkRow(name, "policy " + learned.name(), learned, frequency, f.walk_seconds()) && all_ok;
  }
  return all_ok;
}

// Stage 2: the policy server batches the denoising of many robots; virtual robots speak the
// real wire protocol to it on 127.0.0.1 (open loop, 50 Hz each).
bool ServeStage(const proto::DemoFlags& f, proto::ServeConfig config,
                const std::shared_ptr<const models::Policy>& policy,
                const std::string& model_path) {
  std::printf("\n[2/2] policy server + %d virtual robots at 50 Hz for %.0f s on 127.0.0.1 "
              "(server/ + loadgen/, real UDP/TCP wire protocol)\n",
              f.serve_robots(), f.serve_seconds());
  std::printf("  model: %s (%s)\n", policy->identity().c_str(),
              model_path.empty() ? "UNTRAINED random weights: no trained policy found"
                                 : model_path.c_str());
  server::Server server(config, policy);
  server.Start();
  loadgen::LoadgenConfig lg;
  lg.tcp_port = server.tcp_port();
  lg.robots = f.serve_robots();
  lg.seconds = f.serve_seconds();
  lg.usable_ms = 20;
  const loadgen::LoadgenResult r = loadgen::RunLoad(lg);
  server.Shutdown();
  if (!r.error.empty()) {
    std::printf("  FAILED: %s\n", r.error.c_str());
    return false;
  }
  std::printf("  requests %llu: ok %llu, degraded (fewer DDIM steps) %llu, missed %llu\n",
              static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.ok),
              static_cast<unsigned long long>(r.degraded),
              static_cast<unsigned long long>(r.misses()));
  std::printf("  round trip from intended send: p50 %.2f ms, p99 %.2f ms; mean batch %.1f rows, "
              "mean denoising steps %.1f\n",
              r.p_ms(0.5), r.p_ms(0.99), r.mean_batch_rows, r.mean_steps);
  return r.ok + r.degraded > 0;
}

}  // namespace

int RunDemo(const std::vector<std::string>& args) {
  const cli::VerbUsage usage{
      "demo", "[--walk_seconds S] [--serve_robots N] [--serve_seconds S]",
      "  The end-to-end demo on the shipped defaults: (1) Go1, Stoch 4 and Stoch 5 trot in the\n"
      "  Simbody world under the expert controller and the shipped trained policy\n"
      "  (models/policies/); (2) the policy server answers N virtual\n"
      "  robots at 50 Hz over the real wire protocol, batching their denoising steps.\n"};
  proto::DemoFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, args, nullptr, &flags)) return *rc;
  if (!(flags.walk_seconds() > 0 && flags.walk_seconds() <= 600) || flags.serve_robots() < 1 ||
      flags.serve_robots() > 256 || !(flags.serve_seconds() > 0 && flags.serve_seconds() <= 600))
    return cli::UsageError(
        usage, "demo flags out of range (walk/serve seconds in (0, 600], robots 1..256)");
  const proto::DemoFlags& f = flags;
  // Keep the demo's own table readable: only warnings and errors from the components.
  proto::LogConfig quiet;
  quiet.set_level("warn");
  log::Setup(quiet);
  std::printf("morphd demo: what runs in this build\n");
  bool ok = true;
  try {
    // The policy the server would serve: the shipped model file, else untrained weights.
    proto::ServeConfig config;
    config.set_bind_address("127.0.0.1");
    config.set_tcp_port(0);
    config.set_udp_port(0);
    config.set_metrics_port(-1);
    std::string model_path;
    const auto policy = server::LoadServePolicy(config, &model_path);
    ok = WalkStage(f, policy, model_path) && ok;
    std::fflush(stdout);
    ok = ServeStage(f, config, policy, model_path) && ok;
    std::fflush(stdout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd demo: %s\n", e.what());
    return 1;
  }
  std::printf("\nnot in this demo: the robot daemons (deploy/sim_demo.sh runs morphd-robot against "
              "simulated robots with a server kill and restart) and the full evaluation table "
              "(morphd eval --controller policy --model FILE).\n");
  std::printf("demo %s\n", ok ? "finished" : "finished with failures (see above)");
  return ok ? 0 : 1;
}

}  // namespace morphd::app
