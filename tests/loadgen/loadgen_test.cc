// The load generator against a real in-process server on 127.0.0.1: every request is
// accounted for (answered by status, late or lost) and the sessions end with it.
#include "loadgen/loadgen.h"

#include <gtest/gtest.h>

#include "server/server.h"
#include "tests/support/log_checked_test.h"

namespace morphd::loadgen {
namespace {

class LoadgenTest : public testing::LogCheckedTest {};

TEST_F(LoadgenTest, AccountsForEveryRequestOnASmallFleet) {
  proto::ServeConfig cfg;
  cfg.set_bind_address("127.0.0.1");
  cfg.set_tcp_port(0);
  cfg.set_udp_port(0);
  cfg.set_metrics_port(-1);
  cfg.set_credential("lg");
  cfg.mutable_scheduler()->set_deadline_ms(500);  // a loaded CI machine must not matter here
  server::Server srv(cfg, models::Policy::CreateRandom(proto::ModelArchitecture(), 3));
  srv.Start();
  LoadgenConfig c;
  c.tcp_port = srv.tcp_port();
  c.credential = "lg";
  c.robots = 6;
  c.seconds = 0.6;
  c.warmup_seconds = 0.1;
  c.usable_ms = 1000;
  const LoadgenResult r = RunLoad(c);
  ASSERT_TRUE(r.error.empty()) << r.error;
  // 6 robots x 50 Hz x 0.6 s, give or take the phase of each robot
  EXPECT_NEAR(static_cast<double>(r.sent), 180.0, 12.0);
  EXPECT_EQ(r.ok + r.degraded + r.shed + r.deadline_exceeded + r.invalid + r.other + r.lost, r.sent);
  EXPECT_EQ(r.rtt.count(), r.sent);
  EXPECT_EQ(r.invalid, 0u);
  EXPECT_GT(r.ok + r.degraded, 0u);  // under the thread sanitizer most replies degrade
  EXPECT_GT(r.mean_steps, 0.0);
  EXPECT_GT(srv.metrics().requests.load(), r.sent);  // warm-up requests were served too
  // Goodbyes close the sessions
  for (int i = 0; i < 200 && srv.sessions() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(srv.sessions(), 0u);
  srv.Shutdown();
}

TEST_F(LoadgenTest, ARefusedSessionIsAnErrorNotAFigure) {
  proto::ServeConfig cfg;
  cfg.set_bind_address("127.0.0.1");
  cfg.set_tcp_port(0);
  cfg.set_udp_port(0);
  cfg.set_metrics_port(-1);
  cfg.set_credential("right");
  server::Server srv(cfg, models::Policy::CreateRandom(proto::ModelArchitecture(), 3));
  srv.Start();
  LoadgenConfig c;
  c.tcp_port = srv.tcp_port();
  c.credential = "wrong";
  c.robots = 2;
  const LoadgenResult r = RunLoad(c);
  EXPECT_NE(r.error.find("REFUSAL_BAD_CREDENTIAL"), std::string::npos) << r.error;
  EXPECT_FALSE(Meets(r, CapacityCriteria()));
  srv.Shutdown();
}

}  // namespace
}  // namespace morphd::loadgen
