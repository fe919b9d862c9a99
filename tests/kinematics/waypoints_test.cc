#include "kinematics/waypoints.h"

#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/kinematics/kinematics_test_support.h"

namespace cranepick::kinematics {
namespace {

using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

class WaypointsTest : public ::testing::Test {
 protected:
  WaypointsTest() {
    cell_.safe_height = 0.55;
    cell_.p_W_container = {0.15, 1.30, 0.0};
    cell_.container_yaw = 0.0;
    cell_.release_height = 0.12;
    grasp_.p_WG = {1.25, 0.10, 0.04};
    grasp_.yaw = 30 * kDeg;
    grasp_.opening = 0.09;
    const double axis = grasp_.yaw + std::numbers::pi / 2;
    grasp_.p_W_centroid = grasp_.p_WG + 0.10 * Eigen::Vector3d(std::cos(axis), std::sin(axis), 0);
  }

  CraneModel model_ = testing::DefaultCrane();
  CellLayout cell_;
  GraspInW grasp_;
  Eigen::Vector3d start_{0.0, -0.98, 0.40};  // below the safe height
};

TEST_F(WaypointsTest, SidewaysOnlyAtSafeHeightDescentOnlyOverPickOrContainer) {
  const std::vector<Waypoint> plan = PlanPickAndPlace(model_, cell_, grasp_, start_);
  ASSERT_GE(plan.size(), 8u);
  EXPECT_EQ(plan.front().name, "raise");
  Eigen::Vector3d from = start_;
  for (const Waypoint& w : plan) {
    const Eigen::Vector3d& to = w.target.p_WG;
    const bool sideways = (to.head<2>() - from.head<2>()).norm() > 1e-9;
    if (sideways) {
      EXPECT_NEAR(from.z(), cell_.safe_height, 1e-12)
          << "sideways from below safe height: " << w.name;
      EXPECT_NEAR(to.z(), cell_.safe_height, 1e-12) << "sideways to below safe height: " << w.name;
    }
    if (to.z() < cell_.safe_height - 1e-9) {
      const bool over_pick = (to.head<2>() - grasp_.p_WG.head<2>()).norm() < 1e-9;
      const bool over_container = (to.head<2>() - cell_.p_W_container.head<2>()).norm() < 0.5;
      EXPECT_TRUE(over_pick || over_container) << w.name;
    }
    from = to;
  }
}

TEST_F(WaypointsTest, OpensToTheOptimisedWidthAndYawBeforeDescending) {
  const std::vector<Waypoint> plan = PlanPickAndPlace(model_, cell_, grasp_, start_);
  const auto find = [&](const std::string& name) {
    for (const Waypoint& w : plan) {
      if (w.name == name) return w;
    }
    throw std::runtime_error("no waypoint " + name);
  };
  const Waypoint above = find("above_pick");
  EXPECT_EQ(above.opening, grasp_.opening);
  EXPECT_EQ(above.grapple, GrappleCommand::kOpen);
  EXPECT_NEAR(above.target.yaw, grasp_.yaw, 1e-12);
  const Waypoint grip = find("grip");
  EXPECT_EQ(grip.grapple, GrappleCommand::kClose);
  EXPECT_EQ(grip.target.p_WG, grasp_.p_WG);
  EXPECT_EQ(find("release").grapple, GrappleCommand::kOpen);
}

TEST_F(WaypointsTest, LogLandsCentredAndAlignedWithTheContainer) {
  const std::vector<Waypoint> plan = PlanPickAndPlace(model_, cell_, grasp_, start_);
  const Waypoint* release = nullptr;
  for (const Waypoint& w : plan) {
    if (w.name == "release") release = &w;
  }
  ASSERT_NE(release, nullptr);
  // The held log turns with the grapple about G: its centroid follows the grasp-to-centroid
  // vector turned by the change of yaw.
  const double turn = release->target.yaw - grasp_.yaw;
  const Eigen::Vector2d offset =
      Eigen::Rotation2Dd(turn) * (grasp_.p_W_centroid - grasp_.p_WG).head<2>();
  const Eigen::Vector2d centroid = release->target.p_WG.head<2>() + offset;
  EXPECT_NEAR((centroid - cell_.p_W_container.head<2>()).norm(), 0.0, 1e-12);
  // Log axis (perpendicular to the closing direction) along the container's long axis.
  const double log_axis = release->target.yaw + std::numbers::pi / 2;
  EXPECT_NEAR(std::abs(GraspYawDifference(log_axis, cell_.container_yaw)), 0.0, 1e-12);
  // The smaller of the two equivalent turns.
  EXPECT_LE(std::abs(WrapAngle(turn)), std::numbers::pi / 2 + 1e-12);
  EXPECT_NEAR(release->target.p_WG.z(), cell_.p_W_container.z() + cell_.release_height, 1e-12);
}

TEST_F(WaypointsTest, EveryWaypointOfTheDefaultCellHasAnIkSolution) {
  const IkSolver solver(model_);
  JointVector q;
  q << -90 * kDeg, 45 * kDeg, -95 * kDeg, 0.0, 0.0;
  for (const Waypoint& w :
       PlanPickAndPlace(model_, cell_, grasp_, ComputeGrapplePose(model_, q).p_WG)) {
    const IkResult result = solver.Solve(w.target, q, std::chrono::seconds(1));
    ASSERT_EQ(result.status, IkStatus::kSolved) << w.name;
    q = result.q;
  }
}

TEST_F(WaypointsTest, BadInputsThrowNamingTheField) {
  GraspInW wide = grasp_;
  wide.opening = 0.5;
  try {
    PlanPickAndPlace(model_, cell_, wide, start_);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("grasp.opening"));
  }
  GraspInW high = grasp_;
  high.p_WG.z() = 0.8;
  EXPECT_THROW(PlanPickAndPlace(model_, cell_, high, start_), std::invalid_argument);
  GraspInW broken = grasp_;
  broken.p_W_centroid.y() = std::nan("");
  try {
    PlanPickAndPlace(model_, cell_, broken, start_);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("grasp.centroid.y"));
  }
}

TEST(CellLayout, ParsesAndValidatesTheSequencerConfig) {
  const auto root =
      ConfigNode::LoadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"));
  const CellLayout cell = ParseCellLayout(root.Child("cell"));
  EXPECT_DOUBLE_EQ(cell.safe_height, 0.55);
  EXPECT_DOUBLE_EQ(cell.p_W_container.y(), 1.30);
  const auto bad = ConfigNode::Parse(
      "cell: {safe_height_m: 0.3, release_height_m: 0.4, container: {x_m: 0, y_m: 1, z_m: 0, "
      "yaw_deg: 0}}",
      "seq.yaml");
  try {
    ParseCellLayout(bad.Child("cell"));
    FAIL() << "no exception";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("seq.yaml: cell.release_height_m"));
  }
}

}  // namespace
}  // namespace cranepick::kinematics
