// The data plane's parts one by one (server/data_plane.h), no sockets: a datagram becomes a
// scheduler Request, a counted drop or an answer naming what was wrong, check by check in the
// documented order; and the answers the data plane sends without the scheduler.
#include "server/data_plane.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "proto/robot.h"
#include "proto/wire.h"
#include "tests/server/test_client.h"
#include "tests/support/log_checked_test.h"

namespace morphd::server {
namespace {

using testing::Go1Profile;
using testing::RandomObservation;

class DataPlaneTest : public morphd::testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    session_ = std::make_shared<Session>();
    session_->id = 0x1234567890abcdefull;
    session_->key = wire::RandomKey();
    session_->profile = Go1Profile();
    session_->profile_vector = ProfileVector(session_->profile);
    session_->deadline_ms = 8;
    ASSERT_TRUE(sessions_.Add(session_, 16));
  }
  static std::span<const uint8_t> Bytes(const std::string& s) {
    return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
  }
  // `o` sealed as an observation of `session_` (or of `id` with `key`).
  std::string Seal(const proto::Observation& o) const { return Seal(o, session_->id, session_->key); }
  static std::string Seal(const proto::Observation& o, uint64_t id, const wire::SessionKey& key) {
    std::string out;
    wire::SealDatagram(wire::DatagramKind::kObservation, id, key, o.SerializeAsString(), &out);
    return out;
  }
  Intake Take(const std::string& datagram) {
    req_ = Request{};
    return TakeDatagram(Bytes(datagram), sessions_, now_, &scratch_, &req_);
  }
  Intake Take(const proto::Observation& o) { return Take(Seal(o)); }

  SessionTable sessions_;
  std::shared_ptr<Session> session_;
  Clock::time_point now_ = Clock::time_point(std::chrono::seconds(1000));  // a fixed clock
  proto::Observation scratch_;
  Request req_;
};

TEST_F(DataPlaneTest, AValidObservationBecomesARequestWithTheSessionsProfileAndDeadline) {
  const proto::Observation o = RandomObservation(5, 1);
  const Intake in = Take(o);
  ASSERT_EQ(in.kind, Intake::Kind::kRequest) << in.detail;
  EXPECT_EQ(req_.session, session_);
  EXPECT_EQ(req_.sequence, 5u);
  EXPECT_EQ(req_.client_send_time_us, o.client_send_time_us());
  for (int i = 0; i < obs::kHistoryDim; ++i) EXPECT_EQ(req_.input.history[i], o.history(i)) << i;
  for (int i = 0; i < obs::kCommandDim; ++i) EXPECT_EQ(req_.input.command[i], o.command(i)) << i;
  for (int i = 0; i < obs::kGaitDim; ++i) EXPECT_EQ(req_.input.gait[i], o.gait(i)) << i;
  EXPECT_EQ(req_.input.profile, session_->profile_vector);
  EXPECT_EQ(req_.received, now_);
  EXPECT_EQ(req_.deadline, now_ + std::chrono::milliseconds(8));
  EXPECT_EQ(session_->observations.load(), 1u);
  EXPECT_EQ(session_->dropped.load() + session_->invalid.load(), 0u);
}

TEST_F(DataPlaneTest, EnvelopeFaultsAreDroppedByReasonBeforeAnySessionIsTouched) {
  const std::string good = Seal(RandomObservation(1, 1));
  EXPECT_EQ(Take(good.substr(0, wire::kHeaderSize + wire::kTagSize - 1)).drop, DropReason::kTooShort);
  std::string bad = good;
  bad[0] ^= 0x5a;
  EXPECT_EQ(Take(bad).drop, DropReason::kBadMagic);
  bad = good;
  bad[2] = static_cast<char>(bad[2] + 1);
  EXPECT_EQ(Take(bad).drop, DropReason::kBadVersion);
  std::string action;  // an answer's envelope sent to the server
  wire::SealDatagram(wire::DatagramKind::kAction, session_->id, session_->key, "x", &action);
  EXPECT_EQ(Take(action).drop, DropReason::kBadKind);
  EXPECT_EQ(Take(Seal(RandomObservation(1, 1), session_->id + 1, session_->key)).drop,
            DropReason::kUnknownSession);
  for (const std::string& d : {bad, action}) EXPECT_EQ(Take(d).kind, Intake::Kind::kDrop);
  // None of these reached the session: nothing counted against it, nothing accepted.
  EXPECT_EQ(session_->dropped.load() + session_->observations.load(), 0u);
  EXPECT_EQ(Take(good).kind, Intake::Kind::kRequest);  // sequence 1 was never taken
}

TEST_F(DataPlaneTest, AWrongKeyOrAnUnparsablePayloadIsDroppedAndCountedAgainstTheSession) {
  EXPECT_EQ(Take(Seal(RandomObservation(1, 1), session_->id, wire::RandomKey())).drop,
            DropReason::kBadMac);
  std::string junk;
  wire::SealDatagram(wire::DatagramKind::kObservation, session_->id, session_->key,
                     std::string("\xff\xff\xff\xff", 4), &junk);
  const Intake in = Take(junk);
  EXPECT_EQ(in.kind, Intake::Kind::kDrop);
  EXPECT_EQ(in.drop, DropReason::kMalformed);
  EXPECT_EQ(session_->dropped.load(), 2u);
  EXPECT_EQ(session_->observations.load(), 0u);
}

TEST_F(DataPlaneTest, SequencesAreTakenOnceAndOnlyForward) {
  EXPECT_EQ(Take(RandomObservation(10, 1)).kind, Intake::Kind::kRequest);
  EXPECT_EQ(Take(RandomObservation(10, 1)).drop, DropReason::kReplay);   // the same again
  EXPECT_EQ(Take(RandomObservation(7, 1)).drop, DropReason::kStale);     // older, never seen
  EXPECT_EQ(Take(RandomObservation(11, 1)).kind, Intake::Kind::kRequest);
  EXPECT_EQ(session_->dropped.load(), 2u);
  // Sequence 0 (or none) is authenticated but wrong: answered, with the session to answer on.
  const Intake zero = Take(RandomObservation(0, 1));
  EXPECT_EQ(zero.kind, Intake::Kind::kInvalid);
  EXPECT_EQ(zero.detail, "sequence is missing or zero");
  EXPECT_EQ(req_.session, session_);
  EXPECT_EQ(session_->invalid.load(), 1u);
  EXPECT_EQ(session_->observations.load(), 2u);
}

TEST_F(DataPlaneTest, ContentFaultsAreAnsweredNamingTheField) {
  proto::Observation o = RandomObservation(1, 1);
  o.mutable_history()->RemoveLast();
  Intake in = Take(o);
  EXPECT_EQ(in.kind, Intake::Kind::kInvalid);
  EXPECT_EQ(in.detail, "history has " + std::to_string(obs::kHistoryDim - 1) +
                           " values, expected " + std::to_string(obs::kHistoryDim));
  EXPECT_EQ(req_.sequence, 1u);  // the answer names the observation it refuses
  o = RandomObservation(2, 1);
  o.set_command(1, std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(Take(o).detail, "command[1] is not finite");
  o = RandomObservation(3, 1);
  o.set_gait(2, std::numeric_limits<float>::infinity());
  EXPECT_EQ(Take(o).detail, "gait[2] is not finite");
  o = RandomObservation(4, 1);
  o.add_gait(0.f);
  EXPECT_EQ(Take(o).detail, "gait has 4 values, expected 3");
  EXPECT_EQ(session_->invalid.load(), 4u);
}

TEST_F(DataPlaneTest, ErrorAnswersEchoTheObservationAndCarryNoTargets) {
  ASSERT_EQ(Take(RandomObservation(9, 1)).kind, Intake::Kind::kRequest);
  for (const auto status : {proto::ACTION_INVALID_OBSERVATION, proto::ACTION_SHED,
                            proto::ACTION_SHUTTING_DOWN}) {
    const proto::Action a = ErrorAnswer(req_, status, "why");
    EXPECT_EQ(a.sequence(), 9u);
    EXPECT_EQ(a.status(), status);
    EXPECT_EQ(a.client_send_time_us(), req_.client_send_time_us);
    EXPECT_EQ(a.detail(), "why");
    EXPECT_EQ(a.joint_targets_size(), 0);
  }
  EXPECT_FALSE(ErrorAnswer(req_, proto::ACTION_SHUTTING_DOWN, "").has_detail());
}

}  // namespace
}  // namespace morphd::server
