// Hostile peers against the real server on 127.0.0.1 (issue 18): descriptor exhaustion,
// connections without a Hello, requested deadlines out of range, one session's misses, notices
// only to open sessions.
#include "tests/server/server_fixture.h"

#include <algorithm>

#include "tests/support/time_scale.h"

namespace morphd::server {
namespace {

using namespace test;  // NOLINT: the fixture's helpers
using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

// --- hostile peers (issue 18) ---------------------------------------------------------------

// Process CPU time (all threads), seconds.
double CpuSeconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

int CountLines(const std::vector<testing::CapturedLine>& lines, const std::string& needle) {
  int n = 0;
  for (const auto& l : lines) n += l.text.find(needle) != std::string::npos;
  return n;
}

TEST_F(ServerTest, DescriptorExhaustionBacksOffQuietlyAndRecovers) {
  auto cfg = TestConfig();
  cfg.set_metrics_port(-1);
  StartServer(cfg);
  // One robot walks already (its session and UDP socket are open); three more will connect
  // once this process's descriptor table is full (their sockets are made now).
  auto walking = Connect(testing::Go1Profile());
  std::vector<int> late;
  for (int i = 0; i < 3; ++i) late.push_back(::socket(AF_INET, SOCK_STREAM, 0));
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &old), 0);
  rlimit low = old;
  low.rlim_cur = std::min<rlim_t>(old.rlim_cur, 2048);
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &low), 0);
  std::vector<int> filler;
  for (int fd; (fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC)) >= 0;) filler.push_back(fd);
  ASSERT_EQ(errno, EMFILE);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(server_->tcp_port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  for (int fd : late)  // completed by the kernel into the backlog; accept() now fails EMFILE
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const double cpu0 = CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  // Meanwhile the robot with a session is served as usual (it needs no new descriptor).
  int ok = 0;
  for (uint64_t seq = 1; seq <= 40; ++seq) {
    walking->SendObservation(RandomObservation(seq, seq));
    auto a = walking->ReadAction();
    ok += a && a->status() == proto::ACTION_OK;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = (CpuSeconds() - cpu0) / seconds;
  const int lines = CountLines(Lines(), "accept failed");
  const uint64_t errors = server_->metrics().accept_errors.load();
  for (int fd : filler) ::close(fd);
  ::setrlimit(RLIMIT_NOFILE, &old);
  std::printf("descriptor exhaustion, %.2f s: %d log lines, %llu accept errors, CPU %.1f %% of a "
              "core (serving included); the robot with a session: %d/40 OK\n",
              seconds, lines, static_cast<unsigned long long>(errors), 100 * cpu, ok);
  EXPECT_EQ(ok, 40);
  EXPECT_LE(lines, 2) << "accept errors are logged at a limited rate";
  EXPECT_GE(errors, 1u);
  EXPECT_LE(errors, 40u) << "the accept loop backs off";
  // Serving the robot is most of it, and a sanitizer multiplies that: the bound scales with
  // MORPHD_TEST_TIME_SCALE up to 0.9 of a core (an accept loop that spins takes a whole one).
  EXPECT_LT(cpu, std::min(0.9, 0.25 * testing::TimeScale()));
  // Once descriptors are free again the waiting robots are accepted (within the 1 s back-off).
  for (int i = 0; i < 300 && server_->metrics().pending_connections.load() < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(server_->metrics().pending_connections.load(), 3);
  for (int fd : late) ::close(fd);
  ExpectLog(spdlog::level::warn, "accept failed");
}

TEST_F(ServerTest, ConnectionsWithoutHelloAreBoundedPerAddressAndInTotal) {
  auto cfg = TestConfig();
  cfg.set_max_pending_per_address(3);
  cfg.set_max_pending_connections(5);
  StartServer(cfg);
  std::vector<std::unique_ptr<TestClient>> idle;
  for (int i = 0; i < 3; ++i) idle.push_back(std::make_unique<TestClient>(server_->tcp_port()));
  for (int i = 0; i < 100 && server_->metrics().pending_connections.load() < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->metrics().pending_connections.load(), 3);
  // The fourth from the same address is refused at once, with a typed refusal.
  {
    TestClient extra(server_->tcp_port());
    auto r = extra.ReadFrame(1000);
    ASSERT_TRUE(r && r->has_refusal()) << (r ? r->DebugString() : "nothing");
    EXPECT_EQ(r->refusal().code(), proto::REFUSAL_SERVER_FULL);
    EXPECT_NE(r->refusal().message().find("awaiting a Hello"), std::string::npos) << r->refusal().message();
    EXPECT_TRUE(extra.WaitClosed());
  }
  // Another address (127.0.0.2, also loopback) still gets in, up to the total.
  auto from = [&](const char* addr) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    ::inet_pton(AF_INET, addr, &src.sin_addr);
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src), 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(server_->tcp_port());
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to), 0);
    return fd;
  };
  const int b1 = from("127.0.0.2"), b2 = from("127.0.0.2");
  for (int i = 0; i < 100 && server_->metrics().pending_connections.load() < 5; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->metrics().pending_connections.load(), 5);
  const int b3 = from("127.0.0.3");  // over the total: closed after a refusal
  char buf[512];
  pollfd p{b3, POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 2000), 1);
  EXPECT_GT(::recv(b3, buf, sizeof buf, 0), 0);
  // A Hello frees its place: a session is not pending.
  auto m = idle[0]->Handshake(MakeHello(testing::Go1Profile(), kCred));
  ASSERT_TRUE(m.has_session());
  for (int i = 0; i < 100 && server_->metrics().pending_connections.load() > 4; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->metrics().pending_connections.load(), 4);
  TestClient again(server_->tcp_port());
  EXPECT_TRUE(again.Handshake(MakeHello(testing::Go1Profile(), kCred)).has_session());
  EXPECT_GE(server_->metrics().connections_refused.load(), 2u);
  ExpectLog(spdlog::level::warn, "too many connections awaiting a Hello");
  ::close(b1);
  ::close(b2);
  ::close(b3);
}

TEST_F(ServerTest, RequestedDeadlinesOutsideTheRangeAreRefused) {
  auto cfg = TestConfig();
  cfg.set_min_deadline_ms(1);
  StartServer(cfg);
  std::string msg;
  for (double d : {1e-300, 0.5, -1.0, std::nan(""), HUGE_VAL}) {
    auto h = MakeHello(testing::Go1Profile(), kCred);
    h.set_requested_deadline_ms(d);
    EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_MALFORMED) << d;
    EXPECT_NE(msg.find("requested_deadline_ms"), std::string::npos) << msg;
  }
  // Inside the range it is granted; above, the server's deadline is granted; 0 = default.
  for (auto [ask, granted] : {std::pair{1.0, 1.0}, {25.0, 25.0}, {1e9, 2000.0}, {0.0, 2000.0}}) {
    TestClient c(server_->tcp_port());
    auto h = MakeHello(testing::Go1Profile(), kCred);
    h.set_requested_deadline_ms(ask);
    auto r = c.Handshake(h);
    ASSERT_TRUE(r.has_session()) << ask << " " << r.DebugString();
    EXPECT_DOUBLE_EQ(r.session().deadline_ms(), granted) << ask;
  }
}

TEST_F(ServerTest, OneSessionsMissesDoNotChangeWhatOthersAreTold) {
  auto cfg = TestConfig();
  cfg.set_min_deadline_ms(0.001);  // lets one robot ask for a deadline nothing can meet
  StartServer(cfg);
  auto calm = Connect(testing::Go1Profile());
  TestClient tight(server_->tcp_port());
  auto h = MakeHello(testing::Stoch5Profile(), kCred);
  h.set_requested_deadline_ms(0.001);
  ASSERT_TRUE(tight.Handshake(h).has_session());
  int missed = 0;
  for (uint64_t seq = 1; seq <= 20; ++seq) {
    tight.SendObservation(RandomObservation(seq, seq));
    auto a = tight.ReadAction();
    ASSERT_TRUE(a);
    missed += a->status() == proto::ACTION_DEADLINE_EXCEEDED || a->status() == proto::ACTION_DEGRADED;
  }
  calm->SendObservation(RandomObservation(1, 99));
  auto a = calm->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  EXPECT_EQ(missed, 20);
  // Two load-watch ticks later: no notice to anyone, the server still says SERVING.
  for (auto* c : {calm.get(), &tight}) {
    auto m = c->ReadFrame(700);
    EXPECT_FALSE(m && m->has_notice()) << m->DebugString();
    proto::ControlMessage hr;
    hr.mutable_health_request();
    c->SendFrame(hr);
    auto health = c->ReadFrame();
    ASSERT_TRUE(health && health->has_health());
    EXPECT_EQ(health->health().state(), proto::SERVER_SERVING);
  }
  EXPECT_EQ(server_->state(), proto::SERVER_SERVING);
}

TEST_F(ServerTest, NoticesGoOnlyToOpenSessions) {
  StartServer(TestConfig());
  auto robot = Connect(testing::Go1Profile());
  TestClient stranger(server_->tcp_port());  // connected, no Hello yet
  for (int i = 0; i < 100 && server_->metrics().pending_connections.load() < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  server_->Reload(RandomPolicy(8));
  auto n = robot->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice());
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_MODEL_RELOADED);
  // The stranger was told nothing; its first frame is still the answer to its Hello.
  auto r = stranger.Handshake(MakeHello(testing::Go1Profile(), kCred));
  EXPECT_TRUE(r.has_session()) << r.DebugString();
  // At shutdown a connection without a session gets a refusal, not a notice or goodbye.
  TestClient late(server_->tcp_port());
  for (int i = 0; i < 100 && server_->metrics().pending_connections.load() < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  server_->Shutdown();
  auto f = late.ReadFrame(2000);
  ASSERT_TRUE(f && f->has_refusal()) << (f ? f->DebugString() : "nothing");
  EXPECT_EQ(f->refusal().code(), proto::REFUSAL_SHUTTING_DOWN);
}

}  // namespace
}  // namespace morphd::server
