// Task-space paths between waypoints (heights, verticals, timing, yaw tracking, infeasible
// targets), the commanded grip height, and the sequencer's configuration. No PLC here.

#include "sequencer/path_planner.h"

#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinematics/forward_kinematics.h"
#include "sequencer/report.h"
#include "tests/sequencer/sequencer_test_support.h"

namespace cranepick::sequencer {
namespace {

using ::testing::HasSubstr;
using namespace testing;  // NOLINT(google-build-using-namespace)

kinematics::JointVector Joints(double slew_deg, double boom_deg, double jib_deg, double tel_m,
                               double rot_deg) {
  kinematics::JointVector q;
  q << slew_deg * kDeg, boom_deg * kDeg, jib_deg * kDeg, tel_m, rot_deg * kDeg;
  return q;
}

class PathPlannerTest : public ::testing::Test {
 protected:
  Eigen::Vector3d G(const kinematics::JointVector& q) const {
    return kinematics::ComputeGrapplePose(model_, q).p_WG;
  }
  /// Whether every step of every segment respects speed_fraction of each joint's rate limit.
  void ExpectWithinRates(const PlannedMotion& motion) const {
    for (const PlannedSegment& s : motion.segments) {
      for (std::size_t k = 1; k < s.points.size(); ++k) {
        const double dt = s.points[k].t - s.points[k - 1].t;
        for (int i = 0; i < kinematics::kNumJoints; ++i) {
          const double rate = std::abs(s.points[k].q[i] - s.points[k - 1].q[i]) / dt;
          EXPECT_LE(rate, config_.motion.speed_fraction * model_.limits[i].max_rate * (1 + 1e-9))
              << s.segment.name << " point " << k << " joint " << i;
        }
      }
    }
  }

  kinematics::CraneModel model_ = DefaultCrane();
  SequencerConfig config_ = TestConfig(model_, 5020);
  kinematics::IkSolver solver_{model_};
  kinematics::JointVector below_ = Joints(0, 20, -60, 0.1, 0);  // G at 0.29 m
};

TEST_F(PathPlannerTest, ParksFromBelowTheSafeHeightStraightUpThenAtHeight) {
  const PlannedMotion motion =
      PlanMotion(solver_, config_.motion, below_, 0.1,
                 ParkSegments(model_, config_.cell, below_, config_.park, 0.1, false));
  ASSERT_TRUE(motion.ok()) << motion.failure;
  ASSERT_EQ(motion.segments.size(), 2u);
  const PlannedSegment& raise = motion.segments[0];
  EXPECT_EQ(raise.segment.name, "raise");
  for (const PathPoint& p : raise.points) {
    EXPECT_LT((G(p.q) - G(below_)).head<2>().norm(), 1e-3) << "the raise is not vertical";
  }
  EXPECT_NEAR(G(raise.end()).z(), config_.cell.safe_height, 1e-3);
  const PlannedSegment& park = motion.segments[1];
  EXPECT_EQ(park.end(), config_.park);
  for (const PathPoint& p : park.points) {
    EXPECT_GT(G(p.q).z(), config_.cell.safe_height - 1e-3) << "below the safe height to park";
  }
  ExpectWithinRates(motion);
  EXPECT_GT(park.duration, 0.0);
}

TEST_F(PathPlannerTest, PickAndPlaceKeepsHeightSidewaysAndVerticalsStraight) {
  const DetectedGrasp grasp = Grasp({1.25, 0.10, 0.05}, 30 * kDeg);
  const Eigen::Vector3d p_park = G(config_.park);
  const auto waypoints = kinematics::PlanPickAndPlace(model_, config_.cell, grasp.grasp, p_park);
  const PlannedMotion motion =
      PlanMotion(solver_, config_.motion, config_.park, 0.1,
                 ToMotionSegments(waypoints, config_.park[0] + config_.park[4], false));
  ASSERT_TRUE(motion.ok()) << motion.failure;
  ASSERT_EQ(motion.segments.size(), waypoints.size());
  Eigen::Vector3d from = p_park;
  for (std::size_t w = 0; w < waypoints.size(); ++w) {
    const PlannedSegment& s = motion.segments[w];
    const Eigen::Vector3d to = waypoints[w].target.p_WG;
    EXPECT_LT((G(s.end()) - to).norm(), 1e-3) << s.segment.name;
    const bool vertical = (to - from).head<2>().norm() < 1e-9;
    for (const PathPoint& p : s.points) {
      const Eigen::Vector3d g = G(p.q);
      if (vertical) {
        EXPECT_LT((g - to).head<2>().norm(), 1e-3) << s.segment.name << " leaves its vertical";
      } else {
        EXPECT_GT(g.z(), std::min(from.z(), to.z()) - 1e-3) << s.segment.name << " sags";
      }
    }
    // Consecutive points are close in task space (the PLC's ramp then follows the path).
    for (std::size_t k = 1; k < s.points.size(); ++k) {
      EXPECT_LT((G(s.points[k].q) - G(s.points[k - 1].q)).norm(),
                config_.motion.path_step * 1.5 + 1e-3)
          << s.segment.name;
    }
    from = to;
  }
  ExpectWithinRates(motion);
  // The held log turns by exactly the planned turn between lift and release.
  const auto at = [&](const std::string& name) -> const PlannedSegment& {
    for (const PlannedSegment& s : motion.segments) {
      if (s.segment.name == name) return s;
    }
    throw std::runtime_error("no segment " + name);
  };
  const double turn =
      at("release").end()[0] + at("release").end()[4] - at("grip").end()[0] - at("grip").end()[4];
  EXPECT_NEAR(turn, kinematics::WrapAngle(waypoints[5].target.yaw - waypoints[3].target.yaw), 1e-3);
  EXPECT_TRUE(at("lift").segment.holding);
  EXPECT_FALSE(at("release").segment.holding);
}

TEST_F(PathPlannerTest, OtherYawIsHalfATurnAwayAndTheSameGrasp) {
  const DetectedGrasp grasp = Grasp({1.25, 0.10, 0.05}, 30 * kDeg);
  const auto waypoints =
      kinematics::PlanPickAndPlace(model_, config_.cell, grasp.grasp, G(config_.park));
  const double yaw_now = config_.park[0] + config_.park[4];
  const auto near = ToMotionSegments(waypoints, yaw_now, false);
  const auto other = ToMotionSegments(waypoints, yaw_now, true);
  ASSERT_EQ(near.size(), other.size());
  for (std::size_t i = 0; i < near.size(); ++i) {
    EXPECT_NEAR(std::abs(other[i].yaw - near[i].yaw), std::numbers::pi, 1e-12);
    EXPECT_NEAR(kinematics::GraspYawDifference(near[i].yaw, waypoints[i].target.yaw), 0.0, 1e-12);
  }
  EXPECT_LE(std::abs(near[0].yaw - yaw_now), std::numbers::pi / 2 + 1e-12);
}

TEST_F(PathPlannerTest, OutOfReachTargetFailsNamingThePoint) {
  const std::vector<MotionSegment> segments = {{"above_pick",
                                                {2.6, 0.0, config_.cell.safe_height},
                                                0.0,
                                                0.1,
                                                kinematics::GrappleCommand::kOpen,
                                                false,
                                                {}}};
  const PlannedMotion motion = PlanMotion(solver_, config_.motion, config_.park, 0.1, segments);
  ASSERT_FALSE(motion.ok());
  EXPECT_THAT(motion.failure, HasSubstr("segment 'above_pick'"));
  EXPECT_THAT(motion.failure, HasSubstr("no IK solution"));
}

TEST_F(PathPlannerTest, RotatorAtItsLimitCannotTurnFurther) {
  const kinematics::JointVector q = Joints(0, 30, -70, 0.1, 170);
  const Eigen::Vector3d p = G(q);
  // Turning the physical yaw 30° further needs the rotator at 200°: past its 180° limit. The IK
  // (yaw modulo 180°) would flip the grapple instead, which a held log cannot do.
  const std::vector<MotionSegment> segments = {
      {"turn", p, q[0] + q[4] + 30 * kDeg, 0.1, kinematics::GrappleCommand::kHold, true, {}}};
  const PlannedMotion motion = PlanMotion(solver_, config_.motion, q, 0.1, segments);
  ASSERT_FALSE(motion.ok());
  EXPECT_THAT(motion.failure, HasSubstr("half a turn"));
}

TEST_F(PathPlannerTest, CommandedGripHeightIsTheLogAxisAboveTheFloorLimit) {
  DetectedGrasp high = Grasp({1.2, 0.0, 0.20}, 0.0, 0.10);
  high.diameter = 0.06;
  EXPECT_NEAR(CommandedGrasp(model_, config_.grip, high).p_WG.z(),
              0.20 - config_.grip.surface_to_axis * 0.06, 1e-12);
  // A thin log on the floor: the open jaw tips (0.049 m below G at 0.09 m) stay above the floor.
  DetectedGrasp low = Grasp({1.2, 0.0, 0.03}, 0.0, 0.09);
  low.diameter = 0.035;
  const kinematics::GraspInW commanded = CommandedGrasp(model_, config_.grip, low);
  kinematics::JointVector q = Joints(0, 20, -60, 0.1, 0);
  const double tips = kinematics::ComputeJawTips(model_, q, 0.09).p_W_first.z() - G(q).z();
  EXPECT_NEAR(commanded.p_WG.z() + tips, config_.grip.floor_clearance, 1e-9);
  EXPECT_EQ(commanded.p_WG.head<2>(), low.grasp.p_WG.head<2>());
  EXPECT_EQ(commanded.yaw, low.grasp.yaw);
}

TEST(SequencerConfigTest, ShippedConfigLoads) {
  const kinematics::CraneModel model = DefaultCrane();
  const SequencerConfig config =
      LoadSequencerConfig(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"), model);
  EXPECT_NEAR(config.cell.safe_height, 0.55, 1e-12);
  EXPECT_NEAR(config.park[0], -90 * kDeg, 1e-12);
  EXPECT_NEAR(config.motion.tolerance[0], 0.3 * kDeg, 1e-12);
  EXPECT_EQ(config.plc.port, 5020);
  EXPECT_TRUE(config.detect.sanity_checks);
  EXPECT_EQ(config.max_attempts, 0);
  EXPECT_EQ(config.recovery.resume_after_link_loss, 0) << "shipped: a run stops held";
  EXPECT_TRUE(config.detect.prefer_untried_logs);
  EXPECT_NEAR(config.detect.same_log_length, 1.0, 1e-12);
  EXPECT_EQ(config.detect.max_tries_per_log, 2);
  const plc::ClientOptions options = MakeClientOptions(config, model);
  EXPECT_EQ(options.max[5], model.grapple.max_opening);
  EXPECT_EQ(options.rate_hz, 100.0);
}

/// The shipped sequencer.yaml with `from` replaced by `to` (exactly once), parsed.
SequencerConfig Edited(const std::string& from, const std::string& to) {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"));
  const auto at = text.find(from);
  if (at == std::string::npos || text.find(from, at + 1) != std::string::npos) {
    throw std::runtime_error("sequencer.yaml does not contain '" + from + "' exactly once");
  }
  text.replace(at, from.size(), to);
  return ParseSequencerConfig(ConfigNode::Parse(text, "edited.yaml"), DefaultCrane());
}

TEST(SequencerConfigTest, BadValuesAreNamed) {
  const auto error = [](const std::string& from, const std::string& to) {
    try {
      Edited(from, to);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_THAT(error("boom_deg: 45", "boom_deg: 5"), HasSubstr("edited.yaml: park"));
  EXPECT_THAT(error("boom_deg: 45", "boom_deg: 5"), HasSubstr("below cell.safe_height_m"));
  EXPECT_THAT(error("jib_deg: -95", "jib_deg: 10"), HasSubstr("park.jib_deg"));
  EXPECT_THAT(error("speed_fraction: 0.6", "speed_fraction: 1.5"),
              HasSubstr("motion.speed_fraction"));
  EXPECT_THAT(error("sanity_checks: true", "sanity_checks: maybe"),
              HasSubstr("detect.sanity_checks: must be true or false"));
  EXPECT_THAT(error("retries: 2", "retriez: 2"), HasSubstr("retriez"));
  EXPECT_THAT(error("prefer_untried_logs: true", "prefer_untried_logs: 1"),
              HasSubstr("detect.prefer_untried_logs: must be true or false"));
  EXPECT_THAT(error("same_log_length_m: 1.0", "same_log_length_m: -1"),
              HasSubstr("detect.same_log_length_m"));
  EXPECT_THAT(error("max_tries_per_log: 2", "max_tries_per_log: -1"),
              HasSubstr("detect.max_tries_per_log"));
  EXPECT_THAT(error("port: 5020", "port: 70000"), HasSubstr("plc.port"));
  EXPECT_THAT(error("resume_after_link_loss: 0", "resume_after_link_loss: -1"),
              HasSubstr("recovery.resume_after_link_loss"));
  EXPECT_EQ(Edited("resume_after_link_loss: 0", "resume_after_link_loss: 3")
                .recovery.resume_after_link_loss,
            3);
}

// Going on after a link loss starts from the safe height, so it needs the raise.
TEST(SequencerConfigTest, ResumingWithoutTheRaiseIsRefused) {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"));
  for (const auto& [from, to] :
       {std::pair<std::string, std::string>{"raise_after_stop: true", "raise_after_stop: false"},
        {"resume_after_link_loss: 0", "resume_after_link_loss: 1"}}) {
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  }
  try {
    ParseSequencerConfig(ConfigNode::Parse(text, "edited.yaml"), DefaultCrane());
    ADD_FAILURE() << "resume without raise accepted";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("recovery.resume_after_link_loss"));
    EXPECT_THAT(e.what(), HasSubstr("raise_after_stop"));
  }
}

TEST(SequencerReportTest, JsonHoldsTheEndAttemptsAndSafeStop) {
  RunResult result;
  result.reason = EndReason::kMotionFailed;
  result.detail = "attempt 1: link lost";
  AttemptRecord attempt;
  attempt.number = 1;
  attempt.candidate = Grasp({1.2, 0.1, 0.04}, 0.5);
  result.attempts.push_back(attempt);
  SafeStopRecord stop;
  stop.failure = MotionFailure::kLinkLost;
  stop.segment = "descend_pick";
  result.safe_stop = stop;
  const nlohmann::json json = ToJson(result, "r1");
  EXPECT_EQ(json["end"], "motion_failed");
  EXPECT_EQ(json["run_id"], "r1");
  EXPECT_EQ(json["attempts"][0]["grasp"]["p_WG_m"][0], 1.2);
  EXPECT_EQ(json["safe_stop"]["failure"], "link_lost");
  EXPECT_EQ(json["resumed_stops"], nlohmann::json::array());
  EXPECT_EQ(json["attempts"][0]["resumes"], 0);
  EXPECT_EQ(SummaryLine(result), "end=motion_failed attempts=1 completed=0 detections=0");

  // A run that went on after a stop: the stop is kept, in order, the attempt says so.
  result.resumed_stops.push_back(stop);
  result.safe_stop.reset();
  result.attempts[0].resumes = 1;
  result.attempts[0].abandoned = true;
  const nlohmann::json resumed = ToJson(result, "r1");
  EXPECT_TRUE(resumed["safe_stop"].is_null());
  ASSERT_EQ(resumed["resumed_stops"].size(), 1u);
  EXPECT_EQ(resumed["resumed_stops"][0]["segment"], "descend_pick");
  EXPECT_EQ(resumed["attempts"][0]["resumes"], 1);
  EXPECT_EQ(resumed["attempts"][0]["abandoned"], true);
}

}  // namespace
}  // namespace cranepick::sequencer
