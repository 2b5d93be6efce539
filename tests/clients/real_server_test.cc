// The client session against the real `morphd serve` binary (an untrained random policy):
// the wire, the MAC and the session set-up agree with the server's, and failover between two
// real servers, one killed with SIGKILL, takes less than a second; one stopped with SIGTERM
// drains: its session is told to move, moves, and the process exits well before its bound.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <memory>
#include <thread>

#include "clients/session.h"
#include "tests/clients/test_robots.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

extern char** environ;

namespace morphd::clients {
namespace {

// One `morphd serve` process on ephemeral ports.
class ServeProcess {
 public:
  explicit ServeProcess(const std::string& tag) {
    port_file_ = morphd::testing::TempPath("clients_" + tag + ".json");
    std::remove(port_file_.c_str());
    std::vector<std::string> args = {MORPHD_BIN, "serve", "--bind_address=127.0.0.1", "--tcp_port=0", "--udp_port=0",
                                     "--metrics_port=0", "--port_file", port_file_,
                                     "--log.level=error",
                                     // A protocol test, not a timing one: a loaded CI machine
                                     // must not turn answers into DEADLINE_EXCEEDED.
                                     "--scheduler.deadline_ms=1000"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, MORPHD_BIN, nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
    for (int i = 0; i < 500 && tcp_ == 0; ++i) {
      std::ifstream f(port_file_);
      std::stringstream ss;
      ss << f.rdbuf();
      std::smatch m;
      const std::string s = ss.str();
      if (std::regex_search(s, m, std::regex("\"tcp\": *([0-9]+)"))) tcp_ = std::stoi(m[1]);
      else std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  ~ServeProcess() { Kill(SIGTERM); }
  void Kill(int sig) {
    if (pid_ <= 0) return;
    ::kill(pid_, sig);
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = -1;
  }
  int tcp_port() const { return tcp_; }

 private:
  pid_t pid_ = -1;
  int tcp_ = 0;
  std::string port_file_;
};

class RealServerTest : public morphd::testing::LogCheckedTest {
 protected:
  double TimeToAnswer(ClientSession& s, double timeout_s) {
    const double t0 = MonotonicSeconds();
    obs::PolicyInput in;
    in.gait = {0.5f, 0.f, 0.f};
    for (int i = 0; i < 4; ++i) in.history[i * obs::kStepDim + 2] = -1.f;
    while (MonotonicSeconds() - t0 < timeout_s) {
      const double tick = MonotonicSeconds();
      if (auto a = s.Exchange(in, tick + 0.016)) {
        for (float v : *a) EXPECT_TRUE(std::isfinite(v));
        return MonotonicSeconds() - t0;
      }
      const double left = tick + 0.02 - MonotonicSeconds();
      if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
    }
    return 1e9;
  }
  // A session configured with servers `a` then `b`, started and answered by `a`.
  std::unique_ptr<ClientSession> SessionOnFirstOf(const ServeProcess& a, const ServeProcess& b) {
    EXPECT_GT(a.tcp_port(), 0);
    EXPECT_GT(b.tcp_port(), 0);
    proto::SessionConfig cfg;
    cfg.add_server()->set_tcp_port(a.tcp_port());
    cfg.add_server()->set_tcp_port(b.tcp_port());
    auto s = std::make_unique<ClientSession>(cfg, testing::Go1Description());
    s->Start();
    EXPECT_LT(TimeToAnswer(*s, 3.0), 2.0);
    EXPECT_EQ(s->server_index(), 0);
    return s;
  }
};

TEST_F(RealServerTest, SessionWithTheRealServerGetsActions) {
  ServeProcess server("a");
  ASSERT_GT(server.tcp_port(), 0) << "morphd serve did not start";
  proto::SessionConfig cfg;
  cfg.add_server()->set_tcp_port(server.tcp_port());
  ClientSession s(cfg, testing::Go1Description());
  s.Start();
  EXPECT_LT(TimeToAnswer(s, 3.0), 2.0);
  for (int i = 0; i < 20; ++i) TimeToAnswer(s, 0.5);
  const auto c = s.counters();
  EXPECT_GE(c.answered, 21u);
  EXPECT_EQ(c.garbage, 0u);  // answers after their deadline count as stale, not garbage
  s.Stop();
}

TEST_F(RealServerTest, FailoverBetweenRealServersWithinASecond) {
  ExpectLog(spdlog::level::warn, "server closed the connection");
  ServeProcess a("fa"), b("fb");
  auto session = SessionOnFirstOf(a, b);
  if (HasFailure()) return;
  ClientSession& s = *session;
  a.Kill(SIGKILL);
  const double t = TimeToAnswer(s, 3.0);
  EXPECT_LT(t, 1.0) << "failover took " << t << " s";
  EXPECT_EQ(s.server_index(), 1);
  std::printf("failover to the second real server: first answer %.3f s after SIGKILL\n", t);
  s.Stop();
}

TEST_F(RealServerTest, SigtermDrainsTheSessionToTheNextServer) {
  ExpectLog(spdlog::level::warn, "server draining: moving to the next server");
  ServeProcess a("da"), b("db");
  auto session = SessionOnFirstOf(a, b);
  if (HasFailure()) return;
  ClientSession& s = *session;
  // SIGTERM while the robot ticks at 50 Hz: drain (default drain_timeout_ms 5000), exit.
  double exit_s = 0;
  const double t0 = MonotonicSeconds();
  std::thread killer([&] {
    a.Kill(SIGTERM);  // returns once the process has exited
    exit_s = MonotonicSeconds() - t0;
  });
  int answered = 0, missed = 0;
  while (MonotonicSeconds() - t0 < 1.5) {  // one exchange per 20 ms tick
    const double tick = MonotonicSeconds();
    (TimeToAnswer(s, 0.016) < 1e8 ? answered : missed)++;
    const double left = tick + 0.02 - MonotonicSeconds();
    if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
  }
  killer.join();
  // The session left on the notice, so the drain ended long before its 5 s bound.
  EXPECT_LT(exit_s, 4.0) << "drained server exited after " << exit_s << " s";
  EXPECT_EQ(s.server_index(), 1);
  EXPECT_LT(TimeToAnswer(s, 1.0), 1.0);
  std::printf("SIGTERM drain: process exited %.3f s after the signal; in the 1.5 s after it %d "
              "ticks answered, %d unanswered\n", exit_s, answered, missed);
  s.Stop();
}

}  // namespace
}  // namespace morphd::clients
