#include "app/demo.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "app/eval_cli.h"
#include "app/html.h"
#include "app/report.h"
#include "app/report_figures.h"
#include "proto/cli.h"
#include "proto/cli.pb.h"
#include "proto/farm.pb.h"
#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/server.pb.h"
#include "proto/textproto.h"
#include "proto/version.h"
#include "server/cli.h"
#include "server/server.h"
#include "sim/eval/plot.h"
#include "sim/eval/policy_controller.h"
#include "sim/eval/runner.h"
#include "sim/farm/farm.h"
#include "loadgen/loadgen.h"
#include "sim/world/render.h"
#include "sim/world/world.h"

namespace morphd::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr double kSlopeDeg = 8.0;  // the demo's slope (the policy's weak side: see the report)

struct Phase {
  std::string gait;
  double vx, vy, wz;
};
// The command schedule every robot follows: gaits and commands change while they walk.
const Phase kPhases[] = {{"trot", 0.5, 0, 0}, {"pace", 0.5, 0, 0}, {"bound", 0.4, 0, 0},
                         {"trot", 0.3, 0, 0.4}};

std::string PhaseText(const Phase& p) {
  std::string s = fmt::format("{} vx {:.1f}", p.gait, p.vx);
  if (p.vy != 0) s += fmt::format(" vy {:.1f}", p.vy);
  if (p.wz != 0) s += fmt::format(" wz {:.1f}", p.wz);
  return s;
}

// The demo's page (index.html in the output folder): what each stage adds, as Markdown.
struct DemoPage {
  std::string farm;    // the farm: schedule and closing table (the summary, first on the page)
  std::string serve;   // the capacity stage's table
  std::string render;  // robots.png
  std::string plots;   // the farm's latency, tracking and contact plots
};

std::string MdRow(const std::vector<std::string>& cells) {
  std::string row;
  for (const auto& c : cells) row += "| " + c + " ";
  return row + "|\n";
}

// A latency quantile in ms, or "lost" where it falls on requests without an answer (those rank
// last, at 1e9 ms).
std::string MsOrLost(double ms) { return ms > 1e5 ? std::string("lost") : fmt::format("{:.2f} ms", ms); }

bool WriteText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return static_cast<bool>(f);
}

// The farm: Go1, Stoch 4 and Stoch 5, each on flat ground and on the slope, each through its
// own robot daemon and session, against the policy server serving `model_path`.
proto::FarmConfig DemoFarm(const proto::DemoFlags& f, const std::string& model_path) {
  proto::FarmConfig c;
  c.set_clock(f.clock());
  c.set_duration_s(f.farm_seconds());
  c.set_summary(false);
  if (!model_path.empty()) c.mutable_server()->set_model(model_path);
  const auto frequency = MakeFrequencyFn("");
  const double segment = f.farm_seconds() / 4;
  for (const std::string robot : {"go1", "stoch4", "stoch5"})
    for (const double slope : {0.0, kSlopeDeg}) {
      auto* g = c.add_group();
      g->set_robot(robot);
      g->set_count(1);
      g->set_slope_deg(slope);
      for (int k = 0; k < 4; ++k) {
        auto* cmd = g->add_command();
        cmd->set_start_s(k * segment);
        cmd->set_gait(kPhases[k].gait);
        cmd->set_vx(kPhases[k].vx);
        cmd->set_vy(kPhases[k].vy);
        cmd->set_wz(kPhases[k].wz);
        cmd->set_gait_frequency_hz(frequency(robot, *GaitFromName(kPhases[k].gait), slope));
      }
    }
  return c;
}

// A status line every second from the farm's live counts, until `done`.
class StatusLine {
 public:
  StatusLine(farm::FarmLive* live, int robots, double segment)
      : live_(live), robots_(robots), segment_(segment), tty_(isatty(fileno(stdout))) {
    thread_ = std::thread([this] { Run(); });
  }
  ~StatusLine() { Stop(); }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (done_) return;
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
    Print(true);
  }

 private:
  void Run() {
    std::unique_lock<std::mutex> lock(mu_);
    int n = 0;
    while (!cv_.wait_for(lock, std::chrono::seconds(1), [this] { return done_; })) {
      ++n;
      if (tty_ || n % 3 == 0) Print(false);
    }
  }
  void Print(bool last) {
    double p50 = 0, p99 = 0;
    {
      std::lock_guard<std::mutex> lock(live_->mu);
      p50 = live_->rtt.QuantileMs(0.5);
      p99 = live_->rtt.QuantileMs(0.99);
    }
    const double t = live_->sim_time_s.load();
    const int phase = std::min(3, std::max(0, static_cast<int>(t / segment_)));
    const std::string line = fmt::format(
        "  t {:5.1f} s | {} robots | {:<20} | answered {} of {} | p50 {} p99 {} | "
        "holds {} | falls {}",
        t, robots_, PhaseText(kPhases[phase]), live_->answered.load(), live_->sent.load(), MsOrLost(p50),
        MsOrLost(p99),
        live_->holds.load(), live_->falls.load());
    if (tty_)
      std::printf("\r%-150s%s", line.c_str(), last ? "\n" : "");
    else
      std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  }
  farm::FarmLive* live_;
  int robots_;
  double segment_;
  bool tty_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};

// Stage 1: the farm walks; a live status line; then the closing table and the plots.
bool FarmStage(const proto::DemoFlags& f, const std::string& model_path, const fs::path& out,
               std::vector<std::string>* files, DemoPage* page) {
  const double segment = f.farm_seconds() / 4;
  std::printf(
      "\n[1/3] a farm of 6 simulated robots (Go1, Stoch 4, Stoch 5, each on flat ground and on a "
      "%.0f degree slope), each through its own robot daemon (the real clients::RobotDaemon with "
      "its safety watchdog) and session, against the policy server (%s clock, %.0f s)\n"
      "  every robot: ",
      kSlopeDeg, f.clock().c_str(), f.farm_seconds());
  for (int k = 0; k < 4; ++k)
    std::printf("%s%.1f s %s", k ? ", " : "", k * segment, PhaseText(kPhases[k]).c_str());
  std::printf("\n  each daemon first stands its robot up (1.5 s) and blends into the policy (0.5 s)\n");
  if (f.clock() == "lockstep")
    std::printf("  lockstep: each simulated robot waits for its answer before it steps (at most "
                "real-time speed), so a slow or loaded machine slows the demo instead of making "
                "robots fall; --clock realtime runs on wall-clock budgets\n");
  std::fflush(stdout);
  const proto::FarmConfig config = DemoFarm(f, model_path);
  farm::FarmLive live;
  farm::FarmReport r;
  {
    StatusLine status(&live, 6, segment);
    r = farm::RunFarm(config, &live);
    status.Stop();
  }
  std::printf("\n  %-9s %-9s %-9s %-7s %-10s %-9s %-8s %-6s %s\n", "robot", "terrain", "survived",
              "falls", "distance", "vx RMS", "match", "holds", "answered / sent");
  for (size_t i = 0; i < r.robots.size(); ++i) {
    const auto& rb = r.robots[i];
    std::printf("  %-9s %-9s %-9s %-7d %-10s %-9.3f %-8.2f %-6llu %llu / %llu\n", rb.robot.c_str(),
                i % 2 == 0 ? "flat" : fmt::format("{:.0f} deg", kSlopeDeg).c_str(),
                rb.falls == 0 ? "yes" : "NO", rb.falls, fmt::format("{:.1f} m", rb.distance_m).c_str(),
                rb.metrics.rms_error[0], rb.metrics.gait_match,
                static_cast<unsigned long long>(rb.holds), static_cast<unsigned long long>(rb.answered),
                static_cast<unsigned long long>(rb.sent));
  }
  std::string& md = page->farm;
  md += fmt::format(
      "## The farm: 6 simulated robots through their daemons\n\n"
      "Go1, Stoch 4 and Stoch 5, each on flat ground and on a {:.0f} degree slope, each through its "
      "own robot daemon (the real `clients::RobotDaemon` with its safety watchdog) and session, "
      "against the policy server ({} clock, {:.0f} s). Every robot follows the same command "
      "schedule:",
      kSlopeDeg, f.clock(), f.farm_seconds());
  for (int k = 0; k < 4; ++k)
    md += fmt::format("{} {:.1f} s `{}`", k ? "," : "", k * segment, PhaseText(kPhases[k]));
  md += ". Each daemon first stands its robot up (1.5 s) and blends into the policy (0.5 s).\n\n";
  md += "| robot | terrain | survived | falls | distance | vx RMS error | gait match | holds | answered / sent |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (size_t i = 0; i < r.robots.size(); ++i) {
    const auto& rb = r.robots[i];
    md += MdRow({rb.robot, i % 2 == 0 ? "flat" : fmt::format("{:.0f} deg up", kSlopeDeg),
                 rb.falls == 0 ? "yes" : "**NO**", std::to_string(rb.falls),
                 fmt::format("{:.1f} m", rb.distance_m), fmt::format("{:.3f}", rb.metrics.rms_error[0]),
                 fmt::format("{:.2f}", rb.metrics.gait_match), std::to_string(rb.holds),
                 fmt::format("{} / {}", rb.answered, rb.sent)});
  }
  md += fmt::format(
      "\nAll robots: round trip p50 **{}**, p99 **{}**; {} holds, {} crouches, {} falls; "
      "model `{}`. A hold = the watchdog kept the last targets for a tick without an answer; a "
      "crouch = it gave up waiting and crouched the robot. Plots of this run: below the "
      "picture.\n\n",
      MsOrLost(r.rtt.QuantileMs(0.5)), MsOrLost(r.rtt.QuantileMs(0.99)), r.holds, r.crouches, r.falls,
      r.model);
  std::printf("  all: round trip p50 %s, p99 %s; %llu holds, %llu crouches, %llu falls; model %s\n",
              MsOrLost(r.rtt.QuantileMs(0.5)).c_str(), MsOrLost(r.rtt.QuantileMs(0.99)).c_str(),
              static_cast<unsigned long long>(r.holds), static_cast<unsigned long long>(r.crouches),
              static_cast<unsigned long long>(r.falls), r.model.c_str());
  bool ok = WriteText(out / "farm.json", farm::FarmJson(r));
  files->push_back("farm.json");
  page->plots = "## The farm's plots\n\n![round trips of the farm: every robot and all](latency.svg)\n\n";
  ok = WriteText(out / "latency.svg", farm::LatencySvg(r)) && ok;
  files->push_back("latency.svg");
  for (size_t i = 0; i < r.robots.size(); ++i) {
    const auto& rb = r.robots[i];
    const std::string terrain = i % 2 == 0 ? "flat" : "slope";
    const std::string name = "tracking_" + rb.robot + "_" + terrain + ".svg";
    page->plots += fmt::format("![{} on {}: velocity against the command]({})\n\n", rb.robot, terrain, name);
    ok = WriteText(out / name, eval::VelocitySvg(rb.log, fmt::format("{} on {} ({} clock): command "
                                                                      "schedule of the demo", rb.robot, terrain, r.clock))) && ok;
    files->push_back(name);
    if (terrain == "flat") {
      const std::string cname = "contacts_" + rb.robot + ".svg";
      ok = WriteText(out / cname, eval::ContactSvg(rb.log, rb.robot + " on flat ground: foot contacts as the gait command changes")) && ok;
      files->push_back(cname);
      page->plots += fmt::format("![{} on flat ground: foot contacts as the gait changes]({})\n\n", rb.robot, cname);
    }
  }
  return ok && !r.robots.empty();
}

// Stage 2: pictures of the three robots walking under the same policy (an in-process episode
// per robot and terrain, the policy run directly, not through the server), as one PNG.
bool RenderStage(const proto::DemoFlags& f, const std::shared_ptr<const models::Policy>& policy,
                 const std::string& model_path, const fs::path& out, std::vector<std::string>* files,
                 DemoPage* page) {
  std::printf("\n[2/3] rendering: each robot trots at vx 0.5 m/s under the same policy run directly "
              "(sim/eval, DDPM, no server), flat and %.0f degrees; 6 side-view frames each\n", kSlopeDeg);
  std::fflush(stdout);
  if (model_path.empty()) {
    std::printf("  skipped: no trained policy (an untrained one does not walk)\n");
    page->render = "## The robots walking\n\n**No picture**: no trained policy was found (an "
                   "untrained one does not walk), so `robots.png` was not drawn.\n\n";
    return true;
  }
  std::vector<sim::Image> strips;
  std::vector<std::string> captions;
  for (const std::string robot : {"go1", "stoch4", "stoch5"})
    for (const double slope : {0.0, kSlopeDeg}) {
      proto::PlotConfig p;
      p.set_robot(robot);
      p.set_slope(slope);
      p.set_duration(f.render_seconds());
      p.set_gaits("trot");
      p.set_vx(0.5);
      eval::EpisodeSpec spec = PlotEpisodeSpec(p);
      spec.keep_ticks = false;
      eval::PolicyControllerOptions o;
      o.model_path = model_path;
      eval::PolicyController controller(policy, o);
      sim::World world(spec.world);
      std::vector<sim::Snapshot> frames;
      const int n_ticks = static_cast<int>(std::lround(f.render_seconds() / world.control_dt()));
      const int first = n_ticks / 2, every = std::max(1, (n_ticks - first) / 6);
      const auto r = eval::RunEpisode(world, controller, spec,
                                      [&](const sim::SensorReading&, const obs::PolicyInput&,
                                          const eval::Command&, const obs::Action&, int tick) {
                                        if (tick >= first && (tick - first) % every == 0 && frames.size() < 6)
                                          frames.push_back(sim::TakeSnapshot(world));
                                        return true;
                                      });
      if (frames.empty()) frames.push_back(sim::TakeSnapshot(world));
      const double body = spec.world.robot.profile().body_length();
      strips.push_back(sim::RenderStrip(frames, slope, body));
      captions.push_back(fmt::format("{} {} : vx {:.2f} m/s{}", robot,
                                     slope == 0 ? std::string("flat") : fmt::format("{:.0f} deg up", slope),
                                     r.metrics.mean_velocity[0], r.metrics.survived ? "" : " FELL"));
      std::printf("  %-7s %-9s mean vx %.2f m/s, %s\n", robot.c_str(),
                  slope == 0 ? "flat" : fmt::format("{:.0f} deg", slope).c_str(),
                  r.metrics.mean_velocity[0], r.metrics.survived ? "walked" : "FELL");
    }
  const sim::Image img = sim::StackStrips(strips, captions);
  page->render = fmt::format(
      "## The robots walking\n\nEach robot trots at vx 0.5 m/s under the same policy, run directly "
      "(sim/eval, DDPM sampling, no server), on flat ground and up {:.0f} degrees: {} side-view "
      "frames from the second half of a {:.0f} s episode per row (red feet: in contact).\n\n"
      "![Go1, Stoch 4 and Stoch 5 walking, flat and on the slope](robots.png)\n\n",
      kSlopeDeg, 6, f.render_seconds());
  for (const auto& cap : captions) page->render += "- " + cap + "\n";
  page->render += "\n";
  sim::WritePng(img, (out / "robots.png").string());
  files->push_back("robots.png");
  std::printf("  robots.png: %d x %d px, %.0f %% of it drawn\n", img.width, img.height,
              100 * figures::NonBackgroundFraction(img));
  return true;
}

// Stage 3: the policy server batches the denoising of many robots; virtual robots speak the
// real wire protocol to it on 127.0.0.1 (open loop, 50 Hz each).
bool ServeStage(const proto::DemoFlags& f, proto::ServeConfig config,
                const std::shared_ptr<const models::Policy>& policy,
                const std::string& model_path, DemoPage* page) {
  std::printf("\n[3/3] the server's capacity side: %d virtual robots (no physics, loadgen/) at 50 Hz "
              "for %.0f s on 127.0.0.1, the real UDP/TCP wire protocol\n",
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
    page->serve = "## The server's capacity side\n\n**FAILED**: " + r.error + "\n\n";
    return false;
  }
  std::printf("  requests %llu: ok %llu, degraded (fewer DDIM steps) %llu, missed %llu\n",
              static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.ok),
              static_cast<unsigned long long>(r.degraded),
              static_cast<unsigned long long>(r.misses()));
  std::printf("  round trip from intended send: p50 %s, p99 %s; mean batch %.1f rows, "
              "mean denoising steps %.1f\n",
              MsOrLost(r.p_ms(0.5)).c_str(), MsOrLost(r.p_ms(0.99)).c_str(), r.mean_batch_rows, r.mean_steps);
  page->serve = fmt::format(
      "## The server's capacity side\n\n{} virtual robots (no physics, loadgen/) at 50 Hz for "
      "{:.0f} s against the server on 127.0.0.1, through the real UDP/TCP wire protocol.\n\n"
      "| requests | ok | degraded (fewer DDIM steps) | missed | p50 round trip | p99 round trip | mean batch rows | mean denoising steps |\n"
      "|---|---|---|---|---|---|---|---|\n| {} | {} | {} | {} | {} | {} | {:.1f} | {:.1f} |\n\n"
      "Missed = answered more than 20 ms after its intended send time, refused (shed, deadline "
      "exceeded) or never answered; a p99 of \"lost\" = at least 1 % of the requests got no action (refused or never answered), a p50 of \"lost\" at least half of them.\n\n",
      f.serve_robots(), f.serve_seconds(), r.sent, r.ok, r.degraded, r.misses(), MsOrLost(r.p_ms(0.5)),
      MsOrLost(r.p_ms(0.99)), r.mean_batch_rows, r.mean_steps);
  return r.ok + r.degraded > 0;
}

// index.html: the run on one static page (app/html.h; no script, nothing fetched).
bool WritePage(const fs::path& out, const proto::DemoFlags& flags, const DemoPage& page,
               const std::string& policy_id, const std::string& policy_file,
               const std::vector<std::string>& files, double wall, bool ok) {
  const std::time_t now = std::time(nullptr);
  char when[64];
  std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::string md = "# morphd demo: one diffusion policy served to a fleet of quadrupeds\n\n";
  md += "> **What is simulated**: the robots (Simbody models of Unitree Go1, Stoch 4 and Stoch 5 "
        "and their terrain) and the virtual robots of the capacity stage. **What is real**: the "
        "policy server, the robot daemons with their safety watchdog, the sessions and the wire "
        "protocol, all on 127.0.0.1 in one process. No real robot is involved.\n\n";
  md += fmt::format("Made by `{}` on {} (source revision {}) in {:.0f} s: **{}**.\n\n",
                    CommandLine("demo", flags), when, kSourceRevision, wall,
                    ok ? "finished" : "finished with failures (see the terminal output)");
  md += "| policy (MorphDLoco) | identity | file |\n|---|---|---|\n";
  md += MdRow({"served to every robot", "`" + policy_id + "`",
               policy_file.empty() ? "**none: UNTRAINED random weights** (no trained policy found)"
                                   : "`" + policy_file + "`"});
  md += "\n" + page.farm + page.serve + page.render + page.plots;
  md += "## Files\n\n";
  for (const auto& file : files) md += "- [" + file + "](" + file + ")\n";
  md += "- index.html: this page\n\n"
        "More: `morphd report` runs the paper's experiments (docs/report/ in the repository), "
        "`morphd eval` the evaluation table, `deploy/sim_demo.sh` the daemon against separate "
        "simulator processes with a server kill and restart.\n";
  return WriteText(out / "index.html",
                   html::Page("morphd demo", html::FromMarkdown(md)));
}

}  // namespace

int RunDemo(const std::vector<std::string>& args) {
  const cli::VerbUsage usage{
      "demo", "[--out DIR] [--farm_seconds S] [--clock lockstep|realtime] [--serve_robots N]",
      "  The end-to-end demo on the shipped policy (models/policies/default.model), 1-2 minutes:\n"
      "  (1) the policy server and a farm of Go1, Stoch 4 and Stoch 5 on flat ground and a slope,\n"
      "  each through its own robot daemon, switching gaits and commands while they walk, with a\n"
      "  live status line and a closing table; (2) a picture of the robots walking; (3) N virtual\n"
      "  robots at 50 Hz against the server. Plots, the picture and index.html\n"
      "  (the page of the run, for a browser) go to DIR.\n"};
  proto::DemoFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, args, nullptr, &flags)) return *rc;
  if (!(flags.farm_seconds() >= 4 && flags.farm_seconds() <= 600) || flags.serve_robots() < 1 ||
      flags.serve_robots() > 256 || !(flags.serve_seconds() > 0 && flags.serve_seconds() <= 600) ||
      !(flags.render_seconds() >= 1 && flags.render_seconds() <= 60))
    return cli::UsageError(usage,
                           "demo flags out of range (farm seconds in [4, 600], serve seconds in "
                           "(0, 600], render seconds in [1, 60], robots 1..256)");
  if (flags.clock() != "lockstep" && flags.clock() != "realtime")
    return cli::UsageError(usage, "--clock must be lockstep or realtime, not '" + flags.clock() + "'");
  const proto::DemoFlags& f = flags;
  const fs::path out = f.out();
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) {
    std::fprintf(stderr, "morphd demo: cannot create %s: %s\n", out.c_str(), ec.message().c_str());
    return 1;
  }
  // Keep the demo's own lines readable: only warnings and errors from the components.
  proto::LogConfig quiet;
  quiet.set_level("warn");
  log::Setup(quiet);
  const auto t0 = Clock::now();
  std::printf("morphd demo: one diffusion policy (MorphDLoco) served to a fleet of quadrupeds.\n"
              "What is simulated: the robots (Simbody models of Unitree Go1, Stoch 4, Stoch 5 and "
              "their terrain) and the virtual robots of stage 3. What is real: the policy server, "
              "the robot daemons with their safety watchdog, the sessions and the wire protocol, "
              "all on 127.0.0.1 in this process.\n");
  bool ok = true;
  std::vector<std::string> files;
  DemoPage page;
  std::string policy_id = "none", policy_file;
  try {
    proto::ServeConfig config;
    config.set_bind_address("127.0.0.1");
    config.set_tcp_port(0);
    config.set_udp_port(0);
    config.set_metrics_port(-1);
    std::string model_path;
    const auto policy = server::LoadServePolicy(config, &model_path);
    std::printf("policy: %s (%s)\n", policy->identity().c_str(),
                model_path.empty() ? "UNTRAINED random weights: no trained policy found; robots will "
                                     "stand, hold and crouch, not walk"
                                   : model_path.c_str());
    policy_id = policy->identity();
    policy_file = model_path.empty() ? "" : fs::weakly_canonical(model_path, ec).string();
    std::fflush(stdout);
    ok = FarmStage(f, model_path, out, &files, &page) && ok;
    ok = RenderStage(f, policy, model_path, out, &files, &page) && ok;
    std::fflush(stdout);
    ok = ServeStage(f, config, policy, model_path, &page) && ok;
    std::fflush(stdout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd demo: %s\n", e.what());
    return 1;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!WritePage(out, flags, page, policy_id, policy_file, files, wall, ok)) {
    std::fprintf(stderr, "morphd demo: cannot write %s\n", (out / "index.html").c_str());
    ok = false;
  }
  files.push_back("index.html");
  std::printf("\nwrote to %s:", fs::absolute(out).c_str());
  for (const auto& file : files) std::printf(" %s", file.c_str());
  std::printf("\nopen %s in a browser: the page of this run (the summary, the pictures and plots)\n",
              fs::absolute(out / "index.html").c_str());
  std::printf("(robots.png: the robots walking; latency.svg: round trips of the farm; tracking_*.svg: "
              "velocity against the command; contacts_*.svg: feet as the gaits change)\n");
  std::printf("more: `morphd report` runs the paper's experiments (docs/report/), `morphd eval` the "
              "evaluation table, deploy/sim_demo.sh the daemon against separate simulator "
              "processes with a server kill and restart.\n");
  std::printf("demo %s in %.0f s\n", ok ? "finished" : "finished with failures (see above)", wall);
  return ok ? 0 : 1;
}

}  // namespace morphd::app
