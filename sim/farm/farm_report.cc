// The farm's reports: JSON, the human summary and the latency-percentile SVG (farm.h). Pure
// functions of a FarmReport; the run itself is in farm.cc.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <thread>

#include "proto/json.h"
#include "sim/farm/farm.h"

namespace morphd::farm {

namespace {

double Num(double v) { return json::Significant(v, 6); }

// A latency in ms: null among the never-answered (the histogram's missing bucket).
google::protobuf::Value Ms(double v) {
  return json::NumberOrNull(Num(v), LatencyHistogram::kMissingUs / 1000.0);
}

void Latency(const LatencyHistogram& h, proto::LatencySummary* out) {
  *out->mutable_p50_ms() = Ms(h.QuantileMs(0.5));
  *out->mutable_p90_ms() = Ms(h.QuantileMs(0.9));
  *out->mutable_p99_ms() = Ms(h.QuantileMs(0.99));
  *out->mutable_p99_9_ms() = Ms(h.QuantileMs(0.999));
  *out->mutable_max_ms() = h.missing() ? json::Null() : Ms(h.max_us() / 1000.0);
  *out->mutable_max_measured_ms() = Ms(h.max_us() / 1000.0);
  *out->mutable_mean_measured_ms() = Ms(h.mean_us() / 1000.0);
  out->set_count(static_cast<double>(h.count()));
  out->set_never_answered(static_cast<double>(h.missing()));
}

void Run(const FarmReport& r, proto::FarmRun* out) {
  out->set_clock(r.clock);
  out->set_duration_s(r.duration_s);
  out->set_wall_s(Num(r.wall_s));
  out->set_robots(static_cast<int>(r.robots.size()));
  out->set_deadline_ms(r.deadline_ms);
  out->set_server(r.server);
  out->set_model(r.model);
  out->set_trained_model(r.trained_model);
  out->set_sampler(r.sampler);
  out->set_cpus(static_cast<int>(std::thread::hardware_concurrency()));
  proto::FarmFaultsResult* f = out->mutable_faults();
  f->set_loss(r.faults.loss());
  f->set_delay_ms(r.faults.delay_ms());
  f->set_jitter_ms(r.faults.jitter_ms());
  f->set_restart_at_s(Num(r.restart_at_s));
  f->set_restart_down_s(Num(r.restart_down_s));
  f->set_server_restarts(r.server_restarts);
}

void Overall(const FarmReport& r, proto::FarmOverall* out) {
  out->set_ticks(r.ticks);
  out->set_sent(r.sent);
  out->set_answered(r.answered);
  out->set_late(r.late);
  out->set_lost(r.lost);
  out->set_no_session(r.no_session);
  out->set_miss_fraction(Num(r.miss_fraction()));
  out->set_holds(r.holds);
  out->set_crouches(r.crouches);
  out->set_resumes(r.resumes);
  out->set_tilt_stops(r.tilt_stops);
  out->set_falls(r.falls);
  *out->mutable_kept_real_time() =
      r.clock == "realtime" ? json::Bool(r.kept_real_time) : json::Null();
  Latency(r.rtt, out->mutable_rtt());
}

void Robot(const FarmRobotReport& b, proto::FarmRobotResult* out) {
  const auto& m = b.metrics;
  out->set_name(b.name);
  out->set_robot(b.robot);
  out->set_ticks(b.ticks);
  out->set_sent(b.sent);
  out->set_answered(b.answered);
  out->set_late(b.late);
  out->set_refused(b.refused);
  out->set_lost(b.lost);
  out->set_no_session(b.no_session);
  out->set_not_asked(b.not_asked);
  out->set_fault_dropped_out(b.fault_dropped_out);
  out->set_fault_dropped_back(b.fault_dropped_back);
  out->set_session_sent(b.session_sent);
  out->set_session_answered(b.session_answered);
  out->set_sessions(b.sessions);
  Latency(b.rtt, out->mutable_rtt());
  out->set_holds(b.holds);
  out->set_crouches(b.crouches);
  out->set_resumes(b.resumes);
  out->set_tilt_stops(b.tilt_stops);
  out->set_rejected_actions(b.rejected_actions);
  out->set_clamped_joints(b.clamped_joints);
  out->set_rate_limited_joints(b.rate_limited_joints);
  out->set_active_ticks(b.active_ticks);
  out->set_falls(b.falls);
  out->set_fall_reason(b.fall_reason);
  out->set_first_fall_s(Num(m.survived ? -1.0 : m.fall_time));
  out->set_survived(m.survived);
  out->set_distance_m(Num(b.distance_m));
  proto::FarmTracking* t = out->mutable_tracking();
  t->set_steady_ticks(m.n_steady_ticks);
  for (int i = 0; i < 3; ++i) {
    t->add_mean_command(Num(m.mean_command[i]));
    t->add_mean_velocity(Num(m.mean_velocity[i]));
    t->add_rms_error(Num(m.rms_error[i]));
  }
  t->set_gait_match(Num(m.gait_match));
  out->set_sim_time_s(Num(b.sim_time_s));
  out->set_world_lag_p99_ms(Num(b.world_lag_p99_ms));
  out->set_world_lag_max_ms(Num(b.world_lag_max_ms));
  out->set_tick_lag_p99_ms(Num(b.tick_lag_p99_ms));
}

}  // namespace

proto::FarmResult FarmMessage(const FarmReport& r) {
  proto::FarmResult out;
  Run(r, out.mutable_farm());
  Overall(r, out.mutable_overall());
  for (const auto& b : r.robots) Robot(b, out.add_per_robot());
  return out;
}

std::string FarmJson(const FarmReport& r) { return json::Print(FarmMessage(r)) + "\n"; }

std::string FarmSummary(const FarmReport& r) {
  std::ostringstream os;
  char line[512];
  auto ms = [](double v) { return v >= LatencyHistogram::kMissingUs / 1000.0 ? 99999.0 : v; };
  std::snprintf(line, sizeof line,
                "farm: %zu robots, %s clock, %.1f s (wall %.1f s), deadline %.1f ms, server %s, "
                "model %s%s %s\n",
                r.robots.size(), r.clock.c_str(), r.duration_s, r.wall_s, r.deadline_ms,
                r.server.c_str(), r.model.empty() ? "(external)" : r.model.c_str(),
                r.model.empty() ? "" : (r.trained_model ? " (trained)" : " (UNTRAINED random)"),
                r.sampler.c_str());
  os << line;
  if (r.faults.loss() > 0 || r.faults.delay_ms() > 0 || r.faults.jitter_ms() > 0 || r.server_restarts) {
    std::snprintf(line, sizeof line,
                  "faults: loss %.1f %%, delay %.1f ms + jitter %.1f ms, server restarts %d "
                  "(at %.2f s, down %.2f s)\n",
                  100 * r.faults.loss(), r.faults.delay_ms(), r.faults.jitter_ms(),
                  r.server_restarts, r.restart_at_s, r.restart_down_s);
    os << line;
  }
  std::snprintf(line, sizeof line, "%-10s %6s %6s %6s %5s %5s %5s %7s %7s %7s %7s %5s %5s %5s %5s %6s %6s %5s %6s\n",
                "robot", "sent", "answ", "late", "lost", "nose", "sess", "p50ms", "p99ms",
                "p99.9", "maxms", "hold", "crch", "resm", "stop", "vx_err", "gait", "fall", "wlag99");
  os << line;
  auto row = [&](const std::string& name, const LatencyHistogram& h, uint64_t sent, uint64_t ans,
                 uint64_t late, uint64_t lost, uint64_t nose, uint64_t sess, uint64_t hold,
                 uint64_t crch, uint64_t resm, uint64_t stop, double vxe, double gait, int fall,
                 double wlag) {
    std::snprintf(line, sizeof line,
                  "%-10s %6llu %6llu %6llu %5llu %5llu %5llu %7.2f %7.2f %7.2f %7.2f %5llu %5llu %5llu %5llu %6.3f %6.2f %5d %6.2f\n",
                  name.c_str(), (unsigned long long)sent, (unsigned long long)ans,
                  (unsigned long long)late, (unsigned long long)lost, (unsigned long long)nose,
                  (unsigned long long)sess, ms(h.QuantileMs(0.5)), ms(h.QuantileMs(0.99)), ms(h.QuantileMs(0.999)),
                  h.missing() ? 99999.0 : h.max_us() / 1000.0, (unsigned long long)hold,
                  (unsigned long long)crch, (unsigned long long)resm, (unsigned long long)stop, vxe,
                  gait, fall, wlag);
    os << line;
  };
  for (const auto& b : r.robots)
    row(b.name, b.rtt, b.sent, b.answered, b.late, b.lost, b.no_session, b.sessions, b.holds,
        b.crouches, b.resumes, b.tilt_stops, b.metrics.rms_error[0], b.metrics.gait_match,
        b.falls, b.world_lag_p99_ms);
  double vxe = 0, gait = 0, wlag = 0;
  uint64_t sess = 0;
  for (const auto& b : r.robots) {
    vxe += b.metrics.rms_error[0] / r.robots.size();
    gait += b.metrics.gait_match / r.robots.size();
    wlag = std::max(wlag, b.world_lag_p99_ms);
    sess += b.sessions;
  }
  row("ALL", r.rtt, r.sent, r.answered, r.late, r.lost, r.no_session, sess, r.holds, r.crouches,
      r.resumes, r.tilt_stops, vxe, gait, static_cast<int>(r.falls), wlag);
  std::snprintf(line, sizeof line,
                "misses %.3f %% of sent (late %llu + lost %llu)%s; (p.. columns: 99999 = among the never-answered)\n",
                100 * r.miss_fraction(), (unsigned long long)r.late, (unsigned long long)r.lost,
                r.clock == "realtime" ? (r.kept_real_time ? "; kept real time: yes" : "; kept real time: NO") : "");
  os << line;
  return os.str();
}

std::string LatencySvg(const FarmReport& r) {
  // Percentile plot: x = -log10(1 - q) (0 = p0, 1 = p90, 2 = p99, 3 = p99.9, 4 = p99.99),
  // y = round trip in ms on a log scale; one line overall and one per robot kind.
  const double W = 720, H = 420, L = 70, R = 150, T = 40, B = 50;
  const double pw = W - L - R, ph = H - T - B;
  // Decades up to the largest measured round trip; the never-answered (and refused) sit in a
  // band above the top decade.
  const double measured_max = std::max(r.rtt.max_us() / 1000.0, 2 * r.deadline_ms);
  const double ytop = std::pow(10.0, std::ceil(std::log10(std::max(1.0, measured_max))));
  const double ymin = 0.05, ymax = 2 * ytop;
  auto X = [&](double q) { return L + pw * std::min(4.0, -std::log10(std::max(1e-4, 1 - q))) / 4.0; };
  auto Y = [&](double v) {
    v = v >= LatencyHistogram::kMissingUs / 1000.0 ? ymax : std::clamp(v, ymin, ytop);
    return T + ph * (1 - (std::log10(v) - std::log10(ymin)) / (std::log10(ymax) - std::log10(ymin)));
  };
  std::ostringstream os;
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
     << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  char buf[256];
  std::snprintf(buf, sizeof buf, "round trip from the intended send time: %zu robots, %s, %s", r.robots.size(),
                r.clock.c_str(), r.sampler.empty() ? "external server" : r.sampler.c_str());
  os << "<text x=\"" << L << "\" y=\"20\" font-size=\"14\">" << buf << "</text>\n";
  const char* xl[] = {"0%", "90%", "99%", "99.9%", "99.99%"};
  for (int i = 0; i <= 4; ++i) {
    const double x = L + pw * i / 4.0;
    os << "<line x1=\"" << x << "\" y1=\"" << T << "\" x2=\"" << x << "\" y2=\"" << T + ph
       << "\" stroke=\"#ddd\"/><text x=\"" << x - 15 << "\" y=\"" << T + ph + 18 << "\">" << xl[i] << "</text>\n";
  }
  os << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << Y(ytop) - T
     << "\" fill=\"#f4e4e4\"/><text x=\"" << L + 4 << "\" y=\"" << T + 12
     << "\" font-size=\"10\" fill=\"#a00\">never answered / refused</text>\n";
  for (double v = 0.1; v <= ytop * 1.01; v *= 10) {
    os << "<line x1=\"" << L << "\" y1=\"" << Y(v) << "\" x2=\"" << L + pw << "\" y2=\"" << Y(v)
       << "\" stroke=\"#ddd\"/><text x=\"" << L - 45 << "\" y=\"" << Y(v) + 4 << "\">" << v << " ms</text>\n";
  }
  os << "<text x=\"" << L + pw / 2 - 40 << "\" y=\"" << H - 10 << "\">percentile</text>\n";
  os << "<line x1=\"" << L << "\" y1=\"" << Y(r.deadline_ms) << "\" x2=\"" << L + pw << "\" y2=\""
     << Y(r.deadline_ms) << "\" stroke=\"#c00\" stroke-dasharray=\"6,4\"/><text x=\"" << L + pw + 5
     << "\" y=\"" << Y(r.deadline_ms) + 4 << "\" fill=\"#c00\">deadline</text>\n";
  auto curve = [&](const LatencyHistogram& h, const char* colour, const std::string& label, int row) {
    if (h.count() == 0) return;
    os << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\" points=\"";
    for (int i = 0; i <= 200; ++i) {
      const double q = 1 - std::pow(10.0, -4.0 * i / 200.0);
      os << X(q) << "," << Y(h.QuantileUs(q) / 1000.0) << " ";
    }
    os << "\"/>\n<text x=\"" << L + pw + 5 << "\" y=\"" << T + 15 + 16 * row << "\" fill=\"" << colour
       << "\">" << label << "</text>\n";
  };
  curve(r.rtt, "black", "all", 0);
  const char* colours[] = {"#d62728", "#2ca02c", "#1f77b4", "#9467bd"};
  int row = 1;
  for (const std::string kind : {"go1", "stoch4", "stoch5"}) {
    LatencyHistogram h;
    for (const auto& b : r.robots)
      if (b.robot == kind) h.Merge(b.rtt);
    if (h.count()) curve(h, colours[row - 1], kind, row);
    ++row;
  }
  os << "</svg>\n";
  return os.str();
}

}  // namespace morphd::farm
