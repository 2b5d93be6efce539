#include "loadgen/loadgen.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstring>
#include <memory>
#include <random>
#include <thread>
#include <unordered_map>

#include "proto/json.h"
#include "proto/logging.h"
#include "proto/observation.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::loadgen {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kRing = 512;  // in-flight requests remembered per robot (10 s at 50 Hz)
constexpr int kAhead = 64;  // datagrams sealed ahead of their send time, at most
constexpr int64_t kLookaheadNs = 2000000;  // ... and at most this far ahead
constexpr int kRecvBatch = 32;  // datagrams taken per receive call, at most

// `clock` (clock_gettime) in ns.
int64_t ClockNs(clockid_t clock) {
  timespec t;
  ::clock_gettime(clock, &t);
  return int64_t{t.tv_sec} * 1000000000 + t.tv_nsec;
}

// The generator's one clock: CLOCK_MONOTONIC in ns, and one timer path, absolute
// clock_nanosleep on that clock.
int64_t NowNs() { return ClockNs(CLOCK_MONOTONIC); }

// The clock the kernel stamps a received datagram with (SO_TIMESTAMPNS).
int64_t RealNs() { return ClockNs(CLOCK_REALTIME); }

void SleepUntilNs(int64_t t) {
  const timespec ts{static_cast<time_t>(t / 1000000000), static_cast<long>(t % 1000000000)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// A generator thread wakes when its timer says, not up to 50 us later (the default slack).
void TightTimerSlack() { ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL); }


proto::RobotProfile Profile(int i) {
  // Go1, Stoch 4, Stoch 5 (paper Table I), in turn
  static const double t[3][9] = {{0.40, 0.13, 0.08, 0.23, 0.24, 4.80, 0.51, 0.89, 0.16},
                                 {0.54, 0.20, 0.12, 0.30, 0.35, 9.75, 0.94, 2.49, 0.38},
                                 {0.67, 0.26, 0.135, 0.35, 0.35, 38.07, 2.61, 4.88, 1.5}};
  const double* v = t[i % 3];
  proto::RobotProfile p;
  p.set_body_length(v[0]);
  p.set_body_width(v[1]);
  p.set_abduction_length(v[2]);
  p.set_thigh_length(v[3]);
  p.set_shank_length(v[4]);
  p.set_base_mass(v[5]);
  p.set_abduction_mass(v[6]);
  p.set_thigh_mass(v[7]);
  p.set_shank_mass(v[8]);
  return p;
}

bool SendAll(int fd, const std::string& s) {
  size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return false;
    off += static_cast<size_t>(n);
  }
  return true;
}

struct Robot {
  int tcp = -1;
  uint64_t session = 0;
  wire::SessionKey key{};
  proto::Observation obs;
  double phase_s = 0;
  double deadline_ms = 0;  // SessionInfo.deadline_ms: what the server granted (receipt -> reply)
  std::unique_ptr<std::atomic<int64_t>[]> intended_ns;  // by sequence % kRing
  std::unique_ptr<std::atomic<int64_t>[]> send_lag_ns;  // how late the sender handed it over
  std::unique_ptr<std::atomic<uint64_t>[]> slot_seq;    // sequence the slot holds
};

// Opens one session; "" on success, else why not.
std::string Handshake(const LoadgenConfig& c, int index, sockaddr_in server, Robot* r,
                      uint16_t* udp_port) {
  r->tcp = ::socket(AF_INET, SOCK_STREAM, 0);
  if (::connect(r->tcp, reinterpret_cast<sockaddr*>(&server), sizeof server) != 0)
    return std::string("connect: ") + std::strerror(errno);
  int one = 1;
  ::setsockopt(r->tcp, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  proto::ControlMessage m;
  auto* h = m.mutable_hello();
  h->set_protocol_version(wire::kProtocolVersion);
  h->set_client_name("morphd-loadgen robot " + std::to_string(index));
  *h->mutable_profile() = Profile(index);
  h->set_credential(c.credential);
  h->set_layout_version(obs::kLayoutVersion);
  h->set_robot_name(index % 3 == 0 ? "go1" : index % 3 == 1 ? "stoch4" : "stoch5");
  if (c.requested_deadline_ms > 0) h->set_requested_deadline_ms(c.requested_deadline_ms);
  std::string frame;
  wire::AppendFrame(m, &frame);
  if (!SendAll(r->tcp, frame)) return "send hello failed";
  wire::FrameReader reader;
  std::string payload;
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (reader.Next(&payload) != wire::FrameReader::Result::kFrame) {
    pollfd p{r->tcp, POLLIN, 0};
    const int left = static_cast<int>(
        std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count());
    if (left <= 0 || ::poll(&p, 1, left) <= 0) return "no answer to hello";
    char buf[2048];
    const ssize_t n = ::recv(r->tcp, buf, sizeof buf, 0);
    if (n <= 0) return "connection closed during hello";
    reader.Append(std::string_view(buf, static_cast<size_t>(n)));
  }
  proto::ControlMessage reply;
  if (!reply.ParseFromString(payload)) return "unparsable answer to hello";
  if (reply.has_refusal())
    return "refused: " + proto::RefusalCode_Name(reply.refusal().code()) + ": " +
           reply.refusal().message();
  if (!reply.has_session() || reply.session().session_key().size() != wire::kKeySize)
    return "unexpected answer to hello";
  r->session = reply.session().session_id();
  r->deadline_ms = reply.session().deadline_ms();
  std::memcpy(r->key.data(), reply.session().session_key().data(), wire::kKeySize);
  *udp_port = static_cast<uint16_t>(reply.session().udp_port());
  return "";
}

// A robot's in-flight ring and its synthetic, plausible observation (fixed per robot; the
// server does not care what it says).
void PrepareRobot(std::mt19937_64& rng, Robot* r) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  r->intended_ns.reset(new std::atomic<int64_t>[kRing]);
  r->send_lag_ns.reset(new std::atomic<int64_t>[kRing]);
  r->slot_seq.reset(new std::atomic<uint64_t>[kRing]);
  for (int k = 0; k < kRing; ++k) {
    r->intended_ns[k].store(0);
    r->send_lag_ns[k].store(0);
    r->slot_seq[k].store(0);
  }
  for (int t = 0; t < obs::kHistoryLength; ++t)
    for (int j = 0; j < obs::kStepDim; ++j)
      r->obs.add_history(j == 2 ? -1.f : static_cast<float>(0.2 * (u01(rng) - 0.5)));
  r->obs.add_command(0.5f);
  r->obs.add_command(0.f);
  r->obs.add_command(0.f);
  r->obs.add_gait(0.5f);
  r->obs.add_gait(0.f);
  r->obs.add_gait(0.f);
}

// When the run's sends are due (NowNs), and what counts as measured and in time.
struct Schedule {
  int64_t t0_ns = 0, measure_from_ns = 0, t_end_ns = 0;
  int64_t period_ns = 0;
  int64_t usable_ns = 0;
};

// Counts one authenticated answer into `res` (received `lat` ns after its intended send; the
// receiver read it `recv_lag_ns` after the kernel queued it, -1 if unknown).
struct ReplyTally {
  double batch_sum = 0, steps_sum = 0;
  uint64_t batch_n = 0, steps_n = 0;
  void Record(const proto::Action& a, int64_t lat, int64_t usable_ns, int64_t send_lag_ns,
              int64_t recv_lag_ns, double deadline_ms, LoadgenResult* res) {
    const uint64_t server_us = uint64_t{a.queue_us()} + a.compute_us();
    if (a.status() == proto::ACTION_OK || a.status() == proto::ACTION_DEGRADED)
      res->server.Record(server_us);
    if (recv_lag_ns >= 0) res->receive_lag.Record(static_cast<uint64_t>(recv_lag_ns / 1000));
    if (a.batch_rows() > 0) {
      batch_sum += a.batch_rows();
      ++batch_n;
    }
    switch (a.status()) {
      case proto::ACTION_OK:
      case proto::ACTION_DEGRADED:
        (a.status() == proto::ACTION_OK ? res->ok : res->degraded)++;
        steps_sum += a.steps_used();
        ++steps_n;
        if (const Lateness l = AttributeLate(lat, usable_ns, server_us, deadline_ms);
            l != Lateness::kInTime) {
          ++res->late;
          res->late_send_lag_max_us = std::max(res->late_send_lag_max_us, send_lag_ns / 1000.0);
          if (l == Lateness::kServer) {
            ++res->late_server;
          } else {
            ++res->late_outside;
            if (LateBySendLag(lat, send_lag_ns, usable_ns)) ++res->late_outside_send_lag;
            if (recv_lag_ns >= 0 && LateBySendLag(lat, recv_lag_ns, usable_ns))
              ++res->late_outside_receive_lag;
            if (LateByOwnLag(lat, send_lag_ns, recv_lag_ns, usable_ns)) ++res->late_outside_own_lag;
            res->late_transit_max_us =
                std::max(res->late_transit_max_us,
                         (lat - send_lag_ns) / 1000.0 - static_cast<double>(server_us));
          }
        }
        res->rtt.Record(static_cast<uint64_t>(std::max<int64_t>(lat, 0) / 1000));
        break;
      case proto::ACTION_SHED: ++res->shed; res->rtt.RecordMissing(); break;
      case proto::ACTION_DEADLINE_EXCEEDED: ++res->deadline_exceeded; res->rtt.RecordMissing(); break;
      case proto::ACTION_INVALID_OBSERVATION: ++res->invalid; res->rtt.RecordMissing(); break;
      default: ++res->other; res->rtt.RecordMissing(); break;
    }
  }
};

// The receiver thread: authenticate, match to its intended send time, record, until `stop`.
// One blocking recvmmsg per wake-up takes every reply queued by then (MSG_WAITFORONE); the
// socket's receive timeout (20 ms) lets it look at `stop`. Each reply's latency is read at the
// return of that call; the kernel's receive stamp says how long it had waited for the thread.
void Receive(int udp, const std::unordered_map<uint64_t, int>& by_session,
             std::vector<Robot>& robots, const Schedule& s, const std::atomic<bool>& stop,
             std::atomic<uint64_t>& answered, LoadgenResult* res) {
  TightTimerSlack();
  constexpr size_t kCtl = CMSG_SPACE(sizeof(timespec));
  std::vector<uint8_t> bufs(kRecvBatch * wire::kMaxDatagram);
  std::vector<char> ctl(kRecvBatch * kCtl);
  std::vector<iovec> iov(kRecvBatch);
  std::vector<mmsghdr> mm(kRecvBatch);
  proto::Action a;
  ReplyTally tally;
  while (!stop.load(std::memory_order_relaxed)) {
    for (int j = 0; j < kRecvBatch; ++j) {
      iov[j] = {bufs.data() + j * wire::kMaxDatagram, wire::kMaxDatagram};
      mm[j] = {};
      mm[j].msg_hdr.msg_iov = &iov[j];
      mm[j].msg_hdr.msg_iovlen = 1;
      mm[j].msg_hdr.msg_control = ctl.data() + j * kCtl;
      mm[j].msg_hdr.msg_controllen = kCtl;
    }
    const int got = ::recvmmsg(udp, mm.data(), kRecvBatch, MSG_WAITFORONE, nullptr);
    if (got <= 0) continue;
    const int64_t now_ns = NowNs(), now_real = RealNs();
    for (int j = 0; j < got; ++j) {
      int64_t recv_lag = -1;
      for (cmsghdr* cm = CMSG_FIRSTHDR(&mm[j].msg_hdr); cm; cm = CMSG_NXTHDR(&mm[j].msg_hdr, cm))
        if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMPNS) {
          timespec ts;
          std::memcpy(&ts, CMSG_DATA(cm), sizeof ts);
          recv_lag = std::max<int64_t>(0, now_real - (int64_t{ts.tv_sec} * 1000000000 + ts.tv_nsec));
        }
      std::span<const uint8_t> d(bufs.data() + j * wire::kMaxDatagram, mm[j].msg_len);
      wire::DatagramHeader h;
      std::string_view payload;
      if (wire::PeekDatagram(d, wire::DatagramKind::kAction, &h) != wire::DatagramError::kNone)
        continue;
      auto it = by_session.find(h.session_id);
      if (it == by_session.end()) continue;
      Robot& r = robots[it->second];
      if (wire::OpenDatagram(d, r.key, &payload) != wire::DatagramError::kNone) continue;
      if (!a.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) continue;
      const int slot = static_cast<int>(a.sequence() % kRing);
      if (r.slot_seq[slot].load(std::memory_order_acquire) != a.sequence()) continue;
      const int64_t intended = r.intended_ns[slot].load(std::memory_order_relaxed);
      if (intended < s.measure_from_ns) continue;
      const int64_t send_lag = r.send_lag_ns[slot].load(std::memory_order_relaxed);
      r.slot_seq[slot].store(0, std::memory_order_relaxed);  // answered once
      answered.fetch_add(1, std::memory_order_relaxed);
      tally.Record(a, now_ns - intended, s.usable_ns, send_lag, recv_lag, r.deadline_ms, res);
    }
  }
  res->mean_batch_rows = tally.batch_n ? tally.batch_sum / tally.batch_n : 0;
  res->mean_steps = tally.steps_n ? tally.steps_sum / tally.steps_n : 0;
}

// CPU seconds `clock` has used (CLOCK_THREAD_CPUTIME_ID: the calling thread;
// CLOCK_PROCESS_CPUTIME_ID: every thread of the process).
double CpuSeconds(clockid_t clock) { return 1e-9 * static_cast<double>(ClockNs(clock)); }

// One robot's heartbeat on its control connection, without blocking (and drops what the
// server sent there).
void Heartbeat(const Robot& r, const std::string& frame) {
  char sink[4096];
  ::send(r.tcp, frame.data(), frame.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  while (::recv(r.tcp, sink, sizeof sink, MSG_DONTWAIT) > 0) {
  }
}

// A datagram sealed ahead of its send time.
struct Outgoing {
  int robot = 0;
  uint64_t seq = 0;
  int64_t intended_ns = 0;
  std::string datagram;
};

// The sender, on the fixed schedule (the calling thread): robots in phase order each period
// until t_end. The datagrams due within the next 2 ms (at most 64) are serialised and sealed
// while the thread is early, so that a wake-up only stamps and sends: everything due by then
// goes out in one sendmmsg (never a datagram before its time). Each robot's heartbeat (every
// second) follows one of its sends, so the heartbeats do not come all at once. Returns the
// measured sends; their lag behind the schedule goes into `lag`.
uint64_t Send(int udp, sockaddr_in data, std::vector<Robot>& robots, const Schedule& s,
              LatencyHistogram* lag) {
  TightTimerSlack();
  const size_t n = robots.size();
  std::vector<int> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return robots[a].phase_s < robots[b].phase_s; });
  std::vector<int64_t> first_ns(n);  // robot order[i]'s first send
  for (size_t i = 0; i < n; ++i)
    first_ns[i] = s.t0_ns + std::llround(robots[order[i]].phase_s * 1e9);
  // The events in time order: tick k of order[i] (phases lie within one period).
  uint64_t k = 0;
  size_t i = 0;
  auto next_due = [&] { return first_ns[i] + static_cast<int64_t>(k) * s.period_ns; };
  bool more = n > 0 && next_due() < s.t_end_ns;
  std::vector<Outgoing> ring(kAhead);
  for (auto& o : ring) o.datagram.reserve(wire::kMaxDatagram);
  size_t head = 0, count = 0;
  std::string payload;
  auto prepare = [&] {
    Outgoing& o = ring[(head + count) % kAhead];
    Robot& r = robots[order[i]];
    o.robot = order[i];
    o.seq = k + 1;
    o.intended_ns = next_due();
    r.obs.set_sequence(o.seq);
    r.obs.set_client_send_time_us(static_cast<uint64_t>(o.intended_ns / 1000));
    r.obs.SerializeToString(&payload);
    wire::SealDatagram(wire::DatagramKind::kObservation, r.session, r.key, payload, &o.datagram);
    ++count;
    if (++i == n) i = 0, ++k;
    more = next_due() < s.t_end_ns;
  };
  const uint64_t heartbeat_every =
      std::max<int64_t>(1, std::llround(1e9 / static_cast<double>(s.period_ns)));
  std::string heartbeat;
  {
    proto::ControlMessage hb;
    hb.mutable_heartbeat()->set_client_time_us(0);
    wire::AppendFrame(hb, &heartbeat);
  }
  std::vector<mmsghdr> mm(kAhead);
  std::vector<iovec> iov(kAhead);
  uint64_t measured = 0;
  for (;;) {
    const int64_t now = NowNs();
    while (more && count < kAhead && (count == 0 || next_due() <= now + kLookaheadNs)) prepare();
    if (count == 0) break;
    SleepUntilNs(ring[head].intended_ns);
    const int64_t before = NowNs();
    size_t m = 0;
    for (; m < count; ++m) {
      Outgoing& o = ring[(head + m) % kAhead];
      if (o.intended_ns > before) break;
      Robot& r = robots[o.robot];
      const int slot = static_cast<int>(o.seq % kRing);
      r.intended_ns[slot].store(o.intended_ns, std::memory_order_relaxed);
      // Stamped before the datagram is sent (the reply may beat a later stamp).
      r.send_lag_ns[slot].store(before - o.intended_ns, std::memory_order_relaxed);
      r.slot_seq[slot].store(o.seq, std::memory_order_release);
      iov[m] = {o.datagram.data(), o.datagram.size()};
      mm[m] = {};
      mm[m].msg_hdr.msg_name = &data;
      mm[m].msg_hdr.msg_namelen = sizeof data;
      mm[m].msg_hdr.msg_iov = &iov[m];
      mm[m].msg_hdr.msg_iovlen = 1;
    }
    for (size_t done = 0; done < m;) {
      const int sent = ::sendmmsg(udp, mm.data() + done, static_cast<unsigned>(m - done), 0);
      if (sent > 0) {
        done += static_cast<size_t>(sent);
      } else if (errno != EINTR) {
        ++done;  // not sent: counted as sent and then lost, as a dropped datagram would be
      }
    }
    const int64_t after = NowNs();
    for (size_t j = 0; j < m; ++j) {
      const Outgoing& o = ring[(head + j) % kAhead];
      if (o.intended_ns >= s.measure_from_ns) {
        ++measured;
        lag->Record(static_cast<uint64_t>((after - o.intended_ns) / 1000));
      }
      if (o.seq % heartbeat_every == 0) Heartbeat(robots[o.robot], heartbeat);  // keep the session alive
    }
    head = (head + m) % kAhead;
    count -= m;
  }
  return measured;
}

}  // namespace

KeepAwake::KeepAwake(bool on) {
  if (!on) return;
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (::pthread_getaffinity_np(::pthread_self(), sizeof allowed, &allowed) != 0) return;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (!CPU_ISSET(c, &allowed)) continue;
    threads_.emplace_back([this, c] {
      cpu_set_t one;
      CPU_ZERO(&one);
      CPU_SET(c, &one);
      ::pthread_setaffinity_np(::pthread_self(), sizeof one, &one);
      sched_param p{};
      const bool idle = ::pthread_setschedparam(::pthread_self(), SCHED_IDLE, &p) == 0;
      if (idle) running_.fetch_add(1);
      decided_.fetch_add(1);
      if (!idle) return;  // never spin at a priority that competes
      while (!stop_.load(std::memory_order_relaxed)) {
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#endif
      }
    });
  }
  // Report only once every spinner has decided (running() is read right after).
  while (decided_.load() < static_cast<int>(threads_.size())) std::this_thread::yield();
}

KeepAwake::~KeepAwake() {
  stop_.store(true);
  for (auto& t : threads_) t.join();
}

LoadgenResult RunLoad(const LoadgenConfig& c) {
  LoadgenResult res;
  res.robots = c.robots;
  sockaddr_in server{};
  server.sin_family = AF_INET;
  server.sin_port = htons(c.tcp_port);
  if (::inet_pton(AF_INET, c.host.c_str(), &server.sin_addr) != 1) {
    res.error = "host '" + c.host + "' is not an IPv4 address";
    return res;
  }
  // Sessions
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double period = 1.0 / c.rate_hz;
  std::vector<Robot> robots(c.robots);
  std::unordered_map<uint64_t, int> by_session;
  uint16_t udp_port = 0;
  for (int i = 0; i < c.robots; ++i) {
    Robot& r = robots[i];
    const std::string e = Handshake(c, i, server, &r, &udp_port);
    if (!e.empty()) {
      res.error = "robot " + std::to_string(i) + ": " + e;
      for (auto& x : robots)
        if (x.tcp >= 0) ::close(x.tcp);
      return res;
    }
    by_session[r.session] = i;
    if (i == 0) res.server_deadline_ms = r.deadline_ms;
    r.phase_s = u01(rng) * period;
    PrepareRobot(rng, &r);
  }
  const int udp = ::socket(AF_INET, SOCK_DGRAM, 0);
  int buf = 4 << 20;
  ::setsockopt(udp, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
  ::setsockopt(udp, SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
  int one = 1;
  ::setsockopt(udp, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);  // receive lag
  const timeval rcv_timeout{0, 20000};                                 // the receiver looks at `stop`
  ::setsockopt(udp, SOL_SOCKET, SO_RCVTIMEO, &rcv_timeout, sizeof rcv_timeout);
  sockaddr_in data = server;
  data.sin_port = htons(udp_port);

  Schedule s;
  s.period_ns = std::llround(period * 1e9);
  s.t0_ns = NowNs() + 20000000;
  s.measure_from_ns = s.t0_ns + std::llround(c.warmup_seconds * 1e9);
  s.t_end_ns = s.measure_from_ns + std::llround(c.seconds * 1e9);
  s.usable_ns = static_cast<int64_t>(c.usable_ms * 1e6);

  std::atomic<bool> stop{false};
  std::atomic<uint64_t> answered{0};
  LatencyHistogram lag;
  uint64_t measured = 0;
  {
    const KeepAwake awake(c.keep_awake);
    const int64_t wall0 = NowNs();
    const double process0 = CpuSeconds(CLOCK_PROCESS_CPUTIME_ID);
    const double sender0 = CpuSeconds(CLOCK_THREAD_CPUTIME_ID);
    double receiver_cpu_s = 0;
    std::thread receiver([&] {
      const double t0 = CpuSeconds(CLOCK_THREAD_CPUTIME_ID);
      Receive(udp, by_session, robots, s, stop, answered, &res);
      receiver_cpu_s = CpuSeconds(CLOCK_THREAD_CPUTIME_ID) - t0;
    });
    measured = Send(udp, data, robots, s, &lag);
    // Drain late replies, then stop
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    stop.store(true);
    receiver.join();
    const double sender_cpu_s = CpuSeconds(CLOCK_THREAD_CPUTIME_ID) - sender0;
    const double wall_s = 1e-9 * static_cast<double>(NowNs() - wall0);
    if (wall_s > 0) {
      res.loadgen_cpu_cores = (sender_cpu_s + receiver_cpu_s) / wall_s;
      res.process_cpu_cores = (CpuSeconds(CLOCK_PROCESS_CPUTIME_ID) - process0) / wall_s;
    }
    res.keep_awake_cpus = awake.running();
  }
  res.sent = measured;
  res.lost = measured - std::min(measured, answered.load());
  for (uint64_t i = 0; i < res.lost; ++i) res.rtt.RecordMissing();
  res.send_lag_p99_us = lag.QuantileUs(0.99);
  res.receive_lag_p99_us = res.receive_lag.QuantileUs(0.99);
  // Goodbye
  proto::ControlMessage bye;
  bye.mutable_goodbye()->set_reason("loadgen done");
  std::string f;
  wire::AppendFrame(bye, &f);
  for (auto& r : robots) {
    ::send(r.tcp, f.data(), f.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    ::close(r.tcp);
  }
  ::close(udp);
  return res;
}

Lateness AttributeLate(int64_t latency_ns, int64_t usable_ns, uint64_t server_us, double deadline_ms) {
  if (latency_ns <= usable_ns) return Lateness::kInTime;
  return static_cast<double>(server_us) > 1000.0 * deadline_ms ? Lateness::kServer
                                                               : Lateness::kOutside;
}

bool LateBySendLag(int64_t latency_ns, int64_t send_lag_ns, int64_t usable_ns) {
  return latency_ns > usable_ns && latency_ns - send_lag_ns <= usable_ns;
}

bool LateByOwnLag(int64_t latency_ns, int64_t send_lag_ns, int64_t receive_lag_ns,
                  int64_t usable_ns) {
  return LateBySendLag(latency_ns, send_lag_ns + std::max<int64_t>(receive_lag_ns, 0), usable_ns);
}

bool Meets(const LoadgenResult& r, const CapacityCriteria& c) {
  const double misses = c.server_misses_only ? r.server_miss_fraction() : r.miss_fraction();
  return r.error.empty() && r.sent > 0 && r.p_ms(0.99) <= c.p99_ms &&
         misses < c.max_miss_fraction && r.degraded_fraction() <= c.max_degraded_fraction;
}

std::vector<LoadgenResult> Sweep(LoadgenConfig config, const std::vector<int>& counts,
                                 const CapacityCriteria& c, int patience,
                                 void (*on_point)(const LoadgenResult&, void*), void* user,
                                 bool retry_failed) {
  std::vector<LoadgenResult> out;
  int fails = 0;
  for (int n : counts) {
    config.robots = n;
    config.seed = config.seed * 6364136223846793005ull + 1442695040888963407ull;
    out.push_back(RunLoad(config));
    if (retry_failed && out.back().error.empty() && !Meets(out.back(), c)) {
      config.seed = config.seed * 6364136223846793005ull + 1442695040888963407ull;
      LoadgenResult again = RunLoad(config);
      const bool better = Meets(again, c) || (again.error.empty() &&
                                              again.miss_fraction() < out.back().miss_fraction());
      if (better) out.back() = std::move(again);
    }
    if (on_point) on_point(out.back(), user);
    if (!out.back().error.empty()) break;
    fails = Meets(out.back(), c) ? 0 : fails + 1;
    if (fails >= patience) break;
  }
  return out;
}

int Knee(const std::vector<LoadgenResult>& points, const CapacityCriteria& c, bool strict) {
  int knee = 0;
  for (const auto& p : points) {
    if (!Meets(p, c)) {
      if (strict) break;
      continue;
    }
    knee = std::max(knee, p.robots);
  }
  return knee;
}

proto::LoadgenPoint PointMessage(const LoadgenResult& r) {
  auto ms = [&](double q) {
    const double v = r.p_ms(q);
    return v >= LatencyHistogram::kMissingUs / 1000.0 ? -1.0 : json::Fixed(v, 3);  // -1: among the misses
  };
  proto::LoadgenPoint p;
  p.set_robots(r.robots);
  p.set_sent(r.sent);
  p.set_p50_ms(ms(0.5));
  p.set_p90_ms(ms(0.9));
  p.set_p99_ms(ms(0.99));
  p.set_p999_ms(ms(0.999));
  p.set_max_ms(json::Fixed(r.rtt.max_us() / 1000.0, 3));
  p.set_miss_fraction(json::Fixed(r.miss_fraction(), 5));
  p.set_degraded_fraction(json::Fixed(r.degraded_fraction(), 5));
  p.set_ok(r.ok);
  p.set_degraded(r.degraded);
  p.set_late(r.late);
  p.set_lost(r.lost);
  p.set_shed(r.shed);
  p.set_deadline_exceeded(r.deadline_exceeded);
  p.set_mean_batch_rows(json::Fixed(r.mean_batch_rows, 2));
  p.set_mean_steps(json::Fixed(r.mean_steps, 2));
  p.set_send_lag_p99_us(json::Fixed(r.send_lag_p99_us, 0));
  p.set_server_p99_ms(json::Fixed(r.server.QuantileUs(0.99) / 1000.0, 3));
  p.set_late_server(r.late_server);
  p.set_late_outside(r.late_outside);
  p.set_late_outside_send_lag(r.late_outside_send_lag);
  p.set_late_send_lag_max_ms(json::Fixed(r.late_send_lag_max_us / 1000.0, 3));
  p.set_late_transit_max_ms(json::Fixed(r.late_transit_max_us / 1000.0, 3));
  p.set_server_miss_fraction(json::Fixed(r.server_miss_fraction(), 5));
  p.set_server_deadline_ms(r.server_deadline_ms);
  p.set_receive_lag_p99_us(json::Fixed(r.receive_lag_p99_us, 0));
  p.set_late_outside_receive_lag(r.late_outside_receive_lag);
  p.set_late_outside_own_lag(r.late_outside_own_lag);
  if (r.keep_awake_cpus > 0) p.set_keep_awake_cpus(r.keep_awake_cpus);
  p.set_loadgen_cpu_cores(json::Fixed(r.loadgen_cpu_cores, 3));
  p.set_process_cpu_cores(json::Fixed(r.process_cpu_cores, 3));
  if (!r.error.empty()) p.set_error(r.error);
  return p;
}

}  // namespace morphd::loadgen
