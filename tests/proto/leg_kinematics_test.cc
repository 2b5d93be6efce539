#include "proto/leg_kinematics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <cmath>
#include <random>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd::kin {
namespace {

using LegKinematicsTest = testing::LogCheckedTest;

proto::RobotDescription Go1Like() {
  proto::RobotDescription d;
  ParseTextProto(R"pb(
    name: "go1"
    profile { body_length: 0.40 body_width: 0.13 abduction_length: 0.08 thigh_length: 0.213
              shank_length: 0.213 base_mass: 4.8 abduction_mass: 0.51 thigh_mass: 0.89
              shank_mass: 0.16 }
    hip_offset { x: 0.1881 y: 0.04675 z: 0 }
    foot_radius: 0.02
    abduction { lower: -0.803 upper: 0.803 effort: 23.7 velocity: 30.1 default_angle: 0.1 kp: 80 kd: 2 }
    hip { lower: -1.047 upper: 4.189 effort: 23.7 velocity: 30.1 default_angle: 0.8 kp: 80 kd: 2 }
    rear_hip_default_angle: 1.0
    knee { lower: -2.697 upper: -0.916 effort: 35.55 velocity: 20.06 default_angle: -1.5 kp: 80 kd: 2 }
  )pb", "go1", &d);
  return d;
}

TEST_F(LegKinematicsTest, GeometryMirrorsTheHipsAndSides) {
  const auto legs = LegGeometries(Go1Like());
  EXPECT_NEAR(legs[0].hip.x(), 0.1881, 1e-12);   // FL
  EXPECT_NEAR(legs[1].hip.y(), -0.04675, 1e-12); // FR
  EXPECT_NEAR(legs[2].hip.x(), -0.1881, 1e-12);  // RL
  EXPECT_EQ(legs[0].side, 1.0);
  EXPECT_EQ(legs[3].side, -1.0);
  EXPECT_NEAR(legs[2].thigh, 0.213, 1e-12);
}

TEST_F(LegKinematicsTest, ZeroAnglesHangTheFootStraightDown) {
  const auto legs = LegGeometries(Go1Like());
  const Eigen::Vector3d p = LegForward(legs[1], Eigen::Vector3d::Zero());
  EXPECT_NEAR(p.x(), 0.1881, 1e-12);
  EXPECT_NEAR(p.y(), -0.04675 - 0.08, 1e-12);
  EXPECT_NEAR(p.z(), -0.426, 1e-12);
}

TEST_F(LegKinematicsTest, SignsFollowTheJointConvention) {
  const auto legs = LegGeometries(Go1Like());
  const Eigen::Vector3d q0(0.0, 0.8, -1.5);
  const Eigen::Vector3d p0 = LegForward(legs[0], q0);
  // Positive hip flexion swings the foot backward.
  EXPECT_LT(LegForward(legs[0], q0 + Eigen::Vector3d(0, 0.1, 0)).x(), p0.x());
  // Positive abduction moves the foot toward +y, on both sides.
  EXPECT_GT(LegForward(legs[0], q0 + Eigen::Vector3d(0.1, 0, 0)).y(), p0.y());
  EXPECT_GT(LegForward(legs[1], q0 + Eigen::Vector3d(0.1, 0, 0)).y(), LegForward(legs[1], q0).y());
  // Bending the knee further (more negative) shortens the leg.
  EXPECT_GT(LegForward(legs[0], q0 + Eigen::Vector3d(0, 0, -0.2)).z(), p0.z());
  // The Go1 default posture stands about 0.31 m (foot centres) below the hips.
  EXPECT_NEAR(p0.z(), -0.311, 0.003);
}

TEST_F(LegKinematicsTest, InverseRoundTripsRandomPosturesOfEveryLeg) {
  const auto legs = LegGeometries(Go1Like());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> abd(-0.6, 0.6), hip(-0.8, 2.0), knee(-2.6, -0.3);
  for (int leg = 0; leg < kNumLegs; ++leg)
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector3d q(abd(rng), hip(rng), knee(rng));
      // The IK's branch: the foot below the thigh joint in the leg plane (every gait posture).
      if (0.213 * std::cos(q[1]) + 0.213 * std::cos(q[1] + q[2]) < 0.02) continue;
      const Eigen::Vector3d p = LegForward(legs[leg], q);
      const IkResult ik = LegInverse(legs[leg], p);
      ASSERT_TRUE(ik.reachable) << q.transpose();
      EXPECT_LT((ik.q - q).norm(), 1e-9) << "leg " << leg << " q " << q.transpose();
      EXPECT_LT((LegForward(legs[leg], ik.q) - p).norm(), 1e-9);
    }
}

TEST_F(LegKinematicsTest, JacobianMatchesFiniteDifferences) {
  const auto legs = LegGeometries(Go1Like());
  const Eigen::Vector3d q(0.2, 0.7, -1.4);
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Eigen::Matrix3d J = LegJacobian(legs[leg], q);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq[k] = 1e-6;
      const Eigen::Vector3d fd =
          (LegForward(legs[leg], q + dq) - LegForward(legs[leg], q - dq)) / 2e-6;
      EXPECT_LT((J.col(k) - fd).norm(), 1e-7) << "leg " << leg << " joint " << k;
    }
  }
}

TEST_F(LegKinematicsTest, UnreachableTargetsAreClampedToFiniteAngles) {
  const auto legs = LegGeometries(Go1Like());
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.19, 0.13, -2.0), Eigen::Vector3d(0.19, 0.05, 0.0),
                                   legs[0].hip}) {
    const IkResult ik = LegInverse(legs[0], p);
    EXPECT_FALSE(ik.reachable);
    EXPECT_TRUE(ik.q.allFinite());
  }
  // A far target straight below ends up at (almost) full extension, pointing at it.
  const IkResult ik = LegInverse(legs[0], Eigen::Vector3d(0.1881, 0.04675 + 0.08, -1.0));
  const Eigen::Vector3d p = LegForward(legs[0], ik.q);
  EXPECT_NEAR(p.z(), -0.99 * 0.426, 1e-6);
  EXPECT_NEAR(p.x(), 0.1881, 1e-6);
}

TEST_F(LegKinematicsTest, WeightCountsTheTrunkTheLinksAndTheFeet) {
  proto::RobotDescription d = Go1Like();
  EXPECT_NEAR(RobotWeightNewtons(d), 9.81 * (4.8 + 4 * (0.51 + 0.89 + 0.16)), 1e-9);
  d.set_foot_mass(0.06);
  EXPECT_NEAR(RobotWeightNewtons(d), 9.81 * (4.8 + 4 * (0.51 + 0.89 + 0.16 + 0.06)), 1e-9);
  const ContactRule rule;
  EXPECT_NEAR(TrunkVelocityEstimator(d).load_threshold_n(), rule.foot_fraction * RobotWeightNewtons(d),
              1e-12);
  EXPECT_NEAR(TrunkVelocityEstimator(d).stance_threshold_n(),
              rule.stance_fraction * RobotWeightNewtons(d), 1e-12);
}

// Feet at rest on the ground under a trunk moving at v and turning at w: each loaded foot's
// joint velocities are those that keep it still, J dq = -(v + w x p). The estimate is v exactly,
// from the loaded feet only; in flight it holds; Reset forgets it.
TEST_F(LegKinematicsTest, EstimatorRecoversTheTrunkVelocityFromTheLoadedFeet) {
  const proto::RobotDescription d = Go1Like();
  const auto legs = LegGeometries(d);
  TrunkVelocityEstimator est(d);
  const Eigen::Vector3d v(0.4, -0.1, 0.05), w(0.2, -0.3, 0.5);
  const Eigen::Vector3d ql(0.05, 0.8, -1.5);
  JointArray q{}, dq{};
  std::array<double, kNumLegs> load{};
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Eigen::Vector3d p = LegForward(legs[leg], ql);
    const Eigen::Vector3d dql = LegJacobian(legs[leg], ql).inverse() * (-(v + w.cross(p)));
    const bool loaded = leg == 0 || leg == 3;  // a trot's diagonal stance: FL, RR
    for (int k = 0; k < 3; ++k) {
      q[3 * leg + k] = ql[k];
      dq[3 * leg + k] = loaded ? dql[k] : 7.0 * (k + 1);  // swing legs: anything
    }
    // A trot's stance pair carries the weight; a foot just short of the threshold is not read.
    load[leg] = loaded ? 0.5 * RobotWeightNewtons(d) : 0.9 * est.load_threshold_n();
  }
  EXPECT_LT((est.Update(q, dq, w, load) - v).norm(), 1e-9);
  EXPECT_EQ(est.feet(), 2);
  // Flight (no foot above the threshold, a NaN reading counts as none): the estimate holds.
  std::array<double, kNumLegs> flight{};
  flight[0] = std::nan("");
  flight[1] = est.load_threshold_n();  // at the threshold is not above it
  dq.fill(3.0);
  EXPECT_LT((est.Update(q, dq, w, flight) - v).norm(), 1e-9);
  EXPECT_EQ(est.feet(), 0);
  est.Reset();
  EXPECT_EQ(est.velocity().norm(), 0.0);
}

// Standing, the weight is shared by three or four feet and none carries the foot threshold
// (40 % of the weight): the stance rule reads every foot over 15 %, when at least three are.
// Two lightly loaded feet (a touchdown, no foot carrying the robot) are not read: the estimate holds.
TEST_F(LegKinematicsTest, EstimatorReadsAStandOnThreeOrFourFeet) {
  const proto::RobotDescription d = Go1Like();
  const auto legs = LegGeometries(d);
  const double weight = RobotWeightNewtons(d);
  const Eigen::Vector3d v(0.1, 0.05, 0.0), w(0.0, 0.0, 0.2);
  const Eigen::Vector3d ql(0.0, 0.7, -1.4);
  JointArray q{}, dq{};
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Eigen::Vector3d p = LegForward(legs[leg], ql);
    const Eigen::Vector3d dql = LegJacobian(legs[leg], ql).inverse() * (-(v + w.cross(p)));
    for (int k = 0; k < 3; ++k) q[3 * leg + k] = ql[k], dq[3 * leg + k] = dql[k];
  }
  TrunkVelocityEstimator est(d);
  std::array<double, kNumLegs> stand;
  stand.fill(0.25 * weight);
  EXPECT_LT((est.Update(q, dq, w, stand) - v).norm(), 1e-9);
  EXPECT_EQ(est.feet(), 4);
  const std::array<double, kNumLegs> three{0.3 * weight, 0.4 * weight, 0.0, 0.3 * weight};
  est.Reset();
  EXPECT_LT((est.Update(q, dq, w, three) - v).norm(), 1e-9);
  EXPECT_EQ(est.feet(), 3);
  const std::array<double, kNumLegs> two{0.3 * weight, 0.0, 0.0, 0.3 * weight};
  est.Reset();
  EXPECT_EQ(est.Update(q, dq, w, two).norm(), 0.0);
  EXPECT_EQ(est.feet(), 0);
  // One foot over the foot threshold is read alone, whatever the others carry.
  const std::array<double, kNumLegs> one{0.5 * weight, 0.2 * weight, 0.2 * weight, 0.1 * weight};
  est.Update(q, dq, w, one);
  EXPECT_EQ(est.feet(), 1);
}

}  // namespace
}  // namespace morphd::kin
