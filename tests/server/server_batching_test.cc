// End to end on 127.0.0.1 with real sockets, what the scheduler does: batched actions equal to
// a direct call of the sampler across robots, the workspace's helper threads, shards, DDIM and
// warm start, deadline degradation, shedding, hot reload. Small random policies
// (Policy::CreateRandom) keep it fast. Sessions, bad input, probes, shutdown and drain:
// server_test.cc.
#include "tests/server/server_fixture.h"

#include <cmath>

namespace morphd::server {
namespace {

using namespace test;  // NOLINT: the fixture's helpers
using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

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

// Every (Go1) robot sends an observation, twice; each reply must be ACTION_OK with the direct
// sampler call's action. Returns the largest batch_rows a reply reported (0 on a failure).
uint32_t TwoRoundsOfDirectActions(const models::Policy& policy, const models::SampleOptions& opts,
                                  const std::vector<std::unique_ptr<TestClient>>& clients) {
  uint32_t max_rows = 0;
  for (uint64_t seq = 1; seq <= 2; ++seq) {
    std::vector<proto::Observation> sent;
    for (size_t i = 0; i < clients.size(); ++i) {
      sent.push_back(RandomObservation(seq, 1000 * seq + i));
      clients[i]->SendObservation(sent.back());
    }
    for (size_t i = 0; i < clients.size(); ++i) {
      auto a = clients[i]->ReadAction();
      if (!a || a->status() != proto::ACTION_OK) {
        ADD_FAILURE() << "robot " << i << " seq " << seq << ": "
                      << (a ? a->DebugString() : std::string("no reply"));
        return 0;
      }
      max_rows = std::max(max_rows, a->batch_rows());
      const auto want =
          DirectAction(policy, opts, clients[i]->session_id(), sent[i], testing::Go1Profile());
      for (int j = 0; j < 12; ++j)
        EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5) << "robot " << i << " joint " << j;
    }
  }
  return max_rows;
}

TEST_F(ServerTest, TwoSchedulerThreadsGiveTheSameActions) {
  // scheduler.threads 2: batches of >= 32 rows may be split over the workspace's helper (the
  // scheduler uses it where it measured faster); a row's action must not depend on that.
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_max_batch(48);
  cfg.mutable_scheduler()->set_threads(2);
  StartServer(cfg);
  std::vector<std::unique_ptr<TestClient>> clients;
  for (int i = 0; i < 40; ++i) clients.push_back(Connect(testing::Go1Profile()));
  EXPECT_GT(TwoRoundsOfDirectActions(*policy_, server_->scheduler().options(), clients), 1u);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_OK), 80u);
}

TEST_F(ServerTest, TwoShardsSplitTheRobotsAndGiveTheSameActions) {
  // scheduler.shards 2: two batch schedulers, the sessions dealt round robin; every robot gets
  // the action of the direct sampler call whichever shard serves it, both shards serve half,
  // and the shared gauges come back to zero.
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_shards(2);
  StartServer(cfg);
  ASSERT_EQ(server_->scheduler().shards(), 2);
  std::vector<std::unique_ptr<TestClient>> clients;
  for (int i = 0; i < 10; ++i) clients.push_back(Connect(testing::Go1Profile()));
  TwoRoundsOfDirectActions(*policy_, server_->scheduler().options(), clients);
  EXPECT_EQ(server_->scheduler().shard(0).rows_answered(), 10u);
  EXPECT_EQ(server_->scheduler().shard(1).rows_answered(), 10u);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_OK), 20u);
  // A shard updates the gauge just after its last send: give it a moment
  for (int i = 0; i < 200 && server_->metrics().in_flight.load() != 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(server_->metrics().in_flight.load(), 0);
  EXPECT_EQ(server_->metrics().queued.load(), 0);
}

TEST_F(ServerTest, NewSessionsFillTheShardWhoseRobotsLeft) {
  // Four robots are dealt 0, 1, 0, 1 (the fewest live sessions, the lowest shard on a tie);
  // when the two on shard 0 leave, the next two both go to shard 0 (round robin would have
  // put one of them on shard 1, leaving 1 against 3), and each is served there.
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_shards(2);
  StartServer(cfg);
  Scheduler& sch = server_->scheduler();
  std::vector<std::unique_ptr<TestClient>> clients;
  for (int i = 0; i < 4; ++i) clients.push_back(Connect(testing::Go1Profile()));
  EXPECT_EQ(sch.sessions_on(0), 2);
  EXPECT_EQ(sch.sessions_on(1), 2);
  clients[0].reset();  // shard 0's robots close their connections
  clients[2].reset();
  for (int i = 0; i < 300 && sch.sessions_on(0) != 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(sch.sessions_on(0), 0) << "the leases of the closed sessions were not given back";
  EXPECT_EQ(sch.sessions_on(1), 2);
  clients[0] = Connect(testing::Go1Profile());
  clients[2] = Connect(testing::Go1Profile());
  EXPECT_EQ(sch.sessions_on(0), 2);
  EXPECT_EQ(sch.sessions_on(1), 2);
  const uint64_t on0 = sch.shard(0).rows_answered(), on1 = sch.shard(1).rows_answered();
  for (int i : {0, 2}) {
    clients[i]->SendObservation(RandomObservation(1, 31 + i));
    auto a = clients[i]->ReadAction();
    ASSERT_TRUE(a && a->status() == proto::ACTION_OK) << (a ? a->DebugString() : "no reply");
  }
  EXPECT_EQ(sch.shard(0).rows_answered(), on0 + 2);
  EXPECT_EQ(sch.shard(1).rows_answered(), on1);
}

TEST_F(ServerTest, HotReloadWithTwoShardsTellsTheRobotsOnce) {
  // Both shards swap; the robots get one notice, the metrics count one reload, and the
  // sessions of either shard are then served by the new model.
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_shards(2);
  StartServer(cfg, /*model_seed=*/7);
  auto c0 = Connect(testing::Stoch4Profile());
  auto c1 = Connect(testing::Stoch4Profile());
  auto next = RandomPolicy(8);
  server_->Reload(next);
  for (auto* c : {c0.get(), c1.get()}) {
    auto n = c->ReadFrame(3000);
    ASSERT_TRUE(n && n->has_notice()) << (n ? n->DebugString() : "nothing");
    EXPECT_EQ(n->notice().model_identity(), next->identity());
    EXPECT_FALSE(c->ReadFrame(300)) << "a second notice";
  }
  EXPECT_EQ(server_->metrics().model_reloads.load(), 1u);
  EXPECT_EQ(server_->scheduler().shard(0).policy()->identity(), next->identity());
  EXPECT_EQ(server_->scheduler().shard(1).policy()->identity(), next->identity());
  const auto opts = server_->scheduler().options();
  for (auto* c : {c0.get(), c1.get()}) {
    const auto o = RandomObservation(1, 21);
    c->SendObservation(o);
    auto a = c->ReadAction();
    ASSERT_TRUE(a && a->status() == proto::ACTION_OK);
    const auto want = DirectAction(*next, opts, c->session_id(), o, testing::Stoch4Profile());
    for (int j = 0; j < 12; ++j) EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5);
  }
  EXPECT_EQ(server_->scheduler().shard(0).rows_answered(), 1u);
  EXPECT_EQ(server_->scheduler().shard(1).rows_answered(), 1u);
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

// scheduler.warm_start_steps: a full-quality reply runs the last k steps from the robot's
// previous action (in its observation), says so in SessionInfo and steps_used, and equals the
// direct sampler call with the warm start (and not the cold one).
TEST_F(ServerTest, WarmStartRunsTheLastStepsFromThePreviousActionInTheObservation) {
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_warm_start_steps(20);
  StartServer(cfg);
  EXPECT_EQ(server_->scheduler().options().warm_start_steps, 20);
  auto c = Connect(testing::Go1Profile());
  EXPECT_EQ(c->info().diffusion_steps(), 20u);
  const auto o = RandomObservation(5, 43);
  c->SendObservation(o);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  ASSERT_EQ(a->status(), proto::ACTION_OK);
  EXPECT_EQ(a->steps_used(), 20u);
  const auto want = DirectAction(*policy_, server_->scheduler().options(), c->session_id(), o,
                                 testing::Go1Profile());
  models::SampleOptions cold = server_->scheduler().options();
  cold.warm_start_steps = 0;
  cold.steps = 60;
  const auto cold_action = DirectAction(*policy_, cold, c->session_id(), o, testing::Go1Profile());
  double moved = 0;
  for (int j = 0; j < 12; ++j) {
    EXPECT_NEAR(a->joint_targets(j), want[j], 1e-5);
    moved += std::abs(a->joint_targets(j) - cold_action[j]);
  }
  EXPECT_GT(moved, 1e-3);
  cfg.mutable_scheduler()->set_warm_start_steps(61);
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "accepted warm_start_steps 61";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("scheduler.warm_start_steps"), std::string::npos) << e.what();
  }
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

}  // namespace
}  // namespace morphd::server
