// End to end on 127.0.0.1 with real sockets: sessions, batched actions equal to a direct call
// of the sampler, deadline degradation, shedding, every bad-input class, reload, metrics,
// graceful shutdown. Uses small random policies (Policy::CreateRandom) so the suite is fast.
#include "server/server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <thread>

#include "proto/robot.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "proto/wire.h"
#include "server/session.h"
#include "tests/server/test_client.h"
#include "tests/server/test_pki.h"
#include "tests/support/log_checked_test.h"

namespace morphd::server {
namespace {

using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

constexpr char kCred[] = "test-credential";

proto::ServeConfig TestConfig() {
  proto::ServeConfig c;
  c.set_bind_address("127.0.0.1");
  c.set_tcp_port(0);
  c.set_udp_port(0);
  c.set_metrics_port(0);
  c.set_credential(kCred);
  c.mutable_scheduler()->set_max_batch(16);
  c.mutable_scheduler()->set_deadline_ms(2000);  // no degradation unless a test asks
  c.mutable_log()->set_level("info");
  return c;
}

std::shared_ptr<const models::Policy> RandomPolicy(uint64_t seed) {
  proto::ModelArchitecture arch;  // the paper's sizes
  return models::Policy::CreateRandom(arch, seed);
}

obs::PolicyInput InputOf(const proto::Observation& o, const proto::RobotProfile& p) {
  obs::PolicyInput in;
  std::copy(o.history().begin(), o.history().end(), in.history.begin());
  std::copy(o.command().begin(), o.command().end(), in.command.begin());
  std::copy(o.gait().begin(), o.gait().end(), in.gait.begin());
  in.profile = ProfileVector(p);
  return in;
}

// The action the server must send for (session, observation): a direct sampler call.
std::array<float, 12> DirectAction(const models::Policy& policy, const models::SampleOptions& base,
                                   uint64_t session, const proto::Observation& o,
                                   const proto::RobotProfile& p) {
  models::Workspace ws(policy, 1);
  models::SampleOptions opt = base;
  opt.seed = wire::RequestSeed(session, o.sequence());
  std::array<float, 12> out{};
  EXPECT_TRUE(models::Sample(policy, ws, InputOf(o, p), opt, out));
  return out;
}

class ServerTest : public testing::LogCheckedTest {
 protected:
  void StartServer(const proto::ServeConfig& c, uint64_t model_seed = 7) {
    policy_ = RandomPolicy(model_seed);
    server_ = std::make_unique<Server>(c, policy_);
    server_->Start();
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
    server_.reset();
    LogCheckedTest::TearDown();
  }
  std::unique_ptr<TestClient> Connect(const proto::RobotProfile& p) {
    auto c = std::make_unique<TestClient>(server_->tcp_port());
    auto r = c->Handshake(MakeHello(p, kCred));
    EXPECT_TRUE(r.has_session()) << r.DebugString();
    return c;
  }
  proto::RefusalCode RefusalFor(const proto::Hello& h, std::string* message = nullptr) {
    TestClient c(server_->tcp_port());
    auto r = c.Handshake(h);
    EXPECT_TRUE(r.has_refusal()) << r.DebugString();
    if (message) *message = r.refusal().message();
    EXPECT_TRUE(c.WaitClosed());
    return r.refusal().code();
  }
  uint64_t Drops(DropReason r) { return server_->metrics().drops(r); }
  // One GET on the metrics port: the whole response (status line, head, body).
  std::string HttpGet(const std::string& path) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(server_->metrics_port());
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const std::string req = "GET " + path + " HTTP/1.1\r\nHost: x\r\n\r\n";
    ::send(fd, req.data(), req.size(), 0);
    std::string resp;
    char buf[4096];
    ssize_t n;
    while ((n = ::recv(fd, buf, sizeof buf, 0)) > 0) resp.append(buf, n);
    ::close(fd);
    return resp;
  }

  std::shared_ptr<const models::Policy> policy_;
  std::unique_ptr<Server> server_;
};

TEST(ReplayWindowTest, AcceptsOnceAndNamesReplayAndStale) {
  ReplayWindow w;
  EXPECT_EQ(w.Check(0), SequenceCheck::kMissing);
  EXPECT_EQ(w.Check(5), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(5), SequenceCheck::kReplay);
  EXPECT_EQ(w.Check(4), SequenceCheck::kStale);
  EXPECT_EQ(w.Check(7), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(5), SequenceCheck::kReplay);
  EXPECT_EQ(w.Check(6), SequenceCheck::kStale);
  EXPECT_EQ(w.Check(1000), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(7), SequenceCheck::kStale);  // out of the 64 window: cannot tell, refused
}

TEST_F(ServerTest, SessionInfoAnnouncesTheModelAndLayout) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  EXPECT_NE(c->session_id(), 0u);
  EXPECT_EQ(c->info().model_identity(), policy_->identity());
  EXPECT_EQ(c->info().layout_version(), static_cast<uint32_t>(obs::kLayoutVersion));
  EXPECT_EQ(c->info().udp_port(), server_->udp_port());
  EXPECT_EQ(c->info().diffusion_steps(), 60u);
  EXPECT_EQ(c->info().sampler(), "ddpm");
  EXPECT_DOUBLE_EQ(c->info().deadline_ms(), 2000);
  EXPECT_EQ(server_->sessions(), 1u);
  // Heartbeat and health
  proto::ControlMessage hb;
  hb.mutable_heartbeat()->set_client_time_us(99);
  c->SendFrame(hb);
  auto ack = c->ReadFrame();
  ASSERT_TRUE(ack && ack->has_heartbeat_ack());
  EXPECT_EQ(ack->heartbeat_ack().client_time_us(), 99u);
  proto::ControlMessage hr;
  hr.mutable_health_request();
  c->SendFrame(hr);
  auto health = c->ReadFrame();
  ASSERT_TRUE(health && health->has_health());
  EXPECT_EQ(health->health().state(), proto::SERVER_SERVING);
  EXPECT_EQ(health->health().sessions(), 1u);
  // Goodbye ends the session
  proto::ControlMessage bye;
  bye.mutable_goodbye()->set_reason("done");
  c->SendFrame(bye);
  EXPECT_TRUE(c->WaitClosed());
  for (int i = 0; i < 100 && server_->sessions() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, BatchedActionsEqualDirectSamplerCallsAcrossRobots) {
  StartServer(TestConfig());
  const std::vector<proto::RobotProfile> profiles = {testing::Go1Profile(), testing::Stoch4Profile(),
                                                     testing::Stoch5Profile(), testing::Go1Profile()};
  std::vector<std::unique_ptr<TestClient>> clients;
  for (const auto& p : profiles) clients.push_back(Connect(p));
  const auto opts = server_->scheduler().options();
  uint32_t max_rows = 0;
  for (uint64_t seq = 1; seq <= 6; ++seq) {
    std::vector<proto::Observation> sent;
    for (size_t i = 0; i < clients.size(); ++i) {  // all robots at once
      sent.push_back(RandomObservation(seq, 100 * seq + i));
      clients[i]->SendObservation(sent.back());
    }
    for (size_t i = 0; i < clients.size(); ++i) {
      auto a = clients[i]->ReadAction();
      ASSERT_TRUE(a) << "no reply for robot " << i << " seq " << seq;
      ASSERT_EQ(a->status(), proto::ACTION_OK) << a->detail();
      EXPECT_EQ(a->sequence(), seq);
      EXPECT_EQ(a->client_send_time_us(), 1000 + seq);
      EXPECT_EQ(a->steps_used(), 60u);
      ASSERT_EQ(a->joint_targets_size(), 12);
      max_rows = std::max(max_rows, a->batch_rows());
      const auto want = DirectAction(*policy_, opts, clients[i]->session_id(), sent[i], profiles[i]);
      for (int j = 0; j < 12; ++j)
        EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5) << "robot " << i << " joint " << j;
    }
  }
  // Under concurrency the batches really held more than one row
  EXPECT_GT(max_rows, 1u);
  EXPECT_GT(server_->metrics().batch_rows.Quantile(1.0), 1.0);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_OK), 24u);
  EXPECT_EQ(server_->metrics().deadline_misses.load(), 0u);
}

TEST_F(ServerTest, DdimServesItsStepsAndMatchesTheSampler) {
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_sampler("ddim");
  cfg.mutable_scheduler()->set_steps(10);
  StartServer(cfg);
  auto c = Connect(testing::Stoch5Profile());
  const auto o = RandomObservation(3, 42);
  c->SendObservation(o);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  ASSERT_EQ(a->status(), proto::ACTION_OK);
  EXPECT_EQ(a->steps_used(), 10u);
  const auto want = DirectAction(*policy_, server_->scheduler().options(), c->session_id(), o,
                                 testing::Stoch5Profile());
  for (int j = 0; j < 12; ++j) EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5);
}

TEST_F(ServerTest, TightDeadlinesDegradeToFewerStepsAndSaySo) {
  auto cfg = TestConfig();
  cfg.set_min_deadline_ms(0.001);  // the deadline below may be under the default 1 ms floor
  StartServer(cfg);
  // Each robot asks for a deadline that fits about 15 of the 60 steps at 8 rows, measured on
  // this machine (so the test holds on a fast CI box and under the thread sanitizer alike).
  const double deadline_ms = 15 * server_->scheduler().PredictIterationUs(8) / 1000.0;
  std::vector<std::unique_ptr<TestClient>> clients;
  for (int i = 0; i < 8; ++i) {
    clients.push_back(std::make_unique<TestClient>(server_->tcp_port()));
    auto h = MakeHello(testing::Go1Profile(), kCred);
    h.set_requested_deadline_ms(deadline_ms);
    auto r = clients.back()->Handshake(h);
    ASSERT_TRUE(r.has_session());
    EXPECT_DOUBLE_EQ(r.session().deadline_ms(), deadline_ms);  // granted: less than the server's
  }
  int degraded = 0, answered = 0;
  for (uint64_t seq = 1; seq <= 5; ++seq) {
    for (size_t i = 0; i < clients.size(); ++i)
      clients[i]->SendObservation(RandomObservation(seq, seq * 10 + i));
    for (auto& c : clients) {
      auto a = c->ReadAction();
      ASSERT_TRUE(a) << "every request gets a typed answer";
      ++answered;
      if (a->status() == proto::ACTION_DEGRADED) {
        ++degraded;
        EXPECT_LT(a->steps_used(), 60u);
        EXPECT_GE(a->steps_used(), 1u);
        ASSERT_EQ(a->joint_targets_size(), 12);
        for (float v : a->joint_targets()) EXPECT_TRUE(std::isfinite(v));
      } else {
        EXPECT_TRUE(a->status() == proto::ACTION_OK || a->status() == proto::ACTION_DEADLINE_EXCEEDED)
            << proto::ActionStatus_Name(a->status());
      }
    }
  }
  EXPECT_EQ(answered, 40);
  EXPECT_GT(degraded, 0);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_DEGRADED), static_cast<uint64_t>(degraded));
  EXPECT_NE(server_->metrics().Render().find("morphd_degraded_total " + std::to_string(degraded)),
            std::string::npos);
}

TEST_F(ServerTest, OverloadIsShedWithATypedStatus) {
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_max_batch(1);
  cfg.mutable_scheduler()->set_queue_limit(1);
  StartServer(cfg);
  std::vector<std::unique_ptr<TestClient>> clients;
  for (int i = 0; i < 6; ++i) clients.push_back(Connect(testing::Go1Profile()));
  for (size_t i = 0; i < clients.size(); ++i) clients[i]->SendObservation(RandomObservation(1, i));
  int ok = 0, shed = 0;
  for (auto& c : clients) {
    auto a = c->ReadAction();
    ASSERT_TRUE(a);
    if (a->status() == proto::ACTION_OK) ++ok;
    if (a->status() == proto::ACTION_SHED) {
      ++shed;
      EXPECT_EQ(a->joint_targets_size(), 0);
      EXPECT_FALSE(a->detail().empty());
    }
  }
  EXPECT_EQ(ok + shed, 6);
  EXPECT_GE(shed, 1);
  EXPECT_GE(ok, 1);
  // The load watch notices within 250 ms and tells the robots
  bool notice = false;
  for (int i = 0; i < 4 && !notice; ++i) {
    auto m = clients[0]->ReadFrame(500);
    notice = m && m->has_notice() && m->notice().kind() == proto::NOTICE_SHEDDING_LOAD;
  }
  EXPECT_TRUE(notice);
  ExpectLog(spdlog::level::warn, "overloaded");
}

TEST_F(ServerTest, BadDatagramsAreDroppedAndCountedByReason) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  const std::string good = c->Seal(RandomObservation(1, 1));
  auto expect_drop = [&](const std::string& bytes, DropReason r) {
    const uint64_t before = Drops(r);
    c->SendDatagram(bytes);
    for (int i = 0; i < 200 && Drops(r) == before; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    EXPECT_EQ(Drops(r), before + 1) << DropReasonName(r);
  };
  expect_drop(good.substr(0, 20), DropReason::kTooShort);
  expect_drop(std::string(5000, 'M'), DropReason::kTooLong);
  std::string bad = good;
  bad[0] = 'X';
  expect_drop(bad, DropReason::kBadMagic);
  bad = good;
  bad[2] = 2;
  expect_drop(bad, DropReason::kBadVersion);
  bad = good;
  bad[3] = 2;  // an Action sent to the server
  expect_drop(bad, DropReason::kBadKind);
  bad = good;
  bad[4] ^= 0x55;
  expect_drop(bad, DropReason::kUnknownSession);
  bad = good;
  bad[wire::kHeaderSize + 3] ^= 1;
  expect_drop(bad, DropReason::kBadMac);
  {  // a MAC-valid payload that is not an Observation
    std::string d;
    wire::SealDatagram(wire::DatagramKind::kObservation, c->session_id(), c->key(),
                       std::string("\xff\xff\xff\xff\xff", 5), &d);
    expect_drop(d, DropReason::kMalformed);
  }
  // A forged datagram under another key
  {
    std::string d;
    wire::SealDatagram(wire::DatagramKind::kObservation, c->session_id(), wire::RandomKey(),
                       RandomObservation(2, 1).SerializeAsString(), &d);
    expect_drop(d, DropReason::kBadMac);
  }
  // None of these got an answer; the good one does, its replay and an older one do not
  c->SendDatagram(good);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  expect_drop(good, DropReason::kReplay);
  c->SendObservation(RandomObservation(5, 5));
  ASSERT_TRUE(c->ReadAction());
  expect_drop(c->Seal(RandomObservation(3, 3)), DropReason::kStale);
  EXPECT_FALSE(c->ReadAction(100)) << "dropped datagrams are never answered";
  // The counters reach the Prometheus text
  EXPECT_NE(server_->metrics().Render().find("morphd_dropped_packets_total{reason=\"bad_mac\"} 2"),
            std::string::npos);
}

TEST_F(ServerTest, AuthenticatedBadContentGetsInvalidObservation) {
  StartServer(TestConfig());
  auto c = Connect(testing::Stoch4Profile());
  uint64_t seq = 1;
  auto expect_invalid = [&](proto::Observation o, const std::string& detail) {
    o.set_sequence(seq++);
    c->SendObservation(o);
    auto a = c->ReadAction();
    ASSERT_TRUE(a) << detail;
    EXPECT_EQ(a->status(), proto::ACTION_INVALID_OBSERVATION) << detail;
    EXPECT_NE(a->detail().find(detail), std::string::npos) << a->detail();
    EXPECT_EQ(a->joint_targets_size(), 0);
  };
  auto o = RandomObservation(0, 1);
  o.mutable_history()->RemoveLast();
  expect_invalid(o, "history has 203 values, expected 204");
  o = RandomObservation(0, 1);
  o.add_history(0.f);
  expect_invalid(o, "history has 205 values");
  o = RandomObservation(0, 1);
  o.clear_command();
  expect_invalid(o, "command has 0 values");
  o = RandomObservation(0, 1);
  o.add_gait(1.f);
  expect_invalid(o, "gait has 4 values");
  o = RandomObservation(0, 1);
  o.set_history(17, std::nanf(""));
  expect_invalid(o, "history[17] is not finite");
  o = RandomObservation(0, 1);
  o.set_command(1, INFINITY);
  expect_invalid(o, "command[1] is not finite");
  o = RandomObservation(0, 1);
  o.set_gait(0, -INFINITY);
  expect_invalid(o, "gait[0] is not finite");
  // A missing sequence number
  o = RandomObservation(0, 1);
  o.clear_sequence();
  c->SendObservation(o);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_INVALID_OBSERVATION);
  EXPECT_NE(a->detail().find("sequence"), std::string::npos);
  // Still serving
  c->SendObservation(RandomObservation(seq, 9));
  a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_INVALID_OBSERVATION), 8u);
}

TEST_F(ServerTest, BadHellosGetTypedRefusals) {
  auto cfg = TestConfig();
  cfg.set_max_sessions(1);
  StartServer(cfg);
  auto h = MakeHello(testing::Go1Profile(), kCred);
  h.set_protocol_version(2);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_UNSUPPORTED_VERSION);
  h = MakeHello(testing::Go1Profile(), "wrong");
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_BAD_CREDENTIAL);
  h = MakeHello(testing::Go1Profile(), "");
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_BAD_CREDENTIAL);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.set_layout_version(obs::kLayoutVersion + 1);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_LAYOUT_MISMATCH);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.clear_profile();
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_INVALID_PROFILE);
  std::string msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->set_base_mass(-1);
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  EXPECT_NE(msg.find("profile.base_mass"), std::string::npos) << msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->set_thigh_length(std::nan(""));
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  EXPECT_NE(msg.find("profile.thigh_length"), std::string::npos) << msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->clear_shank_mass();
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.set_requested_deadline_ms(-3);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_MALFORMED);
  // Full: one session is allowed
  auto first = Connect(testing::Go1Profile());
  EXPECT_EQ(RefusalFor(MakeHello(testing::Go1Profile(), kCred)), proto::REFUSAL_SERVER_FULL);
  EXPECT_GE(server_->metrics().refusals.load(), 10u);
}

TEST_F(ServerTest, MalformedControlStreamsAreRefusedAndClosed) {
  StartServer(TestConfig());
  auto refusal_after = [&](const std::string& bytes) {
    TestClient c(server_->tcp_port());
    c.SendBytes(bytes);
    auto r = c.ReadFrame();
    EXPECT_TRUE(c.WaitClosed());
    return r && r->has_refusal() ? r->refusal().code() : proto::REFUSAL_UNSPECIFIED;
  };
  // Garbage frame
  EXPECT_EQ(refusal_after(std::string("\x00\x00\x00\x03\xff\xff\xff", 7)), proto::REFUSAL_MALFORMED);
  // Oversized length prefix
  EXPECT_EQ(refusal_after(std::string("\x7f\x00\x00\x00", 4)), proto::REFUSAL_MALFORMED);
  // First frame not a Hello
  {
    proto::ControlMessage m;
    m.mutable_heartbeat();
    std::string s;
    wire::AppendFrame(m, &s);
    EXPECT_EQ(refusal_after(s), proto::REFUSAL_MALFORMED);
  }
  // A second Hello in a session ends it
  auto c = Connect(testing::Go1Profile());
  proto::ControlMessage again;
  *again.mutable_hello() = MakeHello(testing::Go1Profile(), kCred);
  c->SendFrame(again);
  auto r = c->ReadFrame();
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_MALFORMED);
  EXPECT_TRUE(c->WaitClosed());
  // The session is gone: its datagrams are unknown now
  for (int i = 0; i < 100 && server_->sessions() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->sessions(), 0u);
  const uint64_t before = Drops(DropReason::kUnknownSession);
  c->SendObservation(RandomObservation(1, 1));
  for (int i = 0; i < 200 && Drops(DropReason::kUnknownSession) == before; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_EQ(Drops(DropReason::kUnknownSession), before + 1);
}

TEST_F(ServerTest, HalfOpenPeersAreReapedByTimeouts) {
  auto cfg = TestConfig();
  cfg.set_hello_timeout_ms(100);
  cfg.set_session_timeout_ms(200);
  StartServer(cfg);
  // Connects and says nothing
  TestClient silent(server_->tcp_port());
  auto r = silent.ReadFrame(2000);
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_TIMEOUT);
  EXPECT_TRUE(silent.WaitClosed());
  // Sends half a frame
  TestClient half(server_->tcp_port());
  half.SendBytes(std::string("\x00\x00\x01\x00\x0a", 5));
  r = half.ReadFrame(2000);
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_TIMEOUT);
  // Opens a session, then goes silent: goodbye after the session timeout, session removed
  auto c = Connect(testing::Go1Profile());
  EXPECT_EQ(server_->sessions(), 1u);
  r = c->ReadFrame(2000);
  ASSERT_TRUE(r && r->has_goodbye());
  EXPECT_NE(r->goodbye().reason().find("timeout"), std::string::npos);
  EXPECT_TRUE(c->WaitClosed());
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, HotReloadSwapsTheModelWithoutDroppingSessions) {
  StartServer(TestConfig(), /*model_seed=*/7);
  auto c = Connect(testing::Stoch4Profile());
  const auto o1 = RandomObservation(1, 11);
  c->SendObservation(o1);
  auto a = c->ReadAction();
  ASSERT_TRUE(a && a->status() == proto::ACTION_OK);
  const auto opts = server_->scheduler().options();
  const auto old_want = DirectAction(*policy_, opts, c->session_id(), o1, testing::Stoch4Profile());
  EXPECT_NEAR(a->joint_targets(0), old_want[0], 1e-5);
  auto next = RandomPolicy(8);
  server_->Reload(next);
  auto n = c->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice()) << (n ? n->DebugString() : "nothing");
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_MODEL_RELOADED);
  EXPECT_EQ(n->notice().model_identity(), next->identity());
  EXPECT_EQ(server_->sessions(), 1u);
  const auto o2 = RandomObservation(2, 12);
  c->SendObservation(o2);
  a = c->ReadAction();
  ASSERT_TRUE(a && a->status() == proto::ACTION_OK);
  const auto want = DirectAction(*next, opts, c->session_id(), o2, testing::Stoch4Profile());
  for (int j = 0; j < 12; ++j) EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5);
  EXPECT_EQ(server_->metrics().model_reloads.load(), 1u);
}

TEST_F(ServerTest, MetricsEndpointServesPrometheusText) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  auto get = [&](const std::string& path) { return HttpGet(path); };
  const std::string m = get("/metrics");
  EXPECT_EQ(m.rfind("HTTP/1.0 200 OK", 0), 0u);
  for (const char* name :
       {"morphd_requests_total 1", "morphd_replies_total{status=\"ACTION_OK\"} 1", "morphd_sessions 1",
        "morphd_batch_rows_bucket{le=\"1\"} ", "morphd_queue_seconds_count 1",
        "morphd_compute_seconds_bucket", "morphd_deadline_misses_total 0", "morphd_degraded_total 0",
        "morphd_shed_total 0", "morphd_dropped_packets_total{reason=\"replay\"} 0"})
    EXPECT_NE(m.find(name), std::string::npos) << name;
  EXPECT_EQ(get("/other").rfind("HTTP/1.0 404", 0), 0u);
}

TEST_F(ServerTest, GracefulShutdownTellsRobotsAndAnswersInFlight) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  std::thread stopper([&] { server_->Shutdown(); });
  auto n = c->ReadFrame();
  ASSERT_TRUE(n && n->has_notice());
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  auto bye = c->ReadFrame();
  ASSERT_TRUE(bye && bye->has_goodbye());
  EXPECT_TRUE(c->WaitClosed());
  stopper.join();
  EXPECT_EQ(server_->state(), proto::SERVER_DRAINING);
}

// Joins a thread when the test leaves early (a failed ASSERT), instead of std::terminate.
struct JoinAtExit {
  std::thread& t;
  ~JoinAtExit() {
    if (t.joinable()) t.join();
  }
};

TEST_F(ServerTest, ProbesSayLiveAndReadyAndWhyNot) {
  // Before Start: the scheduler thread does not run, so neither live nor ready, with the reason.
  policy_ = RandomPolicy(7);
  {
    Server idle(TestConfig(), policy_);
    std::string why;
    EXPECT_FALSE(idle.Live(&why));
    EXPECT_EQ(why, "scheduler thread not running");
    EXPECT_FALSE(idle.Ready(&why));
  }
  StartServer(TestConfig());
  const std::string h = HttpGet("/healthz"), r = HttpGet("/readyz");
  EXPECT_EQ(h.rfind("HTTP/1.0 200 OK", 0), 0u) << h;
  EXPECT_EQ(r.rfind("HTTP/1.0 200 OK", 0), 0u) << r;
  EXPECT_NE(r.find("\r\n\r\nok\n"), std::string::npos) << r;
  // Idle for longer than the beat period: still live (the idle scheduler stamps its beat).
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int64_t b1 = server_->scheduler().last_beat_us();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_GT(server_->scheduler().last_beat_us(), b1);
  EXPECT_EQ(HttpGet("/healthz").rfind("HTTP/1.0 200 OK", 0), 0u);
}

TEST_F(ServerTest, DrainRefusesNewSessionsAnswersTheOpenOnesAndEndsWhenTheyLeave) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  size_t left = 99;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread drainer([&] { left = server_->Drain(std::chrono::milliseconds(20000)); });
  JoinAtExit join_drainer{drainer};
  // The session is told to move ...
  auto n = c->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice()) << (n ? n->DebugString() : "nothing");
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  // ... not ready any more, still live ...
  const std::string r = HttpGet("/readyz");
  EXPECT_EQ(r.rfind("HTTP/1.0 503", 0), 0u) << r;
  EXPECT_NE(r.find("draining"), std::string::npos) << r;
  EXPECT_EQ(HttpGet("/healthz").rfind("HTTP/1.0 200 OK", 0), 0u);
  // ... a new robot is refused with the retry-elsewhere code and a clear message ...
  std::string message;
  EXPECT_EQ(RefusalFor(MakeHello(testing::Stoch5Profile(), kCred), &message),
            proto::REFUSAL_SHUTTING_DOWN);
  EXPECT_NE(message.find("draining"), std::string::npos) << message;
  // ... and the open session's ticks are still answered in full.
  for (uint64_t seq = 2; seq < 5; ++seq) {
    c->SendObservation(RandomObservation(seq, seq));
    auto a = c->ReadAction();
    ASSERT_TRUE(a);
    EXPECT_EQ(a->status(), proto::ACTION_OK);
    EXPECT_EQ(a->sequence(), seq);
  }
  EXPECT_EQ(server_->state(), proto::SERVER_DRAINING);
  // The robot moves (closes its connection): the drain ends long before its bound.
  c.reset();
  drainer.join();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(left, 0u);
  EXPECT_LT(took, 15.0);
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, DrainIsBoundedWhenSessionsStay) {
  StartServer(TestConfig());
  ExpectLog(spdlog::level::warn, "1 sessions still open after 300 ms");
  auto c = Connect(testing::Go1Profile());
  const auto t0 = std::chrono::steady_clock::now();
  size_t left = 0;
  std::thread drainer([&] { left = server_->Drain(std::chrono::milliseconds(300)); });
  JoinAtExit join_drainer{drainer};
  auto n = c->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice());
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  // The robot stays: after the bound it gets a goodbye and the connection closes.
  auto bye = c->ReadFrame(5000);
  ASSERT_TRUE(bye && bye->has_goodbye()) << (bye ? bye->DebugString() : "nothing");
  EXPECT_TRUE(c->WaitClosed(5000));
  drainer.join();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(left, 1u);
  EXPECT_GE(took, 0.3);
  EXPECT_LT(took, 10.0);  // 300 ms drain + up to 1.5 s for the goodbyes, with room for load
}

TEST_F(ServerTest, BadConfigIsRefusedWithTheFieldName) {
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_steps(10);  // ddpm needs K
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "accepted ddpm with 10 steps";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("scheduler.steps"), std::string::npos);
  }
  cfg = TestConfig();
  cfg.mutable_scheduler()->set_max_batch(0);
  EXPECT_THROW(Server s(cfg, RandomPolicy(1)), ConfigError);
  cfg = TestConfig();
  cfg.mutable_scheduler()->set_sampler("euler");
  EXPECT_THROW(Server s(cfg, RandomPolicy(1)), ConfigError);
  cfg = TestConfig();
  cfg.set_drain_timeout_ms(-1);
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "accepted drain_timeout_ms -1";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("drain_timeout_ms"), std::string::npos);
  }
}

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
  EXPECT_LT(cpu, 0.25);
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

// --- TLS 1.3, mutual authentication, allow list, revocation (issue 18) ------------------------

class TlsServerTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    server_tls_ = pki_.Issue("server-1", tls::Role::kServer);
    go1_ = pki_.Issue("go1-01", tls::Role::kRobot);
    stoch5_ = pki_.Issue("stoch5-01", tls::Role::kRobot);
    WriteAllowList({{"go1-01", "test", nullptr}, {"stoch5-01", "test", &pinned_}});
  }
  struct Entry {
    const char* identity;
    const char* robot;
    const proto::RobotProfile* profile;
  };
  void WriteAllowList(const std::vector<Entry>& entries) {
    proto::AllowList a;
    for (const auto& e : entries) {
      auto* r = a.add_robot();
      r->set_identity(e.identity);
      r->set_robot(e.robot);
      if (e.profile) *r->mutable_profile() = *e.profile;
    }
    pki_.Write("allow.txtpb", ToTextProto(a));
  }
  proto::ServeConfig TlsConfig() {
    auto c = TestConfig();
    c.set_credential("");  // identity comes from the certificate
    *c.mutable_tls() = server_tls_;
    c.set_allow_list(pki_.Path("allow.txtpb"));
    return c;
  }
  std::unique_ptr<TestClient> Robot(const proto::TlsConfig& t) {
    return std::make_unique<TestClient>(server_->tcp_port(), tls::Context::Client(t));
  }
  testing::TestPki pki_;
  proto::TlsConfig server_tls_, go1_, stoch5_;
  proto::RobotProfile pinned_ = testing::Stoch5Profile();
};

TEST_F(TlsServerTest, RobotsWithFleetCertificatesGetSessionsAndTheirActions) {
  StartServer(TlsConfig());
  auto c = Robot(go1_);
  ASSERT_TRUE(c->tls_ok()) << c->tls_error();
  EXPECT_EQ(c->server_identity(), "server-1");
  auto r = c->Handshake(MakeHello(testing::Go1Profile(), ""));
  ASSERT_TRUE(r.has_session()) << r.DebugString();
  // The key came inside TLS; the data plane is unchanged (HMAC, replay window).
  const auto o = RandomObservation(1, 5);
  c->SendObservation(o);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  const auto want = DirectAction(*policy_, server_->scheduler().options(), c->session_id(), o,
                                 testing::Go1Profile());
  for (int j = 0; j < 12; ++j) EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5);
  const uint64_t replays = Drops(DropReason::kReplay);
  c->SendObservation(o);
  for (int i = 0; i < 200 && Drops(DropReason::kReplay) == replays; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_EQ(Drops(DropReason::kReplay), replays + 1);
  // Heartbeats work over TLS
  proto::ControlMessage hb;
  hb.mutable_heartbeat()->set_client_time_us(7);
  c->SendFrame(hb);
  auto ack = c->ReadFrame();
  ASSERT_TRUE(ack && ack->has_heartbeat_ack());
  EXPECT_TRUE(Logged("TLS identity 'go1-01'"));
}

TEST_F(TlsServerTest, TheAllowListPinsWhatEachIdentityMayClaim) {
  StartServer(TlsConfig());
  std::string msg;
  auto refused = [&](const proto::TlsConfig& who, const proto::Hello& h) {
    auto c = Robot(who);
    EXPECT_TRUE(c->tls_ok()) << c->tls_error();
    auto r = c->Handshake(h);
    EXPECT_TRUE(r.has_refusal()) << r.DebugString();
    msg = r.refusal().message();
    return r.refusal().code();
  };
  auto h = MakeHello(testing::Go1Profile(), "");
  h.set_robot_name("stoch5");
  EXPECT_EQ(refused(go1_, h), proto::REFUSAL_BAD_CREDENTIAL);
  EXPECT_NE(msg.find("may claim robot 'test', not 'stoch5'"), std::string::npos) << msg;
  h = MakeHello(testing::Stoch4Profile(), "");  // stoch5-01's profile is pinned
  EXPECT_EQ(refused(stoch5_, h), proto::REFUSAL_BAD_CREDENTIAL);
  EXPECT_NE(msg.find("profile other than the one pinned"), std::string::npos) << msg;
  auto other = pki_.Issue("spot-09", tls::Role::kRobot);  // a fleet certificate, not listed
  EXPECT_EQ(refused(other, MakeHello(testing::Go1Profile(), "")), proto::REFUSAL_BAD_CREDENTIAL);
  EXPECT_NE(msg.find("'spot-09' is not on the allow list"), std::string::npos) << msg;
  // The pinned profile itself is accepted
  auto c = Robot(stoch5_);
  EXPECT_TRUE(c->Handshake(MakeHello(pinned_, "")).has_session());
}

TEST_F(TlsServerTest, UnknownCertificatesAndPlaintextPeersAreRefused) {
  StartServer(TlsConfig());
  // A certificate of another CA (same name as an allowed robot)
  testing::TestPki stranger_pki;
  auto stranger = stranger_pki.Issue("go1-01", tls::Role::kRobot);
  stranger.set_ca_file(pki_.Path("ca.pem"));  // trusts our server, but is not trusted back
  auto c = Robot(stranger);
  auto r = c->ReadFrame(2000);  // TLS 1.3: the refusal arrives as an alert after the handshake
  EXPECT_FALSE(r);
  EXPECT_NE(c->tls_error().find("unknown ca"), std::string::npos) << c->tls_error();
  // A server certificate used as a robot's (wrong purpose)
  auto wrong_role = pki_.Issue("go1-02", tls::Role::kServer);
  auto w = Robot(wrong_role);
  EXPECT_FALSE(w->ReadFrame(2000));
  EXPECT_FALSE(w->tls_error().empty());
  // A plaintext Hello gets no SessionInfo; the connection is closed
  TestClient plain(server_->tcp_port());
  proto::ControlMessage m;
  *m.mutable_hello() = MakeHello(testing::Go1Profile(), "");
  plain.SendFrame(m);
  EXPECT_FALSE(plain.ReadFrame(2000));
  EXPECT_TRUE(plain.WaitClosed());
  for (int i = 0; i < 200 && server_->metrics().tls_failures.load() < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->metrics().tls_failures.load(), 3u);
  EXPECT_EQ(server_->sessions(), 0u);
  ExpectLog(spdlog::level::warn, "TLS handshake with");
}

TEST_F(TlsServerTest, ReloadRevokesRotatesAndEndsSessionsNoLongerAllowed) {
  auto cfg = TlsConfig();
  cfg.mutable_tls()->set_crl_file(pki_.Revoke({}));  // an empty CRL to start with
  StartServer(cfg);
  auto go1 = Robot(go1_);
  ASSERT_TRUE(go1->Handshake(MakeHello(testing::Go1Profile(), "")).has_session());
  auto st5 = Robot(stoch5_);
  ASSERT_TRUE(st5->Handshake(MakeHello(pinned_, "")).has_session());
  // Revoke go1-01 and rotate the server's certificate, then reload (SIGHUP in `serve`).
  pki_.Revoke({tls::ReadFile(go1_.cert_file(), "test")});
  const auto rotated = tls::Issue(pki_.ca(), {"server-2", tls::Role::kServer, {"127.0.0.1"}, 2});
  pki_.Write("server-1.pem", rotated.cert_pem);  // a new key and certificate in the same files
  pki_.Write("server-1.key", rotated.key_pem);
  ASSERT_TRUE(server_->ReloadTls());
  auto bye = go1->ReadFrame(2000);
  ASSERT_TRUE(bye && bye->has_goodbye()) << (bye ? bye->DebugString() : "nothing");
  EXPECT_NE(bye->goodbye().reason().find("revoked"), std::string::npos) << bye->goodbye().reason();
  EXPECT_TRUE(go1->WaitClosed());
  // stoch5-01 was not touched
  proto::ControlMessage hb;
  hb.mutable_heartbeat();
  st5->SendFrame(hb);
  auto ack = st5->ReadFrame();
  EXPECT_TRUE(ack && ack->has_heartbeat_ack());
  // go1-01 cannot come back; new connections see the rotated server certificate
  auto again = Robot(go1_);
  EXPECT_EQ(again->server_identity(), "server-2");
  EXPECT_FALSE(again->ReadFrame(2000));
  EXPECT_NE(again->tls_error().find("revoked"), std::string::npos) << again->tls_error();
  // Drop stoch5-01 from the allow list: its session ends at the next reload
  WriteAllowList({{"go1-01", "test", nullptr}});
  ASSERT_TRUE(server_->ReloadTls());
  bye = st5->ReadFrame(2000);
  ASSERT_TRUE(bye && bye->has_goodbye());
  EXPECT_NE(bye->goodbye().reason().find("not on the allow list"), std::string::npos);
  // A broken file on reload keeps the old material (and says which file)
  pki_.Write("allow.txtpb", "robot { identty: \"x\" }");
  try {
    server_->ReloadTls();
    ADD_FAILURE() << "a broken allow list was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("allow.txtpb"), std::string::npos) << e.what();
  }
  EXPECT_EQ(server_->sessions(), 0u);
  ExpectLog(spdlog::level::warn, "TLS handshake with");
}

TEST_F(TlsServerTest, NoListenerBeyondLoopbackWithoutTls) {
  auto cfg = TestConfig();
  cfg.set_bind_address("0.0.0.0");
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "listened on 0.0.0.0 in plaintext";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("no TLS material"), std::string::npos) << e.what();
  }
  cfg.set_insecure_no_tls(true);  // the explicit development flag: allowed, loudly
  {
    Server s(cfg, RandomPolicy(1));
    s.Start();
    s.Shutdown();
  }
  ExpectLog(spdlog::level::warn, "INSECURE");
  // With TLS, 0.0.0.0 is fine; half-configured TLS or a missing allow list is not.
  auto t = TlsConfig();
  t.set_bind_address("0.0.0.0");
  EXPECT_NO_THROW(Server s(t, RandomPolicy(1)));
  t.mutable_tls()->clear_key_file();
  EXPECT_THROW(Server s(t, RandomPolicy(1)), ConfigError);
  t = TlsConfig();
  t.clear_allow_list();
  EXPECT_THROW(Server s(t, RandomPolicy(1)), ConfigError);
  t = TlsConfig();
  t.mutable_tls()->set_key_file(go1_.key_file());  // a key that does not match the certificate
  try {
    Server s(t, RandomPolicy(1));
    ADD_FAILURE() << "mismatched key accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("does not match"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace morphd::server
