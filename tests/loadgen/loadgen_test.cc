// The load generator against a real in-process server on 127.0.0.1: every request is
// accounted for (answered by status, late or lost) and the sessions end with it.
#include "loadgen/loadgen.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <string>
#include <thread>

#include "proto/wire.h"
#include "proto/wire.pb.h"
#include "server/server.h"
#include "tests/support/log_checked_test.h"

namespace morphd::loadgen {
namespace {

class LoadgenTest : public testing::LogCheckedTest {
 protected:
  // A server on 127.0.0.1 (any ports, no metrics) that takes `credential`; with a generous
  // deadline, so that a loaded CI machine does not matter to a protocol test.
  static proto::ServeConfig LocalServer(const std::string& credential) {
    proto::ServeConfig cfg;
    cfg.set_bind_address("127.0.0.1");
    cfg.set_tcp_port(0);
    cfg.set_udp_port(0);
    cfg.set_metrics_port(-1);
    cfg.set_credential(credential);
    cfg.mutable_scheduler()->set_deadline_ms(500);
    return cfg;
  }
  // `robots` virtual robots for `seconds` against `srv`, 0.1 s of warm-up, 1 s usable per reply.
  static LoadgenConfig LoadOn(const server::Server& srv, int robots, double seconds) {
    LoadgenConfig c;
    c.tcp_port = srv.tcp_port();
    c.credential = "lg";
    c.robots = robots;
    c.seconds = seconds;
    c.warmup_seconds = 0.1;
    c.usable_ms = 1000;
    return c;
  }
};

TEST_F(LoadgenTest, AccountsForEveryRequestOnASmallFleet) {
  for (const bool keep_awake : {false, true}) {
    SCOPED_TRACE(keep_awake ? "CPUs kept awake" : "plain");
    server::Server srv(LocalServer("lg"), models::Policy::CreateRandom(proto::ModelArchitecture(), 3));
    srv.Start();
    LoadgenConfig c = LoadOn(srv, 6, 0.6);
    c.keep_awake = keep_awake;
    const LoadgenResult r = RunLoad(c);
    ASSERT_TRUE(r.error.empty()) << r.error;
    // 6 robots x 50 Hz x 0.6 s, give or take the phase of each robot
    EXPECT_NEAR(static_cast<double>(r.sent), 180.0, 12.0);
    EXPECT_EQ(r.ok + r.degraded + r.shed + r.deadline_exceeded + r.invalid + r.other + r.lost, r.sent);
    EXPECT_EQ(r.rtt.count(), r.sent);
    EXPECT_EQ(r.invalid, 0u);
    EXPECT_GT(r.ok + r.degraded, 0u);  // under the thread sanitizer most replies degrade
    EXPECT_GT(r.mean_steps, 0.0);
    // Every answered request's reply carried the kernel's receive stamp.
    EXPECT_EQ(r.receive_lag.count(), r.sent - r.lost);
    EXPECT_GT(srv.metrics().requests.load(), r.sent);  // warm-up requests were served too
    // With keep_awake, one spinner per CPU this thread may use ran (at SCHED_IDLE).
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    ASSERT_EQ(::pthread_getaffinity_np(::pthread_self(), sizeof allowed, &allowed), 0);
    EXPECT_EQ(r.keep_awake_cpus, keep_awake ? CPU_COUNT(&allowed) : 0);
    // The CPU shares: the generator's threads worked, the in-process server did too (the whole
    // process used more than the generator), and nothing counts more cores than the machine has.
    EXPECT_GT(r.loadgen_cpu_cores, 0.0);
    EXPECT_GT(r.process_cpu_cores, r.loadgen_cpu_cores);
    EXPECT_LE(r.process_cpu_cores, std::thread::hardware_concurrency() + 0.25);
    // Goodbyes close the sessions
    for (int i = 0; i < 200 && srv.sessions() > 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_EQ(srv.sessions(), 0u);
    srv.Shutdown();
  }
}

// Heartbeats go one robot at a time, each after one of its sends, once a second: a run twice
// as long as the server's session timeout (only control frames keep a session; datagrams do
// not) keeps every session, so no reply is lost.
TEST_F(LoadgenTest, SessionsLiveThroughARunLongerThanTheSessionTimeout) {
  proto::ServeConfig cfg = LocalServer("lg");
  cfg.set_session_timeout_ms(1500);
  server::Server srv(cfg, models::Policy::CreateRandom(proto::ModelArchitecture(), 3));
  srv.Start();
  const LoadgenResult r = RunLoad(LoadOn(srv, 3, 3));
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_NEAR(static_cast<double>(r.sent), 450.0, 9.0);
  EXPECT_EQ(r.lost, 0u);
  EXPECT_EQ(r.ok + r.degraded, r.sent);
  srv.Shutdown();
}

TEST_F(LoadgenTest, ARefusedSessionIsAnErrorNotAFigure) {
  server::Server srv(LocalServer("right"), models::Policy::CreateRandom(proto::ModelArchitecture(), 3));
  srv.Start();
  LoadgenConfig c;  // the generator's own defaults otherwise
  c.tcp_port = srv.tcp_port();
  c.credential = "wrong";
  c.robots = 2;
  const LoadgenResult r = RunLoad(c);
  EXPECT_NE(r.error.find("REFUSAL_BAD_CREDENTIAL"), std::string::npos) << r.error;
  EXPECT_FALSE(Meets(r, CapacityCriteria()));
  srv.Shutdown();
}

TEST(LoadgenLateness, ALateReplyIsTheServersOnlyWhenItsOwnTimeExceededItsDeadline) {
  const int64_t usable = 10'000'000;  // 10 ms
  EXPECT_EQ(AttributeLate(9'000'000, usable, 9'500, 8), Lateness::kInTime);  // in time, whatever
  EXPECT_EQ(AttributeLate(10'000'000, usable, 0, 8), Lateness::kInTime);
  EXPECT_EQ(AttributeLate(10'000'001, usable, 8'001, 8), Lateness::kServer);
  EXPECT_EQ(AttributeLate(13'000'000, usable, 8'000, 8), Lateness::kOutside);  // met it exactly
  EXPECT_EQ(AttributeLate(13'000'000, usable, 700, 8), Lateness::kOutside);
  EXPECT_EQ(AttributeLate(13'000'000, usable, 4'500, 4), Lateness::kServer);  // a Hello's deadline
  // Late by no more than its own send lag: on time, the reply would have been in time.
  EXPECT_TRUE(LateBySendLag(12'000'000, 2'500'000, usable));
  EXPECT_FALSE(LateBySendLag(12'000'000, 1'500'000, usable));
  EXPECT_FALSE(LateBySendLag(9'000'000, 5'000'000, usable));  // not late at all
  // ... by no more than its send lag and the time it waited for the receiver together.
  EXPECT_TRUE(LateByOwnLag(12'000'000, 1'500'000, 600'000, usable));
  EXPECT_FALSE(LateByOwnLag(12'000'000, 1'500'000, 400'000, usable));
  EXPECT_TRUE(LateByOwnLag(12'000'000, 2'500'000, -1, usable));  // receive stamp unknown: send lag
  EXPECT_FALSE(LateByOwnLag(9'000'000, 0, 0, usable));
}

// A point of 1,000 replies at 1 ms with 5 late ones: the strict criterion fails it (0.5 % misses
// >= 0.1 %) whoever was late; with server_misses_only it passes when the 5 were late outside
// the server and still fails when the server was late, or when replies were lost.
TEST(LoadgenLateness, ServerMissesOnlyForgivesJustTheRepliesLateOutsideTheServer) {
  LoadgenResult r;
  r.robots = 20;
  r.sent = 1000;
  r.ok = 1000;
  for (int i = 0; i < 995; ++i) r.rtt.Record(1000);
  for (int i = 0; i < 5; ++i) r.rtt.Record(12000);
  r.late = 5;
  CapacityCriteria strict, server;
  server.server_misses_only = true;
  r.late_outside = 5;
  EXPECT_EQ(r.misses(), 5u);
  EXPECT_EQ(r.server_misses(), 0u);
  EXPECT_FALSE(Meets(r, strict));
  EXPECT_TRUE(Meets(r, server));
  r.late_outside = 2;
  r.late_server = 3;
  EXPECT_FALSE(Meets(r, server));  // 0.3 % caused by the server
  r.late_outside = 5;
  r.late_server = 0;
  r.lost = 3;  // nobody knows where these were lost: they count
  r.ok = 997;
  EXPECT_FALSE(Meets(r, server));
  r.lost = 0;
  r.ok = 1000;
  EXPECT_TRUE(Meets(r, server));
  for (int i = 0; i < 30; ++i) r.rtt.Record(15000);  // p99 over 10 ms: the bound stays
  r.sent = 1030;
  r.ok = 1030;
  r.late = r.late_outside = 35;
  EXPECT_FALSE(Meets(r, server));
}

// A stand-in server on 127.0.0.1 that answers every observation 15 ms after it came, claiming a
// receipt -> reply time of 9 ms (over its 8 ms deadline) for the first session and 1 ms for
// the second: every reply is late (usable 10 ms), the first session's in the server, the
// second's outside it, and the load generator must tell them apart from the replies alone.
TEST(LoadgenLateness, TheReceiverAttributesLateRepliesFromTheServersOwnTime) {
  const int tcp = ::socket(AF_INET, SOCK_STREAM, 0);
  const int udp = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(tcp, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::bind(udp, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(tcp, 4), 0);
  socklen_t len = sizeof a;
  sockaddr_in ta{}, ua{};
  ::getsockname(tcp, reinterpret_cast<sockaddr*>(&ta), &len);
  len = sizeof a;
  ::getsockname(udp, reinterpret_cast<sockaddr*>(&ua), &len);
  std::atomic<bool> stop{false};
  std::thread fake([&] {
    using Clock = std::chrono::steady_clock;
    std::vector<int> conns;
    wire::SessionKey keys[2];
    for (int i = 0; i < 2; ++i) {
      const int c = ::accept(tcp, nullptr, nullptr);
      conns.push_back(c);
      wire::FrameReader reader;
      std::string frame;
      char buf[4096];
      while (reader.Next(&frame) != wire::FrameReader::Result::kFrame) {
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) return;
        reader.Append(std::string_view(buf, static_cast<size_t>(n)));
      }
      keys[i].fill(static_cast<uint8_t>(i + 1));
      proto::ControlMessage m;
      auto* info = m.mutable_session();
      info->set_session_id(100 + i);
      info->set_session_key(std::string(keys[i].begin(), keys[i].end()));
      info->set_udp_port(ntohs(ua.sin_port));
      info->set_deadline_ms(8);
      std::string out;
      wire::AppendFrame(m, &out);
      ::send(c, out.data(), out.size(), MSG_NOSIGNAL);
    }
    struct Due {
      Clock::time_point at;
      sockaddr_in to;
      std::string datagram;
    };
    std::deque<Due> due;
    uint8_t b[4096];
    while (!stop.load()) {
      pollfd p{udp, POLLIN, 0};
      if (::poll(&p, 1, 1) > 0) {
        sockaddr_in from{};
        socklen_t fl = sizeof from;
        const ssize_t n = ::recvfrom(udp, b, sizeof b, 0, reinterpret_cast<sockaddr*>(&from), &fl);
        std::span<const uint8_t> d(b, n > 0 ? static_cast<size_t>(n) : 0);
        wire::DatagramHeader h;
        std::string_view payload;
        proto::Observation o;
        if (n > 0 && wire::PeekDatagram(d, wire::DatagramKind::kObservation, &h) == wire::DatagramError::kNone &&
            (h.session_id == 100 || h.session_id == 101) &&
            wire::OpenDatagram(d, keys[h.session_id - 100], &payload) == wire::DatagramError::kNone &&
            o.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
          proto::Action act;
          act.set_sequence(o.sequence());
          act.set_status(proto::ACTION_OK);
          act.set_steps_used(60);
          act.set_queue_us(200);
          act.set_compute_us(h.session_id == 100 ? 8800 : 800);
          Due x{Clock::now() + std::chrono::milliseconds(15), from, {}};
          wire::SealDatagram(wire::DatagramKind::kAction, h.session_id, keys[h.session_id - 100],
                             act.SerializeAsString(), &x.datagram);
          due.push_back(std::move(x));
        }
      }
      while (!due.empty() && due.front().at <= Clock::now()) {
        ::sendto(udp, due.front().datagram.data(), due.front().datagram.size(), 0,
                 reinterpret_cast<const sockaddr*>(&due.front().to), sizeof due.front().to);
        due.pop_front();
      }
    }
    for (int c : conns) ::close(c);
  });
  LoadgenConfig c;
  c.tcp_port = ntohs(ta.sin_port);
  c.robots = 2;
  c.seconds = 0.6;
  c.warmup_seconds = 0.1;
  c.usable_ms = 10;
  const LoadgenResult r = RunLoad(c);
  stop.store(true);
  fake.join();
  ::close(tcp);
  ::close(udp);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.server_deadline_ms, 8);
  EXPECT_NEAR(static_cast<double>(r.sent), 60.0, 4.0);
  EXPECT_EQ(r.ok + r.lost, r.sent);
  EXPECT_EQ(r.late, r.ok);  // 15 ms > 10 ms, every one
  EXPECT_EQ(r.late_server + r.late_outside, r.late);
  // Two robots at 50 Hz send the same count give or take one each.
  EXPECT_NEAR(static_cast<double>(r.late_server), r.late / 2.0, 2.0);
  EXPECT_NEAR(static_cast<double>(r.late_outside), r.late / 2.0, 2.0);
  EXPECT_GE(r.late_outside, 1u);
  EXPECT_EQ(r.server_misses(), r.late_server + r.lost);
  // Replies arrive >= 15 ms after their send: whatever the send lag, the round trip less the
  // send lag and 1 ms of server time leaves the 14 ms spent "outside" here.
  EXPECT_GE(r.late_transit_max_us, 13000.0);
  // Each late reply's own lags: explained by one of them alone means by both together.
  EXPECT_EQ(r.receive_lag.count(), r.ok);
  EXPECT_LE(r.late_outside_receive_lag, r.late_outside_own_lag);
  EXPECT_LE(r.late_outside_send_lag, r.late_outside_own_lag);
  EXPECT_LE(r.late_outside_own_lag, r.late_outside);
}

}  // namespace
}  // namespace morphd::loadgen
