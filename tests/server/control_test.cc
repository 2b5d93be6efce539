// The control plane's part alone (server/control.h): one ControlConnection on a socket
// accepted here, with a ServerCore built by hand (a random policy in a scheduler that never
// starts, no UDP, no Server): Hello -> SessionInfo or the Refusal of each check in order,
// heartbeats, health, the hello timeout and the pending bound.
#include "server/control.h"

#include <gtest/gtest.h>

#include <asio/executor_work_guard.hpp>
#include <asio/io_context.hpp>
#include <asio/ip/tcp.hpp>
#include <asio/ssl/context.hpp>

#include <functional>
#include <thread>

#include "proto/wire.h"
#include "tests/server/server_fixture.h"
#include "tests/server/test_client.h"
#include "tests/support/log_checked_test.h"

namespace morphd::server::test {
namespace {

class NoReplies : public ReplySink {
 public:
  void SendAction(const Session&, const asio::ip::udp::endpoint&, const proto::Action&) override {}
};

class ControlTest : public morphd::testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    core_.config = TestConfig();
    core_.config.set_hello_timeout_ms(300);
    core_.plain_context = std::make_shared<asio::ssl::context>(asio::ssl::context::tls_server);
    policy_ = RandomPolicy(7);
    core_.scheduler =
        std::make_unique<Scheduler>(core_.config.scheduler(), policy_, &core_.metrics, &sink_);
    core_.udp_port = 4242;
    io_thread_ = std::thread([this] { io_.run(); });
  }
  void TearDown() override {
    clients_.clear();
    work_.reset();
    io_.stop();
    io_thread_.join();
    LogCheckedTest::TearDown();
  }
  // A client connected to a fresh ControlConnection (that took its pending place as
  // Server::Accept does).
  TestClient& Open() {
    asio::ip::tcp::acceptor acceptor(io_, {asio::ip::make_address("127.0.0.1"), 0});
    clients_.push_back(std::make_unique<TestClient>(acceptor.local_endpoint().port()));
    asio::ip::tcp::socket s = acceptor.accept();
    std::string why;
    EXPECT_TRUE(core_.AddPending("127.0.0.1", &why)) << why;
    std::make_shared<ControlConnection>(std::move(s), &core_, core_.next_connection++,
                                        "127.0.0.1", nullptr)
        ->Start();
    return *clients_.back();
  }
  proto::RefusalCode RefusalFor(const proto::Hello& h, std::string* message) {
    TestClient& c = Open();
    const proto::ControlMessage r = c.Handshake(h);
    EXPECT_TRUE(r.has_refusal()) << r.DebugString();
    *message = r.refusal().message();
    EXPECT_TRUE(c.WaitClosed());
    return r.refusal().code();
  }
  int PendingTotal() {
    std::lock_guard<std::mutex> lock(core_.pending.mutex);
    return core_.pending.total;
  }
  // Polls `done` for up to 2 s (the connection's strand runs on io_thread_).
  static bool Eventually(const std::function<bool()>& done) {
    for (int i = 0; i < 400 && !done(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return done();
  }

  NoReplies sink_;
  ServerCore core_;  // outlives the io_context: a connection leaves its pending place on exit
  std::shared_ptr<const models::Policy> policy_;
  asio::io_context io_;
  asio::executor_work_guard<asio::io_context::executor_type> work_ = asio::make_work_guard(io_);
  std::thread io_thread_;
  std::vector<std::unique_ptr<TestClient>> clients_;
};

TEST_F(ControlTest, AHelloOpensASessionWithWhatTheServerGrants) {
  TestClient& c = Open();
  EXPECT_EQ(PendingTotal(), 1);
  proto::Hello h = MakeHello(testing::Stoch5Profile(), kCred);
  h.set_requested_deadline_ms(5);
  const proto::ControlMessage r = c.Handshake(h);
  ASSERT_TRUE(r.has_session()) << r.DebugString();
  const proto::SessionInfo& si = r.session();
  EXPECT_NE(si.session_id(), 0u);
  EXPECT_EQ(si.session_key().size(), wire::kKeySize);
  EXPECT_EQ(si.udp_port(), 4242u);
  EXPECT_EQ(si.model_identity(), policy_->identity());
  EXPECT_EQ(si.deadline_ms(), 5);  // asked for less than the server's 2000 ms
  EXPECT_EQ(si.sampler(), "ddpm");
  EXPECT_EQ(si.diffusion_steps(), 60u);
  EXPECT_EQ(si.protocol_version(), wire::kProtocolVersion);
  EXPECT_EQ(si.heartbeat_interval_ms(), static_cast<uint32_t>(core_.config.heartbeat_interval_ms()));
  EXPECT_EQ(si.session_timeout_ms(), static_cast<uint32_t>(core_.config.session_timeout_ms()));
  const auto s = core_.sessions.Find(si.session_id());
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(s->key.data()), s->key.size()), si.session_key());
  EXPECT_EQ(s->robot_name, "test");
  EXPECT_EQ(s->profile_vector, ProfileVector(testing::Stoch5Profile()));
  EXPECT_TRUE(s->own_deadline);
  EXPECT_EQ(core_.metrics.sessions.load(), 1);
  EXPECT_EQ(PendingTotal(), 0);  // a session no longer holds a place in the pending bound
  // A deadline of 0 (or more than the server's) is granted as the server's own.
  h.set_requested_deadline_ms(0);
  const proto::ControlMessage r2 = Open().Handshake(h);
  ASSERT_TRUE(r2.has_session());
  EXPECT_EQ(r2.session().deadline_ms(), 2000);
  EXPECT_FALSE(core_.sessions.Find(r2.session().session_id())->own_deadline);
}

TEST_F(ControlTest, EachHelloCheckRefusesWithItsOwnCodeAndOpensNothing) {
  struct Case {
    std::function<void(proto::Hello*)> change;
    proto::RefusalCode code;
    std::string says;
  };
  const std::vector<Case> cases = {
      {[](proto::Hello* h) { h->set_protocol_version(wire::kProtocolVersion + 1); },
       proto::REFUSAL_UNSUPPORTED_VERSION, "not supported"},
      {[](proto::Hello* h) { h->set_credential("wrong"); }, proto::REFUSAL_BAD_CREDENTIAL,
       "credential refused"},
      {[](proto::Hello* h) { h->set_layout_version(obs::kLayoutVersion + 1); },
       proto::REFUSAL_LAYOUT_MISMATCH, "observation layout"},
      {[](proto::Hello* h) { h->clear_profile(); }, proto::REFUSAL_INVALID_PROFILE,
       "profile is missing"},
      {[](proto::Hello* h) { h->mutable_profile()->set_base_mass(-1); },
       proto::REFUSAL_INVALID_PROFILE, "profile.base_mass"},
      {[](proto::Hello* h) { h->set_requested_deadline_ms(0.5); }, proto::REFUSAL_MALFORMED,
       "requested_deadline_ms 0.5 is outside the range"},
  };
  for (const Case& k : cases) {
    proto::Hello h = MakeHello(testing::Go1Profile(), kCred);
    k.change(&h);
    std::string message;
    EXPECT_EQ(RefusalFor(h, &message), k.code) << k.says;
    EXPECT_NE(message.find(k.says), std::string::npos) << message;
  }
  EXPECT_EQ(core_.sessions.size(), 0u);
  EXPECT_EQ(core_.metrics.refusals.load(), cases.size());
  EXPECT_TRUE(Eventually([&] { return PendingTotal() == 0; }));
}

TEST_F(ControlTest, ADrainingOrFullServerRefusesAHelloTheRobotMayRetryElsewhere) {
  std::string message;
  core_.draining = true;
  EXPECT_EQ(RefusalFor(MakeHello(testing::Go1Profile(), kCred), &message),
            proto::REFUSAL_SHUTTING_DOWN);
  core_.draining = false;
  core_.admitting = false;  // Drain() has begun
  EXPECT_EQ(RefusalFor(MakeHello(testing::Go1Profile(), kCred), &message),
            proto::REFUSAL_SHUTTING_DOWN);
  core_.admitting = true;
  core_.config.set_max_sessions(1);
  ASSERT_TRUE(Open().Handshake(MakeHello(testing::Go1Profile(), kCred)).has_session());
  EXPECT_EQ(RefusalFor(MakeHello(testing::Go1Profile(), kCred), &message),
            proto::REFUSAL_SERVER_FULL);
  EXPECT_EQ(message, "server full (1 sessions)");
  EXPECT_EQ(core_.sessions.size(), 1u);
}

TEST_F(ControlTest, TheFirstFrameMustBeAHelloAndOnlyOneHelloPerConnection) {
  TestClient& c = Open();
  proto::ControlMessage hb;
  hb.mutable_heartbeat()->set_client_time_us(1);
  c.SendFrame(hb);
  auto r = c.ReadFrame();
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_MALFORMED);
  EXPECT_EQ(r->refusal().message(), "the first frame must be a Hello");
  EXPECT_TRUE(c.WaitClosed());

  TestClient& d = Open();
  ASSERT_TRUE(d.Handshake(MakeHello(testing::Go1Profile(), kCred)).has_session());
  proto::ControlMessage again;
  *again.mutable_hello() = MakeHello(testing::Go1Profile(), kCred);
  d.SendFrame(again);
  r = d.ReadFrame();
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().message(), "a session is already open on this connection");
}

TEST_F(ControlTest, HeartbeatsAndHealthAreAnsweredInSession) {
  TestClient& c = Open();
  const auto si = c.Handshake(MakeHello(testing::Go1Profile(), kCred));
  ASSERT_TRUE(si.has_session());
  proto::ControlMessage hb;
  hb.mutable_heartbeat()->set_client_time_us(123456);
  c.SendFrame(hb);
  auto r = c.ReadFrame();
  ASSERT_TRUE(r && r->has_heartbeat_ack()) << (r ? r->DebugString() : "nothing");
  EXPECT_EQ(r->heartbeat_ack().client_time_us(), 123456u);
  EXPECT_GT(r->heartbeat_ack().server_time_us(), 0u);
  EXPECT_TRUE(r->heartbeat_ack().has_counters());
  core_.sessions.Find(si.session().session_id())->observations = 7;
  proto::ControlMessage hq;
  hq.mutable_health_request();
  c.SendFrame(hq);
  r = c.ReadFrame();
  ASSERT_TRUE(r && r->has_health()) << (r ? r->DebugString() : "nothing");
  EXPECT_EQ(r->health().state(), proto::SERVER_SERVING);
  EXPECT_EQ(r->health().model_identity(), policy_->identity());
  EXPECT_EQ(r->health().sessions(), 1u);
  EXPECT_EQ(r->health().max_batch(), 16u);
  EXPECT_EQ(r->health().counters().observations(), 7u);
  // A goodbye from the robot ends the session.
  proto::ControlMessage bye;
  bye.mutable_goodbye()->set_reason("test over");
  c.SendFrame(bye);
  EXPECT_TRUE(c.WaitClosed());
  EXPECT_TRUE(Eventually([&] { return core_.sessions.size() == 0; }));
  EXPECT_EQ(core_.metrics.sessions.load(), 0);
}

TEST_F(ControlTest, APeerWithoutAHelloIsRefusedAtTheHelloTimeoutAndLeavesThePendingBound) {
  TestClient& c = Open();
  EXPECT_EQ(PendingTotal(), 1);
  auto r = c.ReadFrame(2000);
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_TIMEOUT);
  EXPECT_EQ(r->refusal().message(), "no Hello within 300 ms");
  EXPECT_TRUE(c.WaitClosed());
  EXPECT_TRUE(Eventually([&] { return PendingTotal() == 0; }));
}

}  // namespace
}  // namespace morphd::server::test
