// End to end on 127.0.0.1 with real sockets: sessions, every bad-input class, metrics,
// graceful shutdown, probes, drain and config errors. Uses small random policies
// (Policy::CreateRandom) so the suite is fast. What the scheduler does (batching, shards,
// deadlines, shedding, reload): server_batching_test.cc; hostile peers:
// server_hardening_test.cc; TLS: server_tls_test.cc.
#include "tests/server/server_fixture.h"

#include <cmath>

namespace morphd::server {
namespace {

using namespace test;  // NOLINT: the fixture's helpers
using testing::MakeHello;
using testing::RandomObservation;
using testing::TestClient;

TEST(ReplayWindowTest, AcceptsOnceAndNamesReplayAndStale) {
  ReplayWindow w;
  EXPECT_EQ(w.Check(0), SequenceCheck::kMissing);
  EXPECT_EQ(w.Check(5), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(5), SequenceCheck::kReplay);
  EXPECT_EQ(w.Check(4), SequenceCheck::kStale);
  EXPECT_EQ(w.Check(7), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(5), SequenceCheck::kReplay);
  EXPECT_EQ(w.Check(6), SequenceCheck::kStale);
  EXPECT_EQ(w.Check(1000), SequenceCheck::kAccept);
  EXPECT_EQ(w.Check(7), SequenceCheck::kStale);  // out of the 64 window: cannot tell, refused
}

TEST_F(ServerTest, SessionInfoAnnouncesTheModelAndLayout) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  EXPECT_NE(c->session_id(), 0u);
  EXPECT_EQ(c->info().model_identity(), policy_->identity());
  EXPECT_EQ(c->info().layout_version(), static_cast<uint32_t>(obs::kLayoutVersion));
  EXPECT_EQ(c->info().udp_port(), server_->udp_port());
  EXPECT_EQ(c->info().diffusion_steps(), 60u);
  EXPECT_EQ(c->info().sampler(), "ddpm");
  EXPECT_DOUBLE_EQ(c->info().deadline_ms(), 2000);
  EXPECT_EQ(server_->sessions(), 1u);
  // Heartbeat and health
  proto::ControlMessage hb;
  hb.mutable_heartbeat()->set_client_time_us(99);
  c->SendFrame(hb);
  auto ack = c->ReadFrame();
  ASSERT_TRUE(ack && ack->has_heartbeat_ack());
  EXPECT_EQ(ack->heartbeat_ack().client_time_us(), 99u);
  proto::ControlMessage hr;
  hr.mutable_health_request();
  c->SendFrame(hr);
  auto health = c->ReadFrame();
  ASSERT_TRUE(health && health->has_health());
  EXPECT_EQ(health->health().state(), proto::SERVER_SERVING);
  EXPECT_EQ(health->health().sessions(), 1u);
  // Goodbye ends the session
  proto::ControlMessage bye;
  bye.mutable_goodbye()->set_reason("done");
  c->SendFrame(bye);
  EXPECT_TRUE(c->WaitClosed());
  for (int i = 0; i < 100 && server_->sessions() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, BadDatagramsAreDroppedAndCountedByReason) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  const std::string good = c->Seal(RandomObservation(1, 1));
  auto expect_drop = [&](const std::string& bytes, DropReason r) {
    const uint64_t before = Drops(r);
    c->SendDatagram(bytes);
    for (int i = 0; i < 200 && Drops(r) == before; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    EXPECT_EQ(Drops(r), before + 1) << DropReasonName(r);
  };
  expect_drop(good.substr(0, 20), DropReason::kTooShort);
  expect_drop(std::string(5000, 'M'), DropReason::kTooLong);
  std::string bad = good;
  bad[0] = 'X';
  expect_drop(bad, DropReason::kBadMagic);
  bad = good;
  bad[2] = 2;
  expect_drop(bad, DropReason::kBadVersion);
  bad = good;
  bad[3] = 2;  // an Action sent to the server
  expect_drop(bad, DropReason::kBadKind);
  bad = good;
  bad[4] ^= 0x55;
  expect_drop(bad, DropReason::kUnknownSession);
  bad = good;
  bad[wire::kHeaderSize + 3] ^= 1;
  expect_drop(bad, DropReason::kBadMac);
  {  // a MAC-valid payload that is not an Observation
    std::string d;
    wire::SealDatagram(wire::DatagramKind::kObservation, c->session_id(), c->key(),
                       std::string("\xff\xff\xff\xff\xff", 5), &d);
    expect_drop(d, DropReason::kMalformed);
  }
  // A forged datagram under another key
  {
    std::string d;
    wire::SealDatagram(wire::DatagramKind::kObservation, c->session_id(), wire::RandomKey(),
                       RandomObservation(2, 1).SerializeAsString(), &d);
    expect_drop(d, DropReason::kBadMac);
  }
  // None of these got an answer; the good one does, its replay and an older one do not
  c->SendDatagram(good);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  expect_drop(good, DropReason::kReplay);
  c->SendObservation(RandomObservation(5, 5));
  ASSERT_TRUE(c->ReadAction());
  expect_drop(c->Seal(RandomObservation(3, 3)), DropReason::kStale);
  EXPECT_FALSE(c->ReadAction(100)) << "dropped datagrams are never answered";
  // The counters reach the Prometheus text
  EXPECT_NE(server_->metrics().Render().find("morphd_dropped_packets_total{reason=\"bad_mac\"} 2"),
            std::string::npos);
}

TEST_F(ServerTest, AuthenticatedBadContentGetsInvalidObservation) {
  StartServer(TestConfig());
  auto c = Connect(testing::Stoch4Profile());
  uint64_t seq = 1;
  auto expect_invalid = [&](proto::Observation o, const std::string& detail) {
    o.set_sequence(seq++);
    c->SendObservation(o);
    auto a = c->ReadAction();
    ASSERT_TRUE(a) << detail;
    EXPECT_EQ(a->status(), proto::ACTION_INVALID_OBSERVATION) << detail;
    EXPECT_NE(a->detail().find(detail), std::string::npos) << a->detail();
    EXPECT_EQ(a->joint_targets_size(), 0);
  };
  auto o = RandomObservation(0, 1);
  o.mutable_history()->RemoveLast();
  expect_invalid(o, "history has " + std::to_string(obs::kHistoryDim - 1) + " values, expected " +
                        std::to_string(obs::kHistoryDim));
  o = RandomObservation(0, 1);
  o.add_history(0.f);
  expect_invalid(o, "history has " + std::to_string(obs::kHistoryDim + 1) + " values");
  o = RandomObservation(0, 1);
  o.clear_command();
  expect_invalid(o, "command has 0 values");
  o = RandomObservation(0, 1);
  o.add_gait(1.f);
  expect_invalid(o, "gait has 4 values");
  o = RandomObservation(0, 1);
  o.set_history(17, std::nanf(""));
  expect_invalid(o, "history[17] is not finite");
  o = RandomObservation(0, 1);
  o.set_command(1, INFINITY);
  expect_invalid(o, "command[1] is not finite");
  o = RandomObservation(0, 1);
  o.set_gait(0, -INFINITY);
  expect_invalid(o, "gait[0] is not finite");
  // A missing sequence number
  o = RandomObservation(0, 1);
  o.clear_sequence();
  c->SendObservation(o);
  auto a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_INVALID_OBSERVATION);
  EXPECT_NE(a->detail().find("sequence"), std::string::npos);
  // Still serving
  c->SendObservation(RandomObservation(seq, 9));
  a = c->ReadAction();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->status(), proto::ACTION_OK);
  EXPECT_EQ(server_->metrics().replies(proto::ACTION_INVALID_OBSERVATION), 8u);
}

TEST_F(ServerTest, BadHellosGetTypedRefusals) {
  auto cfg = TestConfig();
  cfg.set_max_sessions(1);
  StartServer(cfg);
  auto h = MakeHello(testing::Go1Profile(), kCred);
  h.set_protocol_version(2);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_UNSUPPORTED_VERSION);
  h = MakeHello(testing::Go1Profile(), "wrong");
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_BAD_CREDENTIAL);
  h = MakeHello(testing::Go1Profile(), "");
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_BAD_CREDENTIAL);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.set_layout_version(obs::kLayoutVersion + 1);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_LAYOUT_MISMATCH);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.clear_profile();
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_INVALID_PROFILE);
  std::string msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->set_base_mass(-1);
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  EXPECT_NE(msg.find("profile.base_mass"), std::string::npos) << msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->set_thigh_length(std::nan(""));
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  EXPECT_NE(msg.find("profile.thigh_length"), std::string::npos) << msg;
  h = MakeHello(testing::Go1Profile(), kCred);
  h.mutable_profile()->clear_shank_mass();
  EXPECT_EQ(RefusalFor(h, &msg), proto::REFUSAL_INVALID_PROFILE);
  h = MakeHello(testing::Go1Profile(), kCred);
  h.set_requested_deadline_ms(-3);
  EXPECT_EQ(RefusalFor(h), proto::REFUSAL_MALFORMED);
  // Full: one session is allowed
  auto first = Connect(testing::Go1Profile());
  EXPECT_EQ(RefusalFor(MakeHello(testing::Go1Profile(), kCred)), proto::REFUSAL_SERVER_FULL);
  EXPECT_GE(server_->metrics().refusals.load(), 10u);
}

TEST_F(ServerTest, MalformedControlStreamsAreRefusedAndClosed) {
  StartServer(TestConfig());
  auto refusal_after = [&](const std::string& bytes) {
    TestClient c(server_->tcp_port());
    c.SendBytes(bytes);
    auto r = c.ReadFrame();
    EXPECT_TRUE(c.WaitClosed());
    return r && r->has_refusal() ? r->refusal().code() : proto::REFUSAL_UNSPECIFIED;
  };
  // Garbage frame
  EXPECT_EQ(refusal_after(std::string("\x00\x00\x00\x03\xff\xff\xff", 7)), proto::REFUSAL_MALFORMED);
  // Oversized length prefix
  EXPECT_EQ(refusal_after(std::string("\x7f\x00\x00\x00", 4)), proto::REFUSAL_MALFORMED);
  // First frame not a Hello
  {
    proto::ControlMessage m;
    m.mutable_heartbeat();
    std::string s;
    wire::AppendFrame(m, &s);
    EXPECT_EQ(refusal_after(s), proto::REFUSAL_MALFORMED);
  }
  // A second Hello in a session ends it
  auto c = Connect(testing::Go1Profile());
  proto::ControlMessage again;
  *again.mutable_hello() = MakeHello(testing::Go1Profile(), kCred);
  c->SendFrame(again);
  auto r = c->ReadFrame();
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_MALFORMED);
  EXPECT_TRUE(c->WaitClosed());
  // The session is gone: its datagrams are unknown now
  for (int i = 0; i < 100 && server_->sessions() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(server_->sessions(), 0u);
  const uint64_t before = Drops(DropReason::kUnknownSession);
  c->SendObservation(RandomObservation(1, 1));
  for (int i = 0; i < 200 && Drops(DropReason::kUnknownSession) == before; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_EQ(Drops(DropReason::kUnknownSession), before + 1);
}

TEST_F(ServerTest, HalfOpenPeersAreReapedByTimeouts) {
  auto cfg = TestConfig();
  cfg.set_hello_timeout_ms(100);
  cfg.set_session_timeout_ms(200);
  StartServer(cfg);
  // Connects and says nothing
  TestClient silent(server_->tcp_port());
  auto r = silent.ReadFrame(2000);
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_TIMEOUT);
  EXPECT_TRUE(silent.WaitClosed());
  // Sends half a frame
  TestClient half(server_->tcp_port());
  half.SendBytes(std::string("\x00\x00\x01\x00\x0a", 5));
  r = half.ReadFrame(2000);
  ASSERT_TRUE(r && r->has_refusal());
  EXPECT_EQ(r->refusal().code(), proto::REFUSAL_TIMEOUT);
  // Opens a session, then goes silent: goodbye after the session timeout, session removed
  auto c = Connect(testing::Go1Profile());
  EXPECT_EQ(server_->sessions(), 1u);
  r = c->ReadFrame(2000);
  ASSERT_TRUE(r && r->has_goodbye());
  EXPECT_NE(r->goodbye().reason().find("timeout"), std::string::npos);
  EXPECT_TRUE(c->WaitClosed());
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, MetricsEndpointServesPrometheusText) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  auto get = [&](const std::string& path) { return HttpGet(path); };
  const std::string m = get("/metrics");
  EXPECT_EQ(m.rfind("HTTP/1.0 200 OK", 0), 0u);
  for (const char* name :
       {"morphd_requests_total 1", "morphd_replies_total{status=\"ACTION_OK\"} 1", "morphd_sessions 1",
        "morphd_batch_rows_bucket{le=\"1\"} ", "morphd_queue_seconds_count 1",
        "morphd_compute_seconds_bucket", "morphd_deadline_misses_total 0", "morphd_degraded_total 0",
        "morphd_shed_total 0", "morphd_dropped_packets_total{reason=\"replay\"} 0"})
    EXPECT_NE(m.find(name), std::string::npos) << name;
  EXPECT_EQ(get("/other").rfind("HTTP/1.0 404", 0), 0u);
}

TEST_F(ServerTest, GracefulShutdownTellsRobotsAndAnswersInFlight) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  std::thread stopper([&] { server_->Shutdown(); });
  auto n = c->ReadFrame();
  ASSERT_TRUE(n && n->has_notice());
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  auto bye = c->ReadFrame();
  ASSERT_TRUE(bye && bye->has_goodbye());
  EXPECT_TRUE(c->WaitClosed());
  stopper.join();
  EXPECT_EQ(server_->state(), proto::SERVER_DRAINING);
}

// Joins a thread when the test leaves early (a failed ASSERT), instead of std::terminate.
struct JoinAtExit {
  std::thread& t;
  ~JoinAtExit() {
    if (t.joinable()) t.join();
  }
};

TEST_F(ServerTest, ProbesSayLiveAndReadyAndWhyNot) {
  // Before Start: the scheduler thread does not run, so neither live nor ready, with the reason.
  policy_ = RandomPolicy(7);
  {
    Server idle(TestConfig(), policy_);
    std::string why;
    EXPECT_FALSE(idle.Live(&why));
    EXPECT_EQ(why, "scheduler thread not running");
    EXPECT_FALSE(idle.Ready(&why));
  }
  StartServer(TestConfig());
  const std::string h = HttpGet("/healthz"), r = HttpGet("/readyz");
  EXPECT_EQ(h.rfind("HTTP/1.0 200 OK", 0), 0u) << h;
  EXPECT_EQ(r.rfind("HTTP/1.0 200 OK", 0), 0u) << r;
  EXPECT_NE(r.find("\r\n\r\nok\n"), std::string::npos) << r;
  // Idle for longer than the beat period: still live (the idle scheduler stamps its beat).
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int64_t b1 = server_->scheduler().last_beat_us();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_GT(server_->scheduler().last_beat_us(), b1);
  EXPECT_EQ(HttpGet("/healthz").rfind("HTTP/1.0 200 OK", 0), 0u);
}

TEST_F(ServerTest, DrainRefusesNewSessionsAnswersTheOpenOnesAndEndsWhenTheyLeave) {
  StartServer(TestConfig());
  auto c = Connect(testing::Go1Profile());
  c->SendObservation(RandomObservation(1, 1));
  ASSERT_TRUE(c->ReadAction());
  size_t left = 99;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread drainer([&] { left = server_->Drain(std::chrono::milliseconds(20000)); });
  JoinAtExit join_drainer{drainer};
  // The session is told to move ...
  auto n = c->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice()) << (n ? n->DebugString() : "nothing");
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  // ... not ready any more, still live ...
  const std::string r = HttpGet("/readyz");
  EXPECT_EQ(r.rfind("HTTP/1.0 503", 0), 0u) << r;
  EXPECT_NE(r.find("draining"), std::string::npos) << r;
  EXPECT_EQ(HttpGet("/healthz").rfind("HTTP/1.0 200 OK", 0), 0u);
  // ... a new robot is refused with the retry-elsewhere code and a clear message ...
  std::string message;
  EXPECT_EQ(RefusalFor(MakeHello(testing::Stoch5Profile(), kCred), &message),
            proto::REFUSAL_SHUTTING_DOWN);
  EXPECT_NE(message.find("draining"), std::string::npos) << message;
  // ... and the open session's ticks are still answered in full.
  for (uint64_t seq = 2; seq < 5; ++seq) {
    c->SendObservation(RandomObservation(seq, seq));
    auto a = c->ReadAction();
    ASSERT_TRUE(a);
    EXPECT_EQ(a->status(), proto::ACTION_OK);
    EXPECT_EQ(a->sequence(), seq);
  }
  EXPECT_EQ(server_->state(), proto::SERVER_DRAINING);
  // The robot moves (closes its connection): the drain ends long before its bound.
  c.reset();
  drainer.join();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(left, 0u);
  EXPECT_LT(took, 15.0);
  EXPECT_EQ(server_->sessions(), 0u);
}

TEST_F(ServerTest, DrainIsBoundedWhenSessionsStay) {
  StartServer(TestConfig());
  ExpectLog(spdlog::level::warn, "1 sessions still open after 300 ms");
  auto c = Connect(testing::Go1Profile());
  const auto t0 = std::chrono::steady_clock::now();
  size_t left = 0;
  std::thread drainer([&] { left = server_->Drain(std::chrono::milliseconds(300)); });
  JoinAtExit join_drainer{drainer};
  auto n = c->ReadFrame(3000);
  ASSERT_TRUE(n && n->has_notice());
  EXPECT_EQ(n->notice().kind(), proto::NOTICE_SHUTTING_DOWN);
  // The robot stays: after the bound it gets a goodbye and the connection closes.
  auto bye = c->ReadFrame(5000);
  ASSERT_TRUE(bye && bye->has_goodbye()) << (bye ? bye->DebugString() : "nothing");
  EXPECT_TRUE(c->WaitClosed(5000));
  drainer.join();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(left, 1u);
  EXPECT_GE(took, 0.3);
  EXPECT_LT(took, 10.0);  // 300 ms drain + up to 1.5 s for the goodbyes, with room for load
}

TEST_F(ServerTest, BadConfigIsRefusedWithTheFieldName) {
  auto cfg = TestConfig();
  cfg.mutable_scheduler()->set_steps(10);  // ddpm needs K
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "accepted ddpm with 10 steps";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("scheduler.steps"), std::string::npos);
  }
  cfg = TestConfig();
  cfg.mutable_scheduler()->set_max_batch(0);
  EXPECT_THROW(Server s(cfg, RandomPolicy(1)), ConfigError);
  cfg = TestConfig();
  cfg.mutable_scheduler()->set_sampler("euler");
  EXPECT_THROW(Server s(cfg, RandomPolicy(1)), ConfigError);
  cfg = TestConfig();
  cfg.set_drain_timeout_ms(-1);
  try {
    Server s(cfg, RandomPolicy(1));
    ADD_FAILURE() << "accepted drain_timeout_ms -1";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("drain_timeout_ms"), std::string::npos);
  }
  for (int shards : {-1, 65}) {
    cfg = TestConfig();
    cfg.mutable_scheduler()->set_shards(shards);
    try {
      Server s(cfg, RandomPolicy(1));
      ADD_FAILURE() << "accepted scheduler.shards " << shards;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("scheduler.shards"), std::string::npos) << e.what();
    }
  }
  for (double stride : {0.5, 61.0, std::nan("")}) {
    cfg = TestConfig();
    cfg.mutable_scheduler()->set_late_shortening_stride(stride);
    try {
      Server s(cfg, RandomPolicy(1));
      ADD_FAILURE() << "accepted late_shortening_stride " << stride;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("scheduler.late_shortening_stride"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace morphd::server
