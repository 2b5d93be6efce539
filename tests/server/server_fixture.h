// The fixture of the server's end-to-end tests (server_test.cc, server_batching_test.cc,
// server_hardening_test.cc, server_tls_test.cc): a Server on 127.0.0.1 with a small random policy, test clients, the
// direct sampler call an action must equal, one GET on the metrics port.
#pragma once

#include "server/server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <thread>

#include "proto/robot.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "proto/wire.h"
#include "server/session.h"
#include "tests/server/test_client.h"
#include "tests/server/test_pki.h"
#include "tests/support/log_checked_test.h"

namespace morphd::server::test {

using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

inline constexpr char kCred[] = "test-credential";

inline proto::ServeConfig TestConfig() {
  proto::ServeConfig c;
  c.set_bind_address("127.0.0.1");
  c.set_tcp_port(0);
  c.set_udp_port(0);
  c.set_metrics_port(0);
  c.set_credential(kCred);
  c.mutable_scheduler()->set_max_batch(16);
  c.mutable_scheduler()->set_deadline_ms(2000);  // no degradation unless a test asks
  c.mutable_log()->set_level("info");
  return c;
}

inline std::shared_ptr<const models::Policy> RandomPolicy(uint64_t seed) {
  proto::ModelArchitecture arch;  // the paper's sizes
  return models::Policy::CreateRandom(arch, seed);
}

inline obs::PolicyInput InputOf(const proto::Observation& o, const proto::RobotProfile& p) {
  obs::PolicyInput in;
  std::copy(o.history().begin(), o.history().end(), in.history.begin());
  std::copy(o.command().begin(), o.command().end(), in.command.begin());
  std::copy(o.gait().begin(), o.gait().end(), in.gait.begin());
  in.profile = ProfileVector(p);
  return in;
}

// The action the server must send for (session, observation): a direct sampler call.
inline std::array<float, 12> DirectAction(const models::Policy& policy, const models::SampleOptions& base,
                                   uint64_t session, const proto::Observation& o,
                                   const proto::RobotProfile& p) {
  models::Workspace ws(policy, 1);
  models::SampleOptions opt = base;
  opt.seed = wire::RequestSeed(session, o.sequence());
  std::array<float, 12> out{};
  EXPECT_TRUE(models::Sample(policy, ws, InputOf(o, p), opt, out));
  return out;
}

class ServerTest : public testing::LogCheckedTest {
 protected:
  void StartServer(const proto::ServeConfig& c, uint64_t model_seed = 7) {
    policy_ = RandomPolicy(model_seed);
    server_ = std::make_unique<Server>(c, policy_);
    server_->Start();
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
    server_.reset();
    LogCheckedTest::TearDown();
  }
  std::unique_ptr<TestClient> Connect(const proto::RobotProfile& p) {
    auto c = std::make_unique<TestClient>(server_->tcp_port());
    auto r = c->Handshake(MakeHello(p, kCred));
    EXPECT_TRUE(r.has_session()) << r.DebugString();
    return c;
  }
  proto::RefusalCode RefusalFor(const proto::Hello& h, std::string* message = nullptr) {
    TestClient c(server_->tcp_port());
    auto r = c.Handshake(h);
    EXPECT_TRUE(r.has_refusal()) << r.DebugString();
    if (message) *message = r.refusal().message();
    EXPECT_TRUE(c.WaitClosed());
    return r.refusal().code();
  }
  uint64_t Drops(DropReason r) { return server_->metrics().drops(r); }
  // One GET on the metrics port: the whole response (status line, head, body).
  std::string HttpGet(const std::string& path) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(server_->metrics_port());
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const std::string req = "GET " + path + " HTTP/1.1\r\nHost: x\r\n\r\n";
    ::send(fd, req.data(), req.size(), 0);
    std::string resp;
    char buf[4096];
    ssize_t n;
    while ((n = ::recv(fd, buf, sizeof buf, 0)) > 0) resp.append(buf, n);
    ::close(fd);
    return resp;
  }

  std::shared_ptr<const models::Policy> policy_;
  std::unique_ptr<Server> server_;
};

}  // namespace morphd::server::test
