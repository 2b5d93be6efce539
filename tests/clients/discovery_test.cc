// Discovery (clients/discovery.h) and the session's use of it: a name standing for several
// replicas (a hosts-format file here, a headless Service's DNS answer on Kubernetes), robots
// spread over them by rendezvous hash, failover at once to the robot's next replica, and no
// move back when the first one returns.
#include "clients/discovery.h"

#include <arpa/inet.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "clients/session.h"
#include "tests/clients/fake_server.h"
#include "tests/clients/test_robots.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/time_scale.h"
#include "tests/support/temp_path.h"

namespace morphd::clients {
namespace {

using testing::FakeServer;

std::string Ip(const sockaddr_in& a) { return FormatAddress(a); }

class DiscoveryTest : public morphd::testing::LogCheckedTest {};

TEST_F(DiscoveryTest, HostsFileLookupReadsNamesAliasesAndSkipsTheRest) {
  const std::string text =
      "# fleet\n127.0.0.1 morphd-fleet localhost\n"
      "::1 morphd-fleet\n"              // IPv6: skipped
      "127.0.0.2   other morphd-fleet # alias in second place\n"
      "not-an-address morphd-fleet\n"
      "127.0.0.3 morphd-fleet-2\n";     // a longer name is another name
  const auto a = HostsLookup(text, "morphd-fleet");
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(ntohl(a[0].s_addr), 0x7f000001u);
  EXPECT_EQ(ntohl(a[1].s_addr), 0x7f000002u);
  EXPECT_TRUE(HostsLookup(text, "nobody").empty());
}

TEST_F(DiscoveryTest, ResolvesEveryAddressOfANameOnce) {
  const std::string file = morphd::testing::TempPath("discovery_hosts");
  std::ofstream(file) << "127.0.0.1 fleet\n127.0.0.2 fleet\n127.0.0.3 fleet\n127.0.0.2 fleet\n";
  const auto all = ResolveAllIpv4("fleet", 7800, file);
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(Ip(all[0]), "127.0.0.1:7800");
  EXPECT_EQ(Ip(all[2]), "127.0.0.3:7800");
  // A literal address needs no resolver; a name not in the file goes to the system resolver.
  EXPECT_EQ(Ip(ResolveAllIpv4("127.0.0.9", 1, file).at(0)), "127.0.0.9:1");
  const auto lo = ResolveAllIpv4("localhost", 7800, file);
  ASSERT_FALSE(lo.empty());
  EXPECT_EQ(ntohl(lo[0].sin_addr.s_addr) >> 24, 127u);
  std::remove(file.c_str());
  try {
    ResolveAllIpv4("fleet", 7800, file);
    FAIL() << "a missing hosts file must be an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
}

TEST_F(DiscoveryTest, RendezvousSpreadsRobotsAndALostReplicaMovesOnlyItsOwn) {
  std::vector<sockaddr_in> fleet;
  for (const char* ip : {"10.0.0.1", "10.0.0.2", "10.0.0.3"}) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(7800);
    ::inet_pton(AF_INET, ip, &a.sin_addr);
    fleet.push_back(a);
  }
  std::map<std::string, int> first;
  std::map<std::string, std::string> top, second;
  for (int i = 0; i < 300; ++i) {
    const std::string id = "go1-" + std::to_string(i);
    auto order = fleet;
    RendezvousOrder(id, &order);
    auto again = fleet;
    std::reverse(again.begin(), again.end());
    RendezvousOrder(id, &again);
    EXPECT_EQ(Ip(order[0]), Ip(again[0])) << "the ranking must not depend on the resolver's order";
    ++first[Ip(order[0])];
    top[id] = Ip(order[0]);
    second[id] = Ip(order[1]);
  }
  ASSERT_EQ(first.size(), 3u);
  for (const auto& [ip, n] : first) {
    EXPECT_GT(n, 70) << ip;  // 100 each expected; 70 is > 4 standard deviations below
    EXPECT_LT(n, 130) << ip;
  }
  // Without 10.0.0.2, robots that preferred another replica keep it; the others go to their
  // second choice.
  std::vector<sockaddr_in> two = {fleet[0], fleet[2]};
  for (const auto& [id, ip] : top) {
    auto order = two;
    RendezvousOrder(id, &order);
    EXPECT_EQ(Ip(order[0]), ip == "10.0.0.2:7800" ? second[id] : ip) << id;
  }
}

// Three fake replicas on 127.0.0.1, .2, .3 with the same ports, one name for them all.
class FleetSessionTest : public morphd::testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    for (int i = 0; i < 3; ++i) {
      auto s = std::make_unique<FakeServer>();
      s->set_host("127.0.0." + std::to_string(i + 1));
      s->set_action_value(0.1f * (i + 1));
      if (i > 0) s->set_ports(servers_[0]->tcp_port(), servers_[0]->udp_port());
      s->Start();
      servers_.push_back(std::move(s));
    }
    hosts_ = morphd::testing::TempPath("fleet_hosts");
    std::ofstream(hosts_) << "127.0.0.1 fleet\n127.0.0.2 fleet\n127.0.0.3 fleet\n";
  }
  void TearDown() override {
    std::remove(hosts_.c_str());
    LogCheckedTest::TearDown();
  }
  proto::SessionConfig Config(const std::string& robot_id) {
    proto::SessionConfig c;
    auto* e = c.add_server();
    e->set_host("fleet");
    e->set_tcp_port(servers_[0]->tcp_port());
    c.set_hosts_file(hosts_);
    c.set_robot_id(robot_id);
    return c;
  }
  // The robot's ranking of the three replicas.
  std::vector<std::string> Ranking(const std::string& robot_id) {
    auto all = ResolveAllIpv4("fleet", servers_[0]->tcp_port(), hosts_);
    RendezvousOrder(robot_id, &all);
    std::vector<std::string> out;
    for (const auto& a : all) out.push_back(Ip(a));
    return out;
  }
  FakeServer& ServerAt(const std::string& address) {
    for (auto& s : servers_)
      if (address.rfind(s->host() + ":", 0) == 0) return *s;
    throw std::runtime_error("no fake server at " + address);
  }
  double TimeToAnswer(ClientSession& s, double timeout_s) {
    const double t0 = MonotonicSeconds();
    obs::PolicyInput in;
    while (MonotonicSeconds() - t0 < timeout_s) {
      const double tick = MonotonicSeconds();
      if (s.Exchange(in, tick + 0.016)) return MonotonicSeconds() - t0;
      const double left = tick + 0.02 - MonotonicSeconds();
      if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
    }
    return 1e9;
  }
  std::vector<std::unique_ptr<FakeServer>> servers_;
  std::string hosts_;
};

TEST_F(FleetSessionTest, RobotsSpreadOverTheNamesReplicasEachOnItsFirstChoice) {
  std::set<std::string> used;
  std::vector<std::unique_ptr<ClientSession>> robots;
  for (int i = 0; i < 9; ++i) {
    const std::string id = "robot-" + std::to_string(i);
    robots.push_back(std::make_unique<ClientSession>(Config(id), testing::Go1Description()));
    robots.back()->Start();
  }
  for (int i = 0; i < 9; ++i) {
    const std::string id = "robot-" + std::to_string(i);
    ASSERT_LT(TimeToAnswer(*robots[i], 3.0 * testing::TimeScale()), 2.0 * testing::TimeScale()) << id;
    EXPECT_EQ(robots[i]->server_address(), Ranking(id)[0]) << id;
    used.insert(robots[i]->server_address());
  }
  // Nine robots over three replicas: all on one has probability 3^-8 for random ports.
  EXPECT_GE(used.size(), 2u);
  int sessions = 0;
  for (auto& s : servers_) sessions += s->sessions();
  EXPECT_EQ(sessions, 9);
  for (auto& r : robots) r->Stop();
}

TEST_F(FleetSessionTest, FailsOverAtOnceToItsNextReplicaAndStaysWhenTheFirstReturns) {
  ExpectLog(spdlog::level::warn, "server closed the connection");
  const std::string id = "go1-07";
  const auto rank = Ranking(id);
  ClientSession s(Config(id), testing::Go1Description());
  s.Start();
  ASSERT_LT(TimeToAnswer(s, 3.0 * testing::TimeScale()), 2.0 * testing::TimeScale());
  ASSERT_EQ(s.server_address(), rank[0]);
  ServerAt(rank[0]).Stop();  // every socket closed, as a killed process's
  const double t = TimeToAnswer(s, 3.0 * testing::TimeScale());
  // The next replica is on this machine: its first answer comes within a few ticks.
  EXPECT_LT(t, 0.2 * testing::TimeScale()) << "failover took " << t << " s";
  EXPECT_EQ(s.server_address(), rank[1]);
  EXPECT_EQ(s.counters().failovers, 1u);
  // The first choice comes back: the robot stays where it is (no rebalancing).
  ServerAt(rank[0]).Start();
  for (int i = 0; i < 25; ++i) TimeToAnswer(s, 0.1);
  EXPECT_EQ(s.server_address(), rank[1]);
  EXPECT_EQ(s.counters().sessions, 2u);
  s.Stop();
}

}  // namespace
}  // namespace morphd::clients
