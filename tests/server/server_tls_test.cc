// The control plane over TLS 1.3 with mutual authentication (issue 18): fleet certificates,
// the allow list, unknown certificates and plaintext peers, reload with revocation and rotation,
// no listener beyond loopback without TLS. Certificates are made at test time (test_pki.h).
#include "tests/server/server_fixture.h"

namespace morphd::server {
namespace {

using namespace test;  // NOLINT: the fixture's helpers
using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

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
