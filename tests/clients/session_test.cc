#include "clients/session.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "tests/clients/fake_server.h"
#include "tests/clients/test_robots.h"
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

}  // namespace
}  // namespace morphd::clients
