#include "clients/session.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "models/policy.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "server/server.h"
#include "tests/clients/fake_server.h"
#include "tests/clients/test_robots.h"
#include "tests/server/test_pki.h"
#include "tests/support/log_checked_test.h"

namespace morphd::clients {
namespace {

using testing::FakeServer;

class SessionTest : public morphd::testing::LogCheckedTest {
 protected:
  proto::SessionConfig Config(std::initializer_list<const FakeServer*> servers) {
    proto::SessionConfig c;
    for (const auto* s : servers) {
      auto* e = c.add_server();
      e->set_host("127.0.0.1");
      e->set_tcp_port(s->tcp_port());
    }
    return c;
  }
  // Ticks at 50 Hz until an answer arrives or `timeout_s` passes; returns the time it took.
  double TimeToAnswer(ClientSession& s, double timeout_s, std::optional<obs::Action>* got = nullptr) {
    const double t0 = MonotonicSeconds();
    obs::PolicyInput in;
    while (MonotonicSeconds() - t0 < timeout_s) {
      const double tick = MonotonicSeconds();
      auto a = s.Exchange(in, tick + 0.016);
      if (a) {
        if (got) *got = a;
        return MonotonicSeconds() - t0;
      }
      std::this_thread::sleep_until(std::chrono::steady_clock::now() +
                                    std::chrono::duration<double>(std::max(0.0, tick + 0.02 - MonotonicSeconds())));
    }
    return 1e9;
  }
};

TEST_F(SessionTest, OpensASessionAndGetsThisTicksAnswer) {
  FakeServer server;
  server.set_action_value(0.125f);
  server.Start();
  ClientSession s(Config({&server}), testing::Go1Description());
  s.Start();
  std::optional<obs::Action> a;
  EXPECT_LT(TimeToAnswer(s, 2.0, &a), 1.0);
  ASSERT_TRUE(a);
  EXPECT_FLOAT_EQ((*a)[11], 0.125f);
  EXPECT_EQ(server.sessions(), 1);
  EXPECT_TRUE(s.connected());
  EXPECT_EQ(s.counters().sessions, 1u);
  s.Stop();
}

TEST_F(SessionTest, BadCredentialIsRefusedAndNamed) {
  ExpectLog(spdlog::level::err, "REFUSAL_BAD_CREDENTIAL");
  FakeServer server;
  server.set_credential("another");
  server.Start();
  ClientSession s(Config({&server}), testing::Go1Description());
  s.Start();
  EXPECT_GT(TimeToAnswer(s, 0.3), 1e8);
  EXPECT_GE(s.counters().refusals, 1u);
  s.Stop();
}

TEST_F(SessionTest, FailsOverToTheSecondServerWithinASecondWhenTheFirstDies) {
  ExpectLog(spdlog::level::warn, "server closed the connection");
  FakeServer a, b;
  a.set_action_value(0.1f);
  b.set_action_value(0.2f);
  a.Start();
  b.Start();
  ClientSession s(Config({&a, &b}), testing::Go1Description());
  s.Start();
  std::optional<obs::Action> got;
  ASSERT_LT(TimeToAnswer(s, 2.0, &got), 1.0);
  EXPECT_FLOAT_EQ((*got)[0], 0.1f);
  a.Stop();  // killed
  const double t = TimeToAnswer(s, 3.0, &got);
  EXPECT_LT(t, 1.0) << "failover took " << t << " s";
  ASSERT_TRUE(got);
  EXPECT_FLOAT_EQ((*got)[0], 0.2f);
  EXPECT_EQ(s.server_index(), 1);
  EXPECT_EQ(s.counters().sessions, 2u);
  s.Stop();
}

TEST_F(SessionTest, FailsOverWhenTheServerGoesSilent) {
  ExpectLog(spdlog::level::warn, "no answers for");
  FakeServer a, b;
  b.set_action_value(0.2f);
  a.Start();
  b.Start();
  ClientSession s(Config({&a, &b}), testing::Go1Description());
  s.Start();
  ASSERT_LT(TimeToAnswer(s, 2.0), 1.0);
  a.set_mode(FakeServer::Mode::kSilent);  // TCP up, no answers
  std::optional<obs::Action> got;
  const double t = TimeToAnswer(s, 3.0, &got);
  EXPECT_LT(t, 1.0) << "failover took " << t << " s";
  ASSERT_TRUE(got);
  EXPECT_FLOAT_EQ((*got)[0], 0.2f);
  s.Stop();
}

TEST_F(SessionTest, ReconnectsWithBackoffWhenTheServerRestarts) {
  ExpectLog(spdlog::level::warn, "server closed the connection");
  ExpectLog(spdlog::level::warn, "no session with");
  FakeServer server;
  server.Start();
  ClientSession s(Config({&server}), testing::Go1Description());
  s.Start();
  ASSERT_LT(TimeToAnswer(s, 2.0), 1.0);
  server.Stop();
  EXPECT_GT(TimeToAnswer(s, 0.5), 1e8);  // nothing while it is down
  server.Start();
  const double t = TimeToAnswer(s, 3.0);
  EXPECT_LT(t, 1.5) << "resume took " << t << " s";  // back-off capped at 1 s
  EXPECT_EQ(server.sessions(), 2);
  EXPECT_GE(s.counters().connect_failures, 1u);
  s.Stop();
}

TEST_F(SessionTest, GarbageAndLateAnswersAreNotActions) {
  FakeServer server;
  server.Start();
  auto cfg = Config({&server});
  cfg.set_failover_after_s(5.0);  // keep the session while answers are bad
  ClientSession s(cfg, testing::Go1Description());
  s.Start();
  ASSERT_LT(TimeToAnswer(s, 2.0), 1.0);
  obs::PolicyInput in;
  for (auto mode : {FakeServer::Mode::kBadMac, FakeServer::Mode::kJunk, FakeServer::Mode::kWrongSeq}) {
    server.set_mode(mode);
    for (int i = 0; i < 5; ++i) EXPECT_FALSE(s.Exchange(in, MonotonicSeconds() + 0.016));
  }
  EXPECT_GE(s.counters().garbage, 15u);
  server.set_mode(FakeServer::Mode::kShed);
  EXPECT_FALSE(s.Exchange(in, MonotonicSeconds() + 0.016));
  EXPECT_EQ(s.counters().error_status, 1u);
  server.set_mode(FakeServer::Mode::kLate);
  server.set_delay_s(0.03);
  EXPECT_FALSE(s.Exchange(in, MonotonicSeconds() + 0.016));
  // The late answer to that tick arrives during the next one and is not taken for it.
  server.set_mode(FakeServer::Mode::kAnswer);
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  const uint64_t garbage = s.counters().garbage;
  EXPECT_TRUE(s.Exchange(in, MonotonicSeconds() + 0.016));
  EXPECT_EQ(s.counters().stale, 1u);  // the late answer: authentic, for an older tick
  EXPECT_EQ(s.counters().garbage, garbage);
  // NaN targets pass through: the safety layer is the one judge (clients/safety.h).
  server.set_mode(FakeServer::Mode::kNaN);
  auto a = s.Exchange(in, MonotonicSeconds() + 0.016);
  ASSERT_TRUE(a);
  EXPECT_TRUE(std::isnan((*a)[2]));
  s.Stop();
}

// --- TLS against the real server (in process) ---------------------------------------------------

class TlsSessionTest : public SessionTest {
 protected:
  void StartServer(const std::string& crl = "") {
    server_tls_ = pki_.Issue("server-1", tls::Role::kServer);
    proto::AllowList allow;
    for (const char* id : {"go1-01", "go1-02"}) {
      auto* r = allow.add_robot();
      r->set_identity(id);
      r->set_robot(testing::Go1Description().name());
    }
    proto::ServeConfig c;
    c.set_bind_address("127.0.0.1");
    c.set_tcp_port(0);
    c.set_udp_port(0);
    c.set_metrics_port(-1);
    c.mutable_scheduler()->set_deadline_ms(2000);
    *c.mutable_tls() = server_tls_;
    if (!crl.empty()) c.mutable_tls()->set_crl_file(crl);
    c.set_allow_list(pki_.Write("allow.txtpb", ToTextProto(allow)));
    proto::ModelArchitecture arch;
    server_ = std::make_unique<server::Server>(c, models::Policy::CreateRandom(arch, 3));
    server_->Start();
  }
  proto::SessionConfig TlsConfig(const proto::TlsConfig& t) {
    proto::SessionConfig c;
    auto* e = c.add_server();
    e->set_host("127.0.0.1");
    e->set_tcp_port(server_->tcp_port());
    c.set_connect_timeout_s(1.0);
    *c.mutable_tls() = t;
    return c;
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
    SessionTest::TearDown();
  }
  testing::TestPki pki_;
  proto::TlsConfig server_tls_;
  std::unique_ptr<server::Server> server_;
};

TEST_F(TlsSessionTest, AMutuallyAuthenticatedSessionGetsActions) {
  StartServer();
  ClientSession s(TlsConfig(pki_.Issue("go1-01", tls::Role::kRobot)), testing::Go1Description());
  s.Start();
  EXPECT_LT(TimeToAnswer(s, 3.0), 2.0);
  EXPECT_EQ(s.counters().sessions, 1u);
  EXPECT_EQ(server_->sessions(), 1u);
  s.Stop();
}

TEST_F(TlsSessionTest, ARevokedRobotIsRefusedAndSaysWhy) {
  ExpectLog(spdlog::level::err, "refusing this robot's certificate");
  ExpectLog(spdlog::level::warn, "TLS handshake with");  // the server's side
  auto revoked = pki_.Issue("go1-02", tls::Role::kRobot);
  StartServer(pki_.Revoke({tls::ReadFile(revoked.cert_file(), "test")}));
  ClientSession s(TlsConfig(revoked), testing::Go1Description());
  s.Start();
  EXPECT_GT(TimeToAnswer(s, 0.5), 1e8);
  EXPECT_EQ(s.counters().sessions, 0u);
  EXPECT_GE(s.counters().connect_failures, 1u);
  s.Stop();
  bool named = false;
  for (const auto& l : Lines()) named |= l.text.find("certificate revoked") != std::string::npos;
  EXPECT_TRUE(named) << "the robot's log names the reason";
}

TEST_F(TlsSessionTest, TheDaemonRefusesAServerItCannotAuthenticate) {
  ExpectLog(spdlog::level::err, "server certificate refused");
  StartServer();
  testing::TestPki other;  // the robot trusts another CA: the real server is unknown to it
  auto robot = pki_.Issue("go1-01", tls::Role::kRobot);
  robot.set_ca_file(other.Path("ca.pem"));
  ClientSession s(TlsConfig(robot), testing::Go1Description());
  s.Start();
  EXPECT_GT(TimeToAnswer(s, 0.5), 1e8);
  EXPECT_EQ(s.counters().sessions, 0u);
  s.Stop();
  ExpectLog(spdlog::level::warn, "TLS handshake with");
}

TEST_F(SessionTest, PlaintextOnlyToALoopbackServerUnlessInsecureIsSaid) {
  proto::SessionConfig c;
  auto* e = c.add_server();
  e->set_host("192.0.2.7");  // TEST-NET-1: beyond this machine
  e->set_tcp_port(7800);
  try {
    ClientSession s(c, testing::Go1Description());
    ADD_FAILURE() << "a plaintext session to another machine was configured";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("session.tls is not configured"), std::string::npos)
        << err.what();
  }
  c.set_insecure_no_tls(true);
  EXPECT_NO_THROW(ClientSession s(c, testing::Go1Description()));
  c.set_insecure_no_tls(false);
  c.mutable_tls()->set_ca_file("ca.pem");  // half a TLS config
  EXPECT_THROW(ClientSession s(c, testing::Go1Description()), ConfigError);
  c.mutable_tls()->set_cert_file("/nonexistent/robot.pem");
  c.mutable_tls()->set_key_file("/nonexistent/robot.key");
  try {
    ClientSession s(c, testing::Go1Description());
    ADD_FAILURE() << "missing certificate files accepted";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("/nonexistent/robot.pem"), std::string::npos) << err.what();
  }
}

}  // namespace
}  // namespace morphd::clients
