#include "kinematics/ik_solver.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/kinematics/kinematics_test_support.h"

namespace cranepick::kinematics {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

constexpr double kDeg = std::numbers::pi / 180.0;

double SeedCost(const CraneModel& model, const JointVector& q, const JointVector& seed) {
  const JointVector d = q - seed;
  return d.dot(model.ik.redundancy_weights.cwiseProduct(d));
}

// Correctness tests give the solver far more time than it needs (it takes tens of microseconds)
// so that a loaded CI machine cannot turn them into timing tests.
constexpr std::chrono::nanoseconds kAmpleBudget = 1s;

class IkSolverTest : public ::testing::Test {
 protected:
  CraneModel model_ = testing::DefaultCrane();
  IkSolver solver_{model_};
};

TEST_F(IkSolverTest, RoundTripsTenThousandRandomConfigurationsFromFarSeeds) {
  std::mt19937_64 rng(2026);
  constexpr int kTargets = 10000;
  int solved = 0;
  double max_position_error = 0.0;
  double max_yaw_error = 0.0;
  for (int n = 0; n < kTargets; ++n) {
    const JointVector q_true = model_.RandomConfiguration(rng);
    JointVector seed = model_.RandomConfiguration(rng);
    while (model_.NormalisedDistance(q_true, seed) < 0.5) {
      seed = model_.RandomConfiguration(rng);
    }
    const GrapplePose pose = ComputeGrapplePose(model_, q_true);
    const IkResult result = solver_.Solve({pose.p_WG, pose.yaw}, seed, kAmpleBudget);
    ASSERT_TRUE(model_.WithinLimits(result.q)) << "joint-limit violation at target " << n;
    if (result.status != IkStatus::kSolved) continue;
    ++solved;
    // The reported residuals are the true ones.
    const GrapplePose reached = ComputeGrapplePose(model_, result.q);
    const double position_error = (reached.p_WG - pose.p_WG).norm();
    const double yaw_error = std::abs(GraspYawDifference(reached.yaw, pose.yaw));
    EXPECT_NEAR(result.position_error, position_error, 1e-12);
    EXPECT_NEAR(result.yaw_error, yaw_error, 1e-12);
    max_position_error = std::max(max_position_error, position_error);
    max_yaw_error = std::max(max_yaw_error, yaw_error);
  }
  EXPECT_GE(solved, static_cast<int>(0.999 * kTargets));
  EXPECT_LT(max_position_error, 1e-3);
  EXPECT_LT(max_yaw_error, 0.1 * kDeg);
}

TEST_F(IkSolverTest, TargetsOutsideTheWorkspaceAreUnreachable) {
  const JointVector seed = JointVector::Zero();
  const IkTarget targets[] = {
      {{5.0, 0.0, 0.5}, 0.0},    // far beyond the reach
      {{0.0, 0.0, 3.0}, 0.0},    // high above the crane
      {{1.0, 0.0, -1.0}, 0.0},   // deep below the floor
      {{-1.2, 0.01, 0.3}, 0.0},  // behind the crane, inside the slew stop's gap
  };
  for (const IkTarget& target : targets) {
    const IkResult result = solver_.Solve(target, seed, kAmpleBudget);
    EXPECT_EQ(result.status, IkStatus::kUnreachable) << target.p_WG.transpose();
    EXPECT_GT(result.position_error, model_.ik.position_tolerance);
    EXPECT_TRUE(model_.WithinLimits(result.q));
    // The residual is what the returned configuration really misses by.
    EXPECT_NEAR((ComputeGrapplePose(model_, result.q).p_WG - target.p_WG).norm(),
                result.position_error, 1e-12);
  }
}

TEST_F(IkSolverTest, UnreachableResidualIsTheNearestReachablePoint) {
  // Straight out along x at the boom pivot's height, 3 m away: the nearest reachable G is the
  // farthest one along x, found here by sampling the boom plane densely.
  const IkTarget target{{3.0, 0.0, 0.43}, 0.0};
  const IkResult result = solver_.Solve(target, JointVector::Zero(), kAmpleBudget);
  ASSERT_EQ(result.status, IkStatus::kUnreachable);
  double nearest = std::numeric_limits<double>::infinity();
  const JointLimits& boom = model_.limit(Joint::kBoom);
  const JointLimits& jib = model_.limit(Joint::kJib);
  for (int i = 0; i <= 400; ++i) {
    for (int j = 0; j <= 400; ++j) {
      JointVector q = JointVector::Zero();
      q[1] = boom.min + (boom.max - boom.min) * i / 400.0;
      q[2] = jib.min + (jib.max - jib.min) * j / 400.0;
      q[3] = model_.limit(Joint::kTelescope).max;
      nearest = std::min(nearest, (ComputeGrapplePose(model_, q).p_WG - target.p_WG).norm());
    }
  }
  EXPECT_LE(result.position_error, nearest + 1e-6);
  EXPECT_NEAR(result.position_error, nearest, 2e-3);
}

TEST_F(IkSolverTest, StaysAtTheSeedWhenTheSeedAlreadySolves) {
  std::mt19937_64 rng(3);
  for (int n = 0; n < 200; ++n) {
    const JointVector q = model_.RandomConfiguration(rng);
    const GrapplePose pose = ComputeGrapplePose(model_, q);
    const IkResult result = solver_.Solve({pose.p_WG, pose.yaw}, q, kAmpleBudget);
    ASSERT_EQ(result.status, IkStatus::kSolved);
    EXPECT_LT((result.q - q).norm(), 1e-6);
  }
}

TEST_F(IkSolverTest, ResolvesTheRedundancyNearTheSeed) {
  // From a seed near one solution, the solver must not wander to a different, farther one:
  // its answer costs no more (seed distance) than the true configuration itself.
  std::mt19937_64 rng(4);
  std::normal_distribution<double> noise(0.0, 0.05);
  int closer = 0;
  constexpr int kTrials = 300;
  for (int n = 0; n < kTrials; ++n) {
    const JointVector q_true = model_.RandomConfiguration(rng);
    JointVector seed = q_true;
    for (int i = 0; i < kNumJoints; ++i) {
      seed[i] = model_.limits[i].Clamp(q_true[i] +
                                       noise(rng) * (model_.limits[i].max - model_.limits[i].min));
    }
    const GrapplePose pose = ComputeGrapplePose(model_, q_true);
    const IkResult result = solver_.Solve({pose.p_WG, pose.yaw}, seed, kAmpleBudget);
    ASSERT_EQ(result.status, IkStatus::kSolved);
    if (SeedCost(model_, result.q, seed) <= SeedCost(model_, q_true, seed) + 1e-9) ++closer;
  }
  EXPECT_GE(closer, kTrials * 99 / 100);
}

TEST_F(IkSolverTest, YawIsTakenModuloHalfATurn) {
  // The two-jaw grapple closes the same way at yaw and yaw + 180°.
  JointVector q = JointVector::Zero();
  q[1] = 30 * kDeg;
  q[2] = -60 * kDeg;
  const GrapplePose pose = ComputeGrapplePose(model_, q);
  const IkResult result = solver_.Solve({pose.p_WG, pose.yaw + std::numbers::pi}, q, kAmpleBudget);
  ASSERT_EQ(result.status, IkStatus::kSolved);
  EXPECT_LT(result.yaw_error, 1e-6);
}

TEST_F(IkSolverTest, ABudgetTooShortTimesOut) {
  const IkResult result = solver_.Solve({{1.2, 0.0, 0.1}, 0.0}, JointVector::Zero(), 1ns);
  EXPECT_EQ(result.status, IkStatus::kTimedOut);
  EXPECT_EQ(IkStatusName(result.status), "timed_out");
}

TEST_F(IkSolverTest, NonFiniteInputsThrowNamingTheField) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto message = [&](const IkTarget& target, const JointVector& seed,
                           std::chrono::nanoseconds budget) {
    try {
      solver_.Solve(target, seed, budget);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no exception)");
  };
  const JointVector zero = JointVector::Zero();
  EXPECT_THAT(message({{1.0, nan, 0.1}, 0.0}, zero, 1ms), HasSubstr("target.position.y"));
  EXPECT_THAT(message({{1.0, 0.0, 0.1}, std::numeric_limits<double>::infinity()}, zero, 1ms),
              HasSubstr("target.yaw"));
  JointVector seed = zero;
  seed[2] = nan;
  EXPECT_THAT(message({{1.0, 0.0, 0.1}, 0.0}, seed, 1ms), HasSubstr("seed.jib"));
  EXPECT_THAT(message({{1.0, 0.0, 0.1}, 0.0}, zero, 0ns), HasSubstr("budget"));
}

}  // namespace
}  // namespace cranepick::kinematics
