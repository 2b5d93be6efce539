#include "sim/bridge/sim_robot.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <vector>

#include "clients/go1_wire.h"
#include "clients/stoch5_wire.h"
#include "clients/udp_socket.h"
#include "proto/logging.h"
#include "proto/robot.h"
#include "sim/world/world.h"

namespace morphd::sim {

struct SimRobot::Impl {
  SimRobotOptions opt;
  EpisodeConfig episode;
  std::unique_ptr<World> world;
  clients::UdpSocket socket;
  JointArray target{}, kp{}, kd{};  // rad absolute, N m/rad, N m s/rad: what the PD holds
  bool gains_dirty = false;
  bool commanded = false;
  clients::go1::LowState go1_state;
  clients::go1::StateVariant go1_variant;
  std::vector<uint8_t> out;
  bool streaming = false;
  sockaddr_in stream_to{};

  // Applies one decoded command (motor values in joint order); non-finite values are refused
  // per joint (that joint keeps its last target and gains).
  void Apply(const std::array<float, kNumJoints>& q, const std::array<float, kNumJoints>& p,
             const std::array<float, kNumJoints>& d) {
    // A link that has nothing to command yet sends zero gains (the SDK way to read the state);
    // until a command with any gain arrives, the robot stays held by its own controller.
    if (!commanded) {
      bool any = false;
      for (int j = 0; j < kNumJoints; ++j) any = any || p[j] > 0 || d[j] > 0;
      if (!any) return;
    }
    for (int j = 0; j < kNumJoints; ++j) {
      if (!std::isfinite(q[j]) || std::abs(q[j]) > 1e3 || !std::isfinite(p[j]) || p[j] < 0 ||
          !std::isfinite(d[j]) || d[j] < 0)
        continue;
      target[j] = q[j];
      if (kp[j] != p[j] || kd[j] != d[j]) gains_dirty = true;
      kp[j] = p[j];
      kd[j] = d[j];
    }
    commanded = true;
  }

  void EncodeState(const SensorReading& r) {
    const Eigen::Quaterniond& qt = r.base_quat;
    const Eigen::Vector3d acc = qt.conjugate() * Eigen::Vector3d(0, 0, 9.81);  // at rest
    if (opt.wire == "go1") {
      auto& s = go1_state;
      s.quaternion = {static_cast<float>(qt.w()), static_cast<float>(qt.x()),
                      static_cast<float>(qt.y()), static_cast<float>(qt.z())};
      for (int i = 0; i < 3; ++i) {
        s.gyroscope[i] = static_cast<float>(r.base_ang_vel_body[i]);
        s.accelerometer[i] = static_cast<float>(acc[i]);
        s.rpy[i] = static_cast<float>(r.rpy[i]);
      }
      for (int j = 0; j < kNumJoints; ++j) {
        auto& m = s.motor[clients::go1::WireMotorOfJoint(j)];
        m.mode = clients::go1::kModeServo;
        m.q = static_cast<float>(r.q[j]);
        m.dq = static_cast<float>(r.qd[j]);
        m.tau_est = static_cast<float>(r.tau[j]);
      }
      for (int leg = 0; leg < kNumLegs; ++leg)
        s.foot_force[leg ^ 1] = static_cast<int16_t>(std::min(30000.0, r.foot_force_world[leg].norm()));
      s.tick = static_cast<uint32_t>(std::llround(r.time * 1e3));  // ms, as SDK 3.8.6's
      out.resize(clients::go1::kLowStateMaxSize);
      out.resize(clients::go1::EncodeLowState(s, go1_variant, out));
    } else {
      clients::stoch5::State s;
      s.time_us = static_cast<uint64_t>(r.time * 1e6);
      s.quaternion = {static_cast<float>(qt.w()), static_cast<float>(qt.x()),
                      static_cast<float>(qt.y()), static_cast<float>(qt.z())};
      for (int i = 0; i < 3; ++i) {
        s.gyro[i] = static_cast<float>(r.base_ang_vel_body[i]);
        s.accel[i] = static_cast<float>(acc[i]);
        s.rpy[i] = static_cast<float>(r.rpy[i]);
      }
      for (int j = 0; j < kNumJoints; ++j) {
        s.q[j] = static_cast<float>(r.q[j]);
        s.dq[j] = static_cast<float>(r.qd[j]);
        s.tau[j] = static_cast<float>(r.tau[j]);
      }
      for (int leg = 0; leg < kNumLegs; ++leg)
        s.foot_force[leg] = static_cast<float>(r.foot_force_world[leg].norm());
      out.resize(clients::stoch5::kStateSize);
      clients::stoch5::EncodeState(
          s, std::span<uint8_t, clients::stoch5::kStateSize>(out.data(), out.size()));
    }
  }

  // Decodes one received packet into targets; "" or what was wrong.
  std::string Decode(std::span<const uint8_t> in) {
    std::array<float, kNumJoints> q{}, p{}, d{};
    if (opt.wire == "go1") {
      clients::go1::LowCmd c;
      if (auto e = clients::go1::DecodeLowCmd(in, &c); !e.empty()) return e;
      for (int j = 0; j < kNumJoints; ++j) {
        const auto& m = c.motor[clients::go1::WireMotorOfJoint(j)];
        const bool on = m.mode == clients::go1::kModeServo;
        q[j] = std::abs(m.q) >= clients::go1::kPosStopF * 0.5f ? static_cast<float>(target[j]) : m.q;
        p[j] = on && std::abs(m.q) < clients::go1::kPosStopF * 0.5f ? m.kp : 0.f;
        d[j] = on ? m.kd : 0.f;
      }
    } else {
      clients::stoch5::Command c;
      if (auto e = clients::stoch5::DecodeCommand(in, &c); !e.empty()) return e;
      q = c.q;
      p = c.kp;
      d = c.kd;
    }
    Apply(q, p, d);
    return "";
  }
};

SimRobot::SimRobot(const SimRobotOptions& options, const proto::RobotDescription& robot)
    : impl_(std::make_unique<Impl>()) {
  if (options.wire != "go1" && options.wire != "stoch5")
    throw std::invalid_argument("wire must be go1 or stoch5, got '" + options.wire + "'");
  impl_->opt = options;
  if (options.wire == "go1") {
    const auto v = clients::go1::ParseVariant(options.go1_state);
    if (!v)
      throw std::invalid_argument("go1 state variant must be 807-xor, 807-plain, 820-xor or "
                                  "820-plain, got '" + options.go1_state + "'");
    impl_->go1_variant = *v;
  }
  if (!options.stream_to.empty()) {
    const auto colon = options.stream_to.rfind(':');
    int port = 0;
    try {
      port = colon == std::string::npos ? 0 : std::stoi(options.stream_to.substr(colon + 1));
    } catch (const std::exception&) {
      port = 0;
    }
    if (port <= 0 || port > 65535)
      throw std::invalid_argument("stream address must be host:port, got '" + options.stream_to + "'");
    if (!(options.stream_hz > 0 && options.stream_hz <= 2000))
      throw std::invalid_argument("stream rate must be in (0, 2000] Hz");
    impl_->stream_to = clients::ResolveIpv4(options.stream_to.substr(0, colon),
                                            static_cast<uint16_t>(port));
    impl_->streaming = true;
  }
  impl_->episode.robot = robot;
  impl_->episode.slope_deg = options.slope_deg;
  impl_->episode.seed = options.seed;
  impl_->world = std::make_unique<World>(impl_->episode);
  impl_->target = impl_->world->default_joint_angles();
  impl_->kp = JointKp(robot);
  impl_->kd = JointKd(robot);
  if (options.start_lying) {
    impl_->kp.fill(0);  // limp: it sinks to the ground under the description's damping
    impl_->gains_dirty = true;
  }
  impl_->socket.Open(options.bind_host, options.port);
}

SimRobot::~SimRobot() = default;

uint16_t SimRobot::port() const { return impl_->socket.local_port(); }

SimRobotStats SimRobot::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void SimRobot::Run() {
  auto logger = log::Get("sim-robot");
  Impl& m = *impl_;
  World& world = *m.world;
  const double dt = world.control_dt();
  const double t0 = clients::MonotonicSeconds();
  double next = t0 + dt;
  double next_status = t0 + m.opt.status_every_s;
  std::vector<uint8_t> buf(2048);
  SensorReading r = world.reading();
  m.EncodeState(r);
  logger->info("simulated {} ({} wire{}{}) on UDP {}:{}, slope {} deg{}", world.robot().name(),
               m.opt.wire, m.opt.wire == "go1" ? ", LowState " : "",
               m.opt.wire == "go1" ? clients::go1::VariantName(m.go1_variant) : "",
               m.opt.bind_host, port(), m.opt.slope_deg,
               m.streaming ? fmt::format(", streaming state to {} at {} Hz",
                                         clients::FormatAddress(m.stream_to), m.opt.stream_hz)
                           : "");
  const double stream_dt = m.streaming ? 1.0 / m.opt.stream_hz : 0;
  double next_stream = t0;
  bool was_fallen = false;
  while (!stop_ && (m.opt.duration_s <= 0 || clients::MonotonicSeconds() - t0 < m.opt.duration_s)) {
    // Serve commands until the next control step is due: one state per command, like the robot.
    for (;;) {
      double now = clients::MonotonicSeconds();
      if (m.streaming && now >= next_stream) {
        m.socket.SendTo(m.stream_to, m.out);
        next_stream += stream_dt;
        if (now > next_stream + 0.1) next_stream = now;  // fell behind: do not burst
      }
      const double left = next - now;
      if (left <= 0) break;
      sockaddr_in from{};
      const long n = m.socket.Receive(
          buf, m.streaming ? std::max(0.0, std::min(left, next_stream - now)) : left, &from);
      if (n <= 0) continue;
      const std::string err = static_cast<size_t>(n) > buf.size()
                                  ? "oversized packet"
                                  : m.Decode(std::span<const uint8_t>(buf.data(), n));
      std::lock_guard<std::mutex> lock(mu_);
      if (!err.empty()) {
        if (++stats_.bad_packets <= 5) logger->warn("dropped command packet: {}", err);
        continue;
      }
      if (m.commanded && !stats_.engaged) {
        stats_.engaged = true;
        stats_.start_x = r.base_pos_world.x();
        stats_.engage_height = r.base_height;
        logger->info("first command with gains received at t={:.2f}s", r.time);
      }
      ++stats_.commands;
      m.socket.SendTo(from, m.out);
    }
    // One 20 ms control step with the held targets and gains.
    if (m.gains_dirty) {
      world.SetPdGains(m.kp, m.kd);
      m.gains_dirty = false;
    }
    r = world.StepAbsolute(m.target);
    m.EncodeState(r);
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto& s = stats_;
      s.sim_time = r.time;
      s.wall_time = clients::MonotonicSeconds() - t0;
      s.base_height = r.base_height;
      s.x = r.base_pos_world.x();
      s.y = r.base_pos_world.y();
      s.vx_body = r.base_lin_vel_body.x();
      s.steps++;
      s.max_kp = 0;
      for (double k : m.kp) s.max_kp = std::max(s.max_kp, k);
      if (m.commanded) {
        s.min_height = std::min(s.min_height, r.base_height);
        s.max_tilt = std::max({s.max_tilt, std::abs(r.rpy[0]), std::abs(r.rpy[1])});
      }
      if (r.fallen && !was_fallen) {
        s.fallen = true;
        s.fall_reason = r.fall_reason;
        logger->warn("FALLEN at t={:.2f}s: {}", r.time, r.fall_reason);
      }
      was_fallen = r.fallen;
    }
    const double now = clients::MonotonicSeconds();
    if (m.opt.status_every_s > 0 && now >= next_status) {
      const auto s = stats();
      logger->info(
          "t={:.1f}s height={:.3f}m roll={:.2f} pitch={:.2f} x={:.2f}m vx={:.2f}m/s kp={:.0f} "
          "fallen={} commands={} rt={:.2f}",
          r.time, r.base_height, r.rpy[0], r.rpy[1], s.x - s.start_x, s.vx_body, s.max_kp,
          s.fallen ? "yes" : "no", s.commands, r.time / std::max(1e-9, now - t0));
      next_status += m.opt.status_every_s;
    }
    next += dt;
    if (now > next + 0.1) next = now;  // slower than real time: carry on, do not burst
  }
}

}  // namespace morphd::sim
