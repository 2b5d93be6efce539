#include "clients/probe.h"

#include <spdlog/fmt/fmt.h>

#include <map>
#include <vector>

#include "clients/udp_link.h"
#include "clients/udp_socket.h"
#include "proto/joints.h"
#include "proto/textproto.h"

namespace morphd::clients {

int RunProbe(const proto::RobotDaemonConfig& config, const ProbeOptions& options,
             std::string* report) {
  std::unique_ptr<LinkCodec> codec = MakeCodec(config.robot(), config.link());
  const uint32_t port = config.link().local_port();
  if (port == 0 || port > 65535)
    throw ConfigError(
        "--probe listens on link.local_port, which is " + std::to_string(port) +
        ": set the port the robot sends its state to (the Go1 SDK's is 8080: "
        "--link.local_port=8080)");
  UdpSocket socket;
  socket.Open(options.bind_host, static_cast<uint16_t>(port));
  std::string& out = *report;
  out = fmt::format("morphd-robot --probe: {} robot, listening on UDP {}:{}, sending nothing\n",
                    codec->name(), options.bind_host, port);

  std::vector<uint8_t> buf(4096);
  std::map<long, uint64_t> sizes;
  uint64_t packets = 0, states = 0, pending = 0, bad = 0;
  std::string last_error, from_text;
  RobotState st, first;
  double t_first = -1, t_last = 0;
  const double t0 = MonotonicSeconds();
  for (;;) {
    const double now = MonotonicSeconds();
    const double end = t_first < 0 ? t0 + options.wait_s : t_first + options.listen_s;
    if (now >= end) break;
    sockaddr_in from{};
    const long n = socket.Receive(buf, end - now, &from);
    if (n <= 0) continue;
    const double t = MonotonicSeconds();
    if (t_first < 0) {
      t_first = t;
      from_text = FormatAddress(from);
    }
    t_last = t;
    ++packets;
    ++sizes[n];
    std::string why;
    const DecodeStatus s =
        static_cast<size_t>(n) > buf.size()
            ? (why = "packet of " + std::to_string(n) + " bytes is too long", DecodeStatus::kBad)
            : codec->DecodeState(std::span<const uint8_t>(buf.data(), n), &st, &why);
    if (s == DecodeStatus::kPending) ++pending;
    if (s == DecodeStatus::kBad) {
      ++bad;
      last_error = why;
    }
    if (s == DecodeStatus::kState) {
      st.receive_time_s = t;
      if (states++ == 0) first = st;
    }
  }
  if (packets == 0) {
    out += fmt::format(
        "no packet in {:.1f} s. Check: the robot is on and in low-level mode, this machine is on "
        "its network, no other program (the robot's own controller, an SDK program) owns this "
        "port, and that the robot sends its state here without being commanded (a robot that "
        "answers only commands shows nothing to a probe).\n",
        options.wait_s);
    return 1;
  }
  std::string size_text;
  for (const auto& [size, count] : sizes) size_text += fmt::format(" {} x{}", size, count);
  const double span = t_last - t_first;
  out += fmt::format("from {}: {} packets in {:.2f} s ({:.1f} Hz); sizes:{}\n", from_text,
                     packets, span, span > 0 ? (packets - 1) / span : 0.0, size_text);
  out += fmt::format("decoded {}, settling {}, bad {}\n", states, pending, bad);
  if (states == 0) {
    out += "no state decoded: the robot's format is not one this daemon speaks.\n";
    out += "last error: " + last_error + "\n";
    return 1;
  }
  out += "layout: " + codec->variant() + "\n";
  if (bad > 0) out += "last bad packet: " + last_error + "\n";
  const double clock_span = st.receive_time_s - first.receive_time_s;
  if (states > 1 && clock_span > 0) {
    const double d = static_cast<double>(st.robot_clock) - static_cast<double>(first.robot_clock);
    out += fmt::format("robot clock: {} -> {}, {:+.1f} per s, {:+.2f} per packet\n",
                       first.robot_clock, st.robot_clock, d / clock_span, d / (states - 1));
  }
  out += fmt::format("IMU quaternion (w x y z): {:.4f} {:.4f} {:.4f} {:.4f}\n", st.quaternion[0],
                     st.quaternion[1], st.quaternion[2], st.quaternion[3]);
  out += fmt::format("IMU rpy: {:.4f} {:.4f} {:.4f} rad; gyro: {:.4f} {:.4f} {:.4f} rad/s\n",
                     st.rpy[0], st.rpy[1], st.rpy[2], st.gyro[0], st.gyro[1], st.gyro[2]);
  out += "joints (last packet; morphd order):       q rad   dq rad/s   tau N m\n";
  for (int j = 0; j < kNumJoints; ++j) {
    out += fmt::format("  {} {:<9}                      {:8.4f} {:9.4f} {:9.3f}\n",
                       kLegNames[j / kJointsPerLeg], kJointKindNames[j % kJointsPerLeg], st.q[j],
                       st.dq[j], st.tau[j]);
  }
  out += fmt::format("foot force (FL FR RL RR): {:.0f} {:.0f} {:.0f} {:.0f}\n", st.foot_force[0],
                     st.foot_force[1], st.foot_force[2], st.foot_force[3]);
  out += codec->DescribeLast();
  return 0;
}

}  // namespace morphd::clients
