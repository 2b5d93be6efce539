// The farm end to end: simulated robots through the real daemon and sessions against an
// in-process `morphd serve` (the shipped policy if models/policies/ has one, else an untrained
// random one). Every observation is accounted for (sent = answered + late + lost, and the
// session's own counts agree), injected loss is counted as lost, and a server restart is seen
// by the watchdog (hold -> crouch -> blend back) and by the sessions (reconnect).
#include "sim/farm/farm.h"

#include <set>
#include <string>

#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "server/cli.h"
#include "tests/support/log_checked_test.h"

namespace morphd::farm {
namespace {

class FarmTest : public testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    // The server says so when it has no trained model to load (and then serves a random one).
    std::string path;
    server::LoadServePolicy(proto::ServeConfig(), &path);
    if (path.empty()) ExpectLog(spdlog::level::warn, "UNTRAINED");
  }
};

proto::FarmConfig SmallFarm(const std::string& robots, double seconds, const std::string& clock) {
  proto::FarmConfig c;
  c.set_robots(robots);
  c.set_duration_s(seconds);
  c.set_clock(clock);
  c.set_lockstep_max_speed(0);  // CI: as fast as the answers come
  c.set_summary(false);
  // A protocol test, not a timing one: a loaded CI machine must not turn answers late.
  c.mutable_server()->mutable_scheduler()->set_deadline_ms(250);
  c.mutable_daemon()->mutable_session()->set_answer_deadline_s(0.25);
  // Lockstep: the session's silence watch runs on the wall clock, and a lost observation
  // followed by a slow answer on a loaded machine is 0.3 s (the default) of wall silence,
  // which would fail the session over mid-run; simulated time is what these tests are about.
  if (clock == "lockstep") c.mutable_daemon()->mutable_session()->set_failover_after_s(10);
  auto* s = c.mutable_daemon()->mutable_safety();
  s->set_stand_up_s(0.5);
  // An untrained policy's actions are clamped to the joint limits instead of rejected, and its
  // flailing does not latch a tilt stop: this test is about the exchanges, not about walking.
  s->set_max_action_rad(1e9);
  s->set_max_tilt_rad(10);
  return c;
}

void ExpectCountersAddUp(const FarmRobotReport& r) {
  SCOPED_TRACE(r.name);
  EXPECT_EQ(r.sent, r.answered + r.late + r.lost);
  EXPECT_EQ(r.ticks, r.sent + r.no_session + r.not_asked);
  // Counted independently by the client session.
  EXPECT_EQ(r.session_sent, r.sent);
  // Lockstep applies an answer slower than the deadline too (counted late); real time does not.
  EXPECT_GE(r.session_answered, r.answered);
  EXPECT_EQ(r.rtt.count(), r.sent);
}

TEST_F(FarmTest, LockstepRobotsGetEveryActionWithinTheDeadline) {
  const proto::FarmConfig c = SmallFarm("go1=1,stoch4=1,stoch5=1", 3.0, "lockstep");
  const FarmReport rep = RunFarm(c);
  ASSERT_EQ(rep.robots.size(), 3u);
  for (const auto& r : rep.robots) {
    SCOPED_TRACE(r.name);
    ExpectCountersAddUp(r);
    EXPECT_EQ(r.ticks, 150u);  // 3 s at 50 Hz
    EXPECT_EQ(r.sent, r.ticks);
    EXPECT_EQ(r.answered, r.sent);
    EXPECT_EQ(r.late + r.lost + r.no_session, 0u);
    EXPECT_EQ(r.session_answered, r.answered);
    EXPECT_EQ(r.sessions, 1u);
    EXPECT_LE(r.rtt.QuantileUs(1.0), 250e3);
    EXPECT_EQ(r.holds, 0u);  // never without an answer once standing
    EXPECT_NEAR(r.sim_time_s, 3.0, 1e-9);
    EXPECT_EQ(r.log.size(), 150u);
    // The log holds what the daemon told the policy: the farm's default command, from tick 0.
    EXPECT_FLOAT_EQ(r.log.front().command[0], 0.4f);
    EXPECT_FLOAT_EQ(r.log.back().command[0], 0.4f);
    EXPECT_FLOAT_EQ(r.log.back().theta[0], 0.5f);  // trot
    EXPECT_GE(r.active_ticks, 90u);  // in charge after the 0.5 s stand-up and 0.5 s blend-in
  }
  EXPECT_EQ(rep.sent, 450u);
  EXPECT_EQ(rep.answered, 450u);
  EXPECT_EQ(rep.rtt.count(), 450u);
  // The JSON reads back as its schema (proto/results.proto): counts as numbers, names escaped.
  proto::FarmResult back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(FarmJson(rep), &back).ok());
  ASSERT_EQ(back.per_robot_size(), 3);
  std::set<std::string> names;
  for (const auto& r : back.per_robot()) names.insert(r.name());
  EXPECT_EQ(names, (std::set<std::string>{"go1#0", "stoch4#0", "stoch5#0"}));
  EXPECT_EQ(back.overall().sent(), 450);
  EXPECT_EQ(back.overall().rtt().count(), 450);
  EXPECT_TRUE(back.overall().kept_real_time().has_null_value());  // lockstep
  EXPECT_NE(LatencySvg(rep).find("<polyline"), std::string::npos);
}

TEST_F(FarmTest, TheDaemonFollowsAGroupsCommandSchedule) {
  proto::FarmConfig c = SmallFarm("", 2.5, "lockstep");
  auto* g = c.add_group();  // trot at 0.3 m/s, then pace at 0.2 m/s from 2 s on
  g->set_robot("stoch5");
  g->set_slope_deg(5);
  g->set_randomize(true);
  g->add_command()->set_vx(0.3);
  auto* later = g->add_command();
  later->set_start_s(2.0);
  later->set_vx(0.2);
  later->set_gait("pace");
  const FarmReport rep = RunFarm(c);
  ASSERT_EQ(rep.robots.size(), 1u);
  const auto& log = rep.robots[0].log;
  ASSERT_EQ(log.size(), 125u);
  // What the daemon told the policy, tick by tick.
  EXPECT_FLOAT_EQ(log[0].command[0], 0.3f);
  EXPECT_FLOAT_EQ(log[0].theta[0], 0.5f);    // trot
  EXPECT_FLOAT_EQ(log[99].command[0], 0.3f);  // t = 1.98 s
  EXPECT_FLOAT_EQ(log[100].command[0], 0.2f);  // t = 2.00 s
  EXPECT_FLOAT_EQ(log[100].theta[2], 0.5f);   // pace
  EXPECT_EQ(log[100].gait, Gait::kPace);
  ExpectCountersAddUp(rep.robots[0]);
}

TEST_F(FarmTest, InjectedLossIsCountedLostAndReproducible) {
  proto::FarmConfig c = SmallFarm("go1=1,stoch5=1", 3.0, "lockstep");
  c.mutable_faults()->set_loss(0.2);
  c.set_seed(7);
  const FarmReport a = RunFarm(c);
  FarmLive live;  // the live counts (the demo's status line) of the second run
  const FarmReport b = RunFarm(c, &live);
  ASSERT_EQ(a.robots.size(), 2u);
  EXPECT_EQ(live.ticks.load(), b.ticks);
  EXPECT_EQ(live.sent.load(), b.sent);
  EXPECT_EQ(live.answered.load(), b.answered);
  EXPECT_LE(live.lost.load(), b.lost);  // unresolved exchanges are counted lost at the end
  EXPECT_EQ(live.falls.load(), b.falls);
  EXPECT_EQ(live.holds.load(), b.holds);
  EXPECT_EQ(live.rtt.count(), b.answered + live.late.load() + live.lost.load());
  EXPECT_GT(live.sim_time_s.load(), 2.9);
  for (size_t i = 0; i < 2; ++i) {
    const auto& r = a.robots[i];
    SCOPED_TRACE(r.name);
    ExpectCountersAddUp(r);
    EXPECT_EQ(r.lost, r.fault_dropped_out);  // lockstep: only the injected loss is lost
    EXPECT_EQ(r.late, 0u);
    EXPECT_EQ(r.answered + r.lost, 150u);
    EXPECT_GT(r.lost, 10u);   // 20 % of 150: about 30
    EXPECT_LT(r.lost, 55u);
    EXPECT_GT(r.holds, 3u);   // each loss after the stand-up holds the last targets
    EXPECT_EQ(r.crouches, 0u);  // never 5 losses in a row (hold_s 0.1 s)
    // Seeded: the same losses on the same ticks, the same watchdog story.
    EXPECT_EQ(b.robots[i].lost, r.lost);
    EXPECT_EQ(b.robots[i].holds, r.holds);
  }
  EXPECT_NE(a.robots[0].lost, 0u);
}

TEST_F(FarmTest, RealtimeDelayBeyondTheDeadlineMakesEveryAnswerLateAndLossIsLost) {
  // Every answer is held 40 ms (> the 16 ms deadline): none is in time, the watchdog crouches;
  // 30 % of exchanges are lost on the way out or back and never answered.
  ExpectLog(spdlog::level::warn, "ramping to crouch");
  ExpectLog(spdlog::level::warn, " -> ");
  proto::FarmConfig c = SmallFarm("go1=1", 2.0, "realtime");
  c.mutable_daemon()->mutable_session()->set_answer_deadline_s(0.016);
  c.mutable_daemon()->mutable_session()->set_failover_after_s(10);  // keep the one session
  c.mutable_faults()->set_loss(0.3);
  c.mutable_faults()->set_delay_ms(40);
  const FarmReport rep = RunFarm(c);
  ASSERT_EQ(rep.robots.size(), 1u);
  const auto& r = rep.robots[0];
  ExpectCountersAddUp(r);
  EXPECT_EQ(r.answered, 0u);
  EXPECT_EQ(r.session_answered, 0u);
  EXPECT_GT(r.late, 30u);
  EXPECT_GT(r.lost, 10u);
  EXPECT_GT(r.fault_dropped_out, 0u);
  EXPECT_GT(r.fault_dropped_back, 0u);
  EXPECT_GE(r.lost, r.fault_dropped_out + r.fault_dropped_back);
  EXPECT_GE(r.rtt.QuantileUs(0.01), 40e3);  // every measured round trip carries the delay
  EXPECT_EQ(r.crouches, 1u);
  EXPECT_EQ(r.resumes, 0u);
}

TEST_F(FarmTest, RealtimeRobotsHoldCrouchAndResumeAcrossAServerRestart) {
  ExpectLog(spdlog::level::warn, "ramping to crouch");
  ExpectLog(spdlog::level::warn, "session with");  // ended; then no session with it while down
  ExpectLog(spdlog::level::warn, " -> ");          // safety transitions (ramp, safe) are warnings
  proto::FarmConfig c = SmallFarm("go1=1,stoch5=1", 4.0, "realtime");
  c.mutable_daemon()->mutable_session()->set_answer_deadline_s(0.016);
  c.mutable_daemon()->mutable_safety()->set_hold_s(0.1);
  c.mutable_daemon()->mutable_safety()->set_ramp_s(0.3);
  c.mutable_daemon()->mutable_safety()->set_blend_s(0.2);
  c.mutable_faults()->set_restart_at_s(1.2);
  c.mutable_faults()->set_restart_down_s(0.8);
  const FarmReport rep = RunFarm(c);
  EXPECT_EQ(rep.server_restarts, 1);
  ASSERT_EQ(rep.robots.size(), 2u);
  for (const auto& r : rep.robots) {
    SCOPED_TRACE(r.name);
    ExpectCountersAddUp(r);
    EXPECT_EQ(r.session_answered, r.answered);
    EXPECT_NEAR(static_cast<double>(r.ticks), 200.0, 2.0);
    EXPECT_GE(r.sessions, 2u);      // reconnected to the restarted server
    EXPECT_GT(r.no_session, 10u);   // 0.8 s down: ~40 ticks without a session
    EXPECT_GE(r.holds, 1u);
    EXPECT_GE(r.crouches, 1u);
    EXPECT_GE(r.resumes, 1u);
    EXPECT_GT(r.answered, 60u);     // before and after the restart
  }
}

}  // namespace
}  // namespace morphd::farm
