#include "kinematics/forward_kinematics.h"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "tests/kinematics/kinematics_test_support.h"

namespace cranepick::kinematics {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

JointVector Q(double slew_deg, double boom_deg, double jib_deg, double telescope_m,
              double rotator_deg) {
  JointVector q;
  q << slew_deg * kDeg, boom_deg * kDeg, jib_deg * kDeg, telescope_m, rotator_deg * kDeg;
  return q;
}

void ExpectNear(const Eigen::Vector3d& actual, const Eigen::Vector3d& expected, double tol) {
  EXPECT_NEAR(actual.x(), expected.x(), tol);
  EXPECT_NEAR(actual.y(), expected.y(), tol);
  EXPECT_NEAR(actual.z(), expected.z(), tol);
}

class ForwardKinematicsTest : public ::testing::Test {
 protected:
  CraneModel model_ = testing::DefaultCrane();
};

// Column 0.75 m, pivot offset 0.06 m, boom 0.80 m, jib 0.55 m, hang 0.32 m (crane.yaml).
TEST_F(ForwardKinematicsTest, StretchedOutAlongX) {
  const JointVector q = Q(0, 0, 0, 0, 0);
  const GrapplePose pose = ComputeGrapplePose(model_, q);
  ExpectNear(pose.p_WG, {0.06 + 0.80 + 0.55, 0.0, 0.75 - 0.32}, 1e-12);
  EXPECT_NEAR(pose.yaw, 0.0, 1e-12);
  const Eigen::Isometry3d X_WT = BoomTipPose(model_, q);
  ExpectNear(X_WT.translation(), {1.41, 0.0, 0.75}, 1e-12);
  ExpectNear(X_WT.linear().col(0), {1.0, 0.0, 0.0}, 1e-12);
}

TEST_F(ForwardKinematicsTest, BoomUprightJibLevelSlewedLeft) {
  // Boom straight up puts the jib pivot at (0.06, 1.55) in the slew plane; the jib then points
  // level, telescope out 0.2 m: tip at r = 0.06 + 0.75.
  const JointVector q = Q(90, 90, -90, 0.2, -45);
  const GrapplePose pose = ComputeGrapplePose(model_, q);
  ExpectNear(pose.p_WG, {0.0, 0.81, 1.55 - 0.32}, 1e-12);
  EXPECT_NEAR(pose.yaw, 45.0 * kDeg, 1e-12);
  const Eigen::Isometry3d X_WT = BoomTipPose(model_, q);
  ExpectNear(X_WT.linear().col(0), {0.0, 1.0, 0.0}, 1e-12);  // along the jib
}

TEST_F(ForwardKinematicsTest, ReachingDownToTheFloorOnTheRight) {
  // Boom 30° up: jib pivot at r = 0.06 + 0.8 cos 30°, z = 0.75 + 0.4; jib at −60° absolute,
  // 0.95 m long with the telescope fully out.
  const JointVector q = Q(-90, 30, -90, 0.4, 0);
  const double r = 0.06 + 0.8 * std::cos(30 * kDeg) + 0.95 * std::cos(-60 * kDeg);
  const double z = 0.75 + 0.8 * std::sin(30 * kDeg) + 0.95 * std::sin(-60 * kDeg) - 0.32;
  const GrapplePose pose = ComputeGrapplePose(model_, q);
  ExpectNear(pose.p_WG, {0.0, -r, z}, 1e-12);
  EXPECT_NEAR(r, 1.22782, 1e-5);
  EXPECT_NEAR(z, 0.007276, 1e-5);
  EXPECT_NEAR(pose.yaw, -90.0 * kDeg, 1e-12);
}

TEST_F(ForwardKinematicsTest, GrappleFrameIsPlumbWithXAlongTheClosingDirection) {
  const Eigen::Isometry3d X_WG = GrappleFrame(model_, Q(20, 40, -70, 0.1, 25));
  ExpectNear(X_WG.linear().col(2), {0.0, 0.0, 1.0}, 1e-12);
  ExpectNear(X_WG.linear().col(0), {std::cos(45 * kDeg), std::sin(45 * kDeg), 0.0}, 1e-12);
}

TEST_F(ForwardKinematicsTest, JawTipsOnTheirCircles) {
  // Pivots 0.09 m above G, 0.06 m apart, jaws 0.14 m: at 0.30 m opening each tip is 0.12 m out
  // from its pivot, so sqrt(0.14² − 0.12²) below it.
  const JointVector q = Q(90, 0, 0, 0, 0);  // closing direction along W's −x (yaw 90° + 0)
  const Eigen::Vector3d p_WG = ComputeGrapplePose(model_, q).p_WG;
  const JawTips tips = ComputeJawTips(model_, q, 0.30);
  const double tip_z = 0.09 - std::sqrt(0.14 * 0.14 - 0.12 * 0.12);
  ExpectNear(tips.p_W_first, p_WG + Eigen::Vector3d(0.0, 0.15, tip_z), 1e-12);
  ExpectNear(tips.p_W_second, p_WG + Eigen::Vector3d(0.0, -0.15, tip_z), 1e-12);
  // Closing lowers the tips below G, around the log.
  EXPECT_LT(ComputeJawTips(model_, q, 0.05).p_W_first.z(), p_WG.z());
  EXPECT_THROW(ComputeJawTips(model_, q, 0.31), std::invalid_argument);
  EXPECT_THROW(ComputeJawTips(model_, q, std::nan("")), std::invalid_argument);
}

TEST_F(ForwardKinematicsTest, JacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(42);
  for (int n = 0; n < 500; ++n) {
    const JointVector q = model_.RandomConfiguration(rng);
    const TaskJacobian analytic = ComputeTaskJacobian(model_, q);
    for (int j = 0; j < kNumJoints; ++j) {
      const double h = 1e-6;
      JointVector plus = q;
      JointVector minus = q;
      plus[j] += h;
      minus[j] -= h;
      const GrapplePose a = ComputeGrapplePose(model_, plus);
      const GrapplePose b = ComputeGrapplePose(model_, minus);
      const Eigen::Vector3d dp = (a.p_WG - b.p_WG) / (2 * h);
      const double dyaw = WrapAngle(a.yaw - b.yaw) / (2 * h);
      for (int i = 0; i < 3; ++i) {
        ASSERT_NEAR(analytic(i, j), dp[i], 1e-7) << "row " << i << " joint " << JointName(j);
      }
      ASSERT_NEAR(analytic(3, j), dyaw, 1e-7) << "yaw row, joint " << JointName(j);
    }
  }
}

TEST(AngleHelpers, WrapAndSymmetricYawDifference) {
  EXPECT_NEAR(WrapAngle(3 * std::numbers::pi / 2), -std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(-std::numbers::pi), std::numbers::pi, 1e-12);
  // The grapple closes the same way at yaw and yaw + 180°.
  EXPECT_NEAR(GraspYawDifference(190 * kDeg, 10 * kDeg), 0.0, 1e-12);
  EXPECT_NEAR(GraspYawDifference(100 * kDeg, 10 * kDeg), 90 * kDeg, 1e-12);
  EXPECT_NEAR(GraspYawDifference(5 * kDeg, 175 * kDeg), 10 * kDeg, 1e-12);
}

}  // namespace
}  // namespace cranepick::kinematics
