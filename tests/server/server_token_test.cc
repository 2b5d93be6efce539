// Sessions any replica can answer (server/session_token.h): two servers with one fleet
// secret; a robot opens its session on A and the datagram of that session, sent to B (which
// never saw its Hello), is answered by B with the action a direct sampler call gives. A forged
// token is dropped unanswered and counted bad_token; an expired token, or one opened on
// another model (a rolling model upgrade), is answered ACTION_SESSION_REFUSED saying why.
#include <gtest/gtest.h>

#include <fstream>

#include "server/session_token.h"
#include "tests/server/server_fixture.h"
#include "tests/support/temp_path.h"

namespace morphd::server::test {
namespace {

class FleetTokenTest : public testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    secret_file_ = morphd::testing::TempPath("fleet_secret");
    std::ofstream(secret_file_) << "0123456789abcdef0123456789abcdef-test-fleet-secret\n";
  }
  void TearDown() override {
    for (auto& s : servers_) s->Shutdown();
    servers_.clear();
    std::remove(secret_file_.c_str());
    LogCheckedTest::TearDown();
  }
  Server& Start(uint64_t model_seed) {
    proto::ServeConfig c = TestConfig();
    c.set_fleet_secret_file(secret_file_);
    policies_.push_back(RandomPolicy(model_seed));
    servers_.push_back(std::make_unique<Server>(c, policies_.back()));
    servers_.back()->Start();
    return *servers_.back();
  }
  // A session opened on `a` (Hello), its datagrams sent to `b`'s UDP port.
  std::unique_ptr<TestClient> SessionOnAToB(Server& a, Server& b) {
    auto c = std::make_unique<TestClient>(a.tcp_port());
    auto r = c->Handshake(MakeHello(testing::Go1Profile(), kCred));
    EXPECT_TRUE(r.has_session()) << r.DebugString();
    EXPECT_FALSE(r.session().session_token().empty()) << "a server with a fleet secret gives a token";
    c->RetargetUdp(b.udp_port());
    return c;
  }
  proto::Observation WithToken(uint64_t seq, const std::string& token) {
    auto o = RandomObservation(seq, 11);
    o.set_session_token(token);
    return o;
  }
  std::string secret_file_;
  std::vector<std::shared_ptr<const models::Policy>> policies_;
  std::vector<std::unique_ptr<Server>> servers_;
};

TEST_F(FleetTokenTest, AReplicaThatDidNotDoTheHelloAnswersTheSession) {
  Server& a = Start(7);
  Server& b = Start(7);  // the same model
  auto c = SessionOnAToB(a, b);
  const std::string token = c->info().session_token();
  for (uint64_t seq = 1; seq <= 3; ++seq) {
    const auto o = WithToken(seq, token);
    c->SendObservation(o);
    auto act = c->ReadAction();
    ASSERT_TRUE(act) << "replica B did not answer datagram " << seq;
    ASSERT_EQ(act->status(), proto::ACTION_OK) << act->detail();
    EXPECT_EQ(act->sequence(), seq);
    // Exactly what A would have answered: same model, same seed rule, same profile.
    const auto want = DirectAction(*policies_[1], b.scheduler().options(), c->session_id(), o,
                                   testing::Go1Profile());
    for (int j = 0; j < 12; ++j) EXPECT_FLOAT_EQ(act->joint_targets(j), want[j]) << j;
  }
  EXPECT_EQ(b.metrics().replies(proto::ACTION_OK), 3u);
  EXPECT_EQ(a.metrics().replies(proto::ACTION_OK), 0u);
  // The replay window of B's session works as A's would.
  c->SendObservation(WithToken(2, token));
  EXPECT_FALSE(c->ReadAction(300));
  EXPECT_EQ(b.metrics().drops(DropReason::kReplay), 1u);
}

TEST_F(FleetTokenTest, AForgedTokenIsDroppedAndCounted) {
  Server& a = Start(7);
  Server& b = Start(7);
  auto c = SessionOnAToB(a, b);
  std::string forged = c->info().session_token();
  forged[20] ^= 0x01;  // inside the expiry: a robot extending its own session
  c->SendObservation(WithToken(1, forged));
  EXPECT_FALSE(c->ReadAction(300)) << "a forged token must not be answered";
  // Without any token, the session is simply unknown to B.
  c->SendObservation(RandomObservation(2, 11));
  EXPECT_FALSE(c->ReadAction(300));
  // A token of another fleet (another secret), its datagram sealed with the key that token
  // gives: forged too.
  FleetSecret other("another fleet's secret, 32 bytes or more .....");
  TokenClaims claims;
  claims.session_id = c->session_id();
  claims.expires_unix_s = UnixSeconds() + 60;
  claims.deadline_ms = 8;
  claims.profile = testing::Go1Profile();
  claims.model_identity = policies_[1]->identity();
  wire::SessionKey key{};
  const std::string theirs = other.Issue(claims, &key);
  c->AdoptSession(c->session_id(), key);
  c->SendObservation(WithToken(3, theirs));
  EXPECT_FALSE(c->ReadAction(300));
  EXPECT_EQ(b.metrics().drops(DropReason::kBadToken), 2u);
  EXPECT_EQ(b.metrics().drops(DropReason::kUnknownSession), 1u);
  EXPECT_EQ(b.metrics().total_drops(), 3u);
  EXPECT_NE(b.metrics().Render().find("morphd_dropped_packets_total{reason=\"bad_token\"} 2"),
            std::string::npos);
  EXPECT_EQ(b.metrics().replies(proto::ACTION_OK) + b.metrics().replies(proto::ACTION_SESSION_REFUSED), 0u);
}

TEST_F(FleetTokenTest, ExpiredTokensAndTokensOfAnotherModelAreRefusedSayingWhy) {
  Server& a = Start(7);
  Server& b = Start(7);
  Server& upgraded = Start(8);  // another model: a replica of the rolling update's new version
  auto c = SessionOnAToB(a, upgraded);
  c->SendObservation(WithToken(1, c->info().session_token()));
  auto act = c->ReadAction();
  ASSERT_TRUE(act);
  EXPECT_EQ(act->status(), proto::ACTION_SESSION_REFUSED);
  EXPECT_EQ(act->joint_targets_size(), 0) << "no action of another model for this session";
  EXPECT_NE(act->detail().find("but this replica serves"), std::string::npos) << act->detail();
  EXPECT_NE(act->detail().find(policies_[0]->identity()), std::string::npos) << act->detail();

  // An expired token, as the fleet would have issued it: authentic, so B says why.
  FleetSecret secret = FleetSecret::Load(secret_file_);
  TokenClaims claims;
  claims.session_id = 0x5eed;
  claims.expires_unix_s = UnixSeconds() - 5;
  claims.deadline_ms = 2000;  // the fixture's server deadline: the renewed token's reply below
                              // is ACTION_OK under a sanitizer too (8 ms degraded it there)
  claims.profile = testing::Go1Profile();
  claims.model_identity = policies_[1]->identity();
  wire::SessionKey key{};
  const std::string token = secret.Issue(claims, &key);
  TestClient raw(b.tcp_port());
  raw.AdoptSession(claims.session_id, key);
  raw.RetargetUdp(b.udp_port());
  raw.SendObservation(WithToken(1, token));
  const auto r = raw.ReadAction(2000);
  ASSERT_TRUE(r) << "an expired but authentic token gets an answer";
  EXPECT_EQ(r->status(), proto::ACTION_SESSION_REFUSED);
  EXPECT_NE(r->detail().find("session token expired"), std::string::npos) << r->detail();
  EXPECT_NE(r->detail().find("open a new session"), std::string::npos) << r->detail();
  // The same token a replica of its own model accepts once renewed: only expiry was wrong.
  claims.expires_unix_s = UnixSeconds() + 60;
  const std::string renewed = secret.Issue(claims, &key);
  raw.AdoptSession(claims.session_id, key);
  raw.SendObservation(WithToken(2, renewed));
  const auto ok = raw.ReadAction(2000);
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status(), proto::ACTION_OK) << ok->detail();
}

TEST_F(FleetTokenTest, ABadSecretFileIsAConfigErrorNamingIt) {
  const std::string short_file = secret_file_ + ".short";
  std::ofstream(short_file) << "too short\n";
  proto::ServeConfig c = TestConfig();
  c.set_fleet_secret_file(short_file);
  try {
    Server s(c, RandomPolicy(7));
    FAIL() << "a 9-byte secret must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(short_file), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at least 32 bytes"), std::string::npos) << e.what();
  }
  std::remove(short_file.c_str());
  c.set_fleet_secret_file(secret_file_ + ".missing");
  EXPECT_THROW(Server(c, RandomPolicy(7)), ConfigError);
}

}  // namespace
}  // namespace morphd::server::test
