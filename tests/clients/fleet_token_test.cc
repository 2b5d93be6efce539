// The robot's side of sessions any replica can answer (server/session_token.h): two real
// servers on 127.0.0.1 and 127.0.0.2 with one fleet secret behind one name. The robot's
// session is on its first choice; that replica goes away; the robot keeps its session and
// sends its observations to the other replica, which answers them from the session token
// although it never answered this robot's Hello (here it refuses every Hello: its credential
// differs, so the only way it can answer is the token).
#include <gtest/gtest.h>

#include <fstream>
#include <thread>

#include "clients/discovery.h"
#include "clients/session.h"
#include "models/policy.h"
#include "server/server.h"
#include "tests/clients/test_robots.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/time_scale.h"
#include "tests/support/temp_path.h"

namespace morphd::clients {
namespace {

class FleetTokenSessionTest : public morphd::testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    secret_ = morphd::testing::TempPath("fleet_token_secret");
    hosts_ = morphd::testing::TempPath("fleet_token_hosts");
    std::ofstream(secret_) << "a fleet secret of more than thirty-two bytes, for the test\n";
    std::ofstream(hosts_) << "127.0.0.1 fleet\n127.0.0.2 fleet\n";
  }
  void TearDown() override {
    for (auto& s : servers_)
      if (s) s->Shutdown();
    std::remove(secret_.c_str());
    std::remove(hosts_.c_str());
    LogCheckedTest::TearDown();
  }
  std::unique_ptr<server::Server> Start(const std::string& ip, uint16_t tcp, uint16_t udp,
                                        const std::string& credential) {
    proto::ServeConfig c;
    c.set_bind_address(ip);
    c.set_tcp_port(tcp);
    c.set_udp_port(udp);
    c.set_metrics_port(-1);
    c.set_credential(credential);
    c.set_fleet_secret_file(secret_);
    c.mutable_scheduler()->set_max_batch(4);
    c.mutable_scheduler()->set_deadline_ms(1000);  // a protocol test, not a timing one
    proto::ModelArchitecture arch;
    auto s = std::make_unique<server::Server>(c, models::Policy::CreateRandom(arch, 7));
    s->Start();
    return s;
  }
  double TimeToAnswer(ClientSession& s, double timeout_s) {
    const double t0 = MonotonicSeconds();
    obs::PolicyInput in;
    in.gait = {0.5f, 0.f, 0.f};
    while (MonotonicSeconds() - t0 < timeout_s) {
      const double tick = MonotonicSeconds();
      if (s.Exchange(in, tick + 0.016)) return MonotonicSeconds() - t0;
      const double left = tick + 0.02 - MonotonicSeconds();
      if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
    }
    return 1e9;
  }
  std::string secret_, hosts_;
  std::vector<std::unique_ptr<server::Server>> servers_;
};

TEST_F(FleetTokenSessionTest, TheNextReplicaAnswersTheSessionFromItsTokenBeforeAnyHello) {
  ExpectLog(spdlog::level::err, "REFUSAL_BAD_CREDENTIAL");
  ExpectLog(spdlog::level::warn, "moving to the next server");  // the shutdown's notice
  ExpectLog(spdlog::level::warn, "cannot connect");  // the lost replica, tried again
  servers_.push_back(Start("127.0.0.1", 0, 0, "fleet-credential"));
  const uint16_t tcp = servers_[0]->tcp_port(), udp = servers_[0]->udp_port();
  servers_.push_back(Start("127.0.0.2", tcp, udp, "another-credential"));
  // A robot id whose first choice is 127.0.0.1, the replica that takes its Hellos.
  std::string id;
  for (int i = 0; id.empty(); ++i) {
    auto rank = ResolveAllIpv4("fleet", tcp, hosts_);
    RendezvousOrder("go1-" + std::to_string(i), &rank);
    if (FormatAddress(rank[0]) == "127.0.0.1:" + std::to_string(tcp)) id = "go1-" + std::to_string(i);
  }
  proto::SessionConfig cfg;
  auto* e = cfg.add_server();
  e->set_host("fleet");
  e->set_tcp_port(tcp);
  cfg.set_hosts_file(hosts_);
  cfg.set_robot_id(id);
  cfg.set_credential("fleet-credential");
  ClientSession s(cfg, testing::Go1Description());
  s.Start();
  ASSERT_LT(TimeToAnswer(s, 3.0 * testing::TimeScale()), 2.0 * testing::TimeScale());
  ASSERT_EQ(s.server_address(), "127.0.0.1:" + std::to_string(tcp));
  const uint64_t id_before = s.session_id();
  ASSERT_NE(id_before, 0u);

  servers_[0]->Shutdown();  // the robot's replica goes away (notice, goodbye, sockets closed)
  const double t = TimeToAnswer(s, 3.0 * testing::TimeScale());
  EXPECT_LT(t, 0.5 * testing::TimeScale()) << "no answer from the other replica after " << t << " s";
  // Answered within the same session, by the replica that refuses this robot's Hellos.
  EXPECT_EQ(s.session_id(), id_before);
  EXPECT_EQ(s.counters().sessions, 1u);
  for (int i = 0; i < 10; ++i)
    EXPECT_LT(TimeToAnswer(s, 0.5 * testing::TimeScale()), 0.5 * testing::TimeScale());
  EXPECT_GE(servers_[1]->metrics().replies(proto::ACTION_OK), 11u);
  EXPECT_GE(s.counters().refusals, 1u);
  s.Stop();
}

}  // namespace
}  // namespace morphd::clients
