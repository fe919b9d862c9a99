// Task-space paths between waypoints: heights, verticals, yaw tracking, infeasible targets.

#include "sequencer/path_planner.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/sequencer/sequencer_test_support.h"

namespace cranepick::sequencer {
namespace {

using namespace testing;  // NOLINT(google-build-using-namespace)

class PathPlannerTest : public ::testing::Test {
 protected:
  kinematics::CraneModel model_ = DefaultCrane();
  SequencerConfig config_ = TestConfig(model_, 5020);
  kinematics::IkSolver solver_{model_};
};

TEST_F(PathPlannerTest, ParksFromBelowTheSafeHeight) {
  kinematics::JointVector q;
  q << 0.0, 20 * kDeg, -60 * kDeg, 0.1, 0.0;
  const PlannedMotion motion =
      PlanMotion(solver_, config_.motion, q, 0.1,
                 ParkSegments(model_, config_.cell, q, config_.park, 0.1, false));
  ASSERT_TRUE(motion.ok()) << motion.failure;
  ASSERT_EQ(motion.segments.size(), 2u);
  EXPECT_EQ(motion.segments[0].segment.name, "raise");
  EXPECT_EQ(motion.segments[1].end(), config_.park);
}

}  // namespace
}  // namespace cranepick::sequencer
