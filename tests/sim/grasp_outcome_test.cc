// The world's grasp outcome rules on constructed cases: every failure reason, successes, and the
// release footprint test.

#include "sim/world/grasp_outcome.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinematics/crane_model.h"
#include "tests/sim/sim_test_support.h"

namespace cranepick::sim {
namespace {

using ::testing::HasSubstr;
using testing::LogAt;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

const kinematics::GrappleGeometry& Grapple() {
  static const kinematics::CraneModel model =
      kinematics::LoadCraneModel(cranepick::testing::RepoFile("deploy/config/crane.yaml"));
  return model.grapple;
}

/// A 40 mm log, 0.6 m long, lying on the floor along W y at x = 1.2 m.
Log FloorLog(int id = 1, double x = 1.2, double y = 0.0) {
  return LogAt(id, Eigen::Vector3d(x, y, 0.02), 0.5 * kPi, 0.0, 0.02, 0.6);
}

/// The grapple closing along W x (across FloorLog) with G at `p_WG`, open `opening`.
GrappleState Closing(const Eigen::Vector3d& p_WG, double opening = 0.07, double yaw = 0.0) {
  return GrappleState{p_WG, yaw, opening, Grapple().min_opening};
}

TEST(GraspOutcome, HoldsAnIsolatedLogTakenAtItsAxis) {
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kHeld) << out.detail;
  EXPECT_TRUE(out.held());
  EXPECT_EQ(out.log_id, 1);
  EXPECT_EQ(out.log_index, 0);
  EXPECT_NEAR(out.contact_opening, 0.04, 1e-9);
  EXPECT_NEAR(out.angle_error, 0.0, 1e-9);
  // The tips (50 mm below G at their lowest, closing past the pivots' spacing) would go below
  // the floor: the grapple stands on them.
  EXPECT_NEAR(out.rest_lift, -JawTipHeight(Grapple(), Grapple().pivot_spacing) - 0.02, 1e-9);
  EXPECT_GT(out.tip_depth, 0.25 * 0.02);
  // Squared in the jaws: axis along y_G, level, at the axis height it had.
  EXPECT_NEAR(std::abs(out.X_GL.linear().col(0).dot(Eigen::Vector3d::UnitY())), 1.0, 1e-9);
  EXPECT_NEAR(out.X_GL.translation().norm(), 0.0, 1e-9);
}

TEST(GraspOutcome, HoldsWhenTheGrappleRestsOnTheLogsTop) {
  // G commanded 60 mm below the axis: the grapple's body sits on the log, the jaws around it.
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, -0.04}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kHeld) << out.detail;
  EXPECT_GT(out.rest_lift, 0.05);
}

TEST(GraspOutcome, HoldsTheTopLogOfACrossingAwayFromTheCrossing) {
  // A log resting across another: taken 0.15 m from the crossing, the jaws are clear of the
  // lower one.
  const Log lower = LogAt(1, {1.2, 0.0, 0.025}, 0.0, 0.0, 0.025, 0.7);
  const Log upper = LogAt(2, {1.2, 0.0, 0.07}, 0.5 * kPi, 0.0, 0.02, 0.6);
  const std::vector<Log> pile = {lower, upper};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.15, 0.07}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kHeld) << out.detail;
  EXPECT_EQ(out.log_id, 2);
  EXPECT_NEAR(out.axial_offset, 0.15, 1e-9);
  // Held 0.15 m off its centre: the centre sits 0.15 m from G along the log (−y_G).
  EXPECT_NEAR(out.X_GL.translation().y(), -0.15, 1e-9);
}

TEST(GraspOutcome, HoldsWithinTheAngleTolerance) {
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out =
      EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.07, 15 * kDeg), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kHeld) << out.detail;
  EXPECT_NEAR(out.angle_error, 15 * kDeg, 1e-9);
  EXPECT_NEAR(out.contact_opening, 0.04 / std::cos(15 * kDeg), 1e-9);
}

TEST(GraspOutcome, NothingBetweenTheJaws) {
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.5, 0.0, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kNothingBetweenJaws);
  EXPECT_EQ(out.log_id, -1);
  EXPECT_FALSE(out.clamps());
  // Past the log's end, the plates close on nothing either.
  const GraspOutcome beyond = EvaluateGrasp(pile, Closing({1.2, 0.34, 0.02}), Grapple());
  EXPECT_EQ(beyond.reason, GraspReason::kNothingBetweenJaws) << beyond.detail;
  EXPECT_THAT(beyond.detail, HasSubstr("beyond the log's end"));
  EXPECT_EQ(EvaluateGrasp({}, Closing({1.2, 0.0, 0.02}), Grapple()).reason,
            GraspReason::kNothingBetweenJaws);
}

TEST(GraspOutcome, TooLittleOpening) {
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.035), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kTooLittleOpening);
  EXPECT_EQ(out.log_id, 1);
  EXPECT_THAT(out.detail, HasSubstr("40 mm wide"));
  // A skewed closing meets a wider section: 44 mm opens wide enough square on, not at 30°.
  EXPECT_EQ(EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.044, 0.0), Grapple()).reason,
            GraspReason::kHeld);
  EXPECT_EQ(EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.044, 30 * kDeg), Grapple()).reason,
            GraspReason::kTooLittleOpening);
}

TEST(GraspOutcome, Angle) {
  const std::vector<Log> pile = {FloorLog()};
  const GraspOutcome out =
      EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.09, 30 * kDeg), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kAngle);
  EXPECT_NEAR(out.angle_error, 30 * kDeg, 1e-9);
  // Yaw and yaw + 180° close the same way.
  EXPECT_EQ(EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.07, kPi + 5 * kDeg), Grapple()).reason,
            GraspReason::kHeld);
}

TEST(GraspOutcome, OffAxis) {
  const std::vector<Log> pile = {FloorLog()};
  // Opening 70 mm, log 40 mm: up to 15 mm across is fine, 20 mm puts a jaw on the log.
  EXPECT_EQ(EvaluateGrasp(pile, Closing({1.2 + 0.014, 0.0, 0.02}), Grapple()).reason,
            GraspReason::kHeld);
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2 + 0.02, 0.0, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kOffAxis);
  EXPECT_NEAR(out.lateral_offset, -0.02, 1e-9);
}

TEST(GraspOutcome, JawsLandOnANeighbour) {
  // A parallel log 60 mm beside the target (20 mm of floor between them): a 25 mm jaw has no
  // room there.
  const std::vector<Log> pile = {FloorLog(1), FloorLog(2, 1.26)};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kJawsOnOtherLog);
  EXPECT_EQ(out.log_id, 1);
  EXPECT_THAT(out.detail, HasSubstr("log 2"));
  // 120 mm apart the jaws fit.
  const std::vector<Log> apart = {FloorLog(1), FloorLog(2, 1.32)};
  EXPECT_EQ(EvaluateGrasp(apart, Closing({1.2, 0.0, 0.02}), Grapple()).reason, GraspReason::kHeld);
}

TEST(GraspOutcome, JawsPassACutEndBeyondTheirReachAndLandOnOneWithinIt) {
  // The neighbour of JawsLandOnANeighbour, 60 mm beside, now ending in a flat cut along the log:
  // the plates reach 25 mm along it either side of G, and a jaw 12.5 mm more. Cut 5 mm beyond
  // that, the jaw passes (a capsule round the log reaches its 20 mm radius past the cut, into the
  // jaw's way); cut 5 mm short of it, the jaw lands on the log's end.
  const auto cut_at = [](double end_y) {
    return LogAt(2, {1.26, end_y + 0.3, 0.02}, 0.5 * kPi, 0.0, 0.02, 0.6);
  };
  const std::vector<Log> beyond = {FloorLog(1), cut_at(0.025 + 0.0125 + 0.005)};
  const GraspOutcome passes = EvaluateGrasp(beyond, Closing({1.2, 0.0, 0.02}), Grapple());
  EXPECT_EQ(passes.reason, GraspReason::kHeld) << passes.detail;
  const std::vector<Log> short_of = {FloorLog(1), cut_at(0.025 + 0.0125 - 0.005)};
  const GraspOutcome lands = EvaluateGrasp(short_of, Closing({1.2, 0.0, 0.02}), Grapple());
  EXPECT_EQ(lands.reason, GraspReason::kJawsOnOtherLog) << lands.detail;
  EXPECT_THAT(lands.detail, HasSubstr("log 2"));
}

TEST(GraspOutcome, HoldsAtACrossingWithTheJawsOnTheLogBelow) {
  // Taken right at the crossing: the jaws stand on the lower log and close along its top, under
  // the upper log's widest point.
  const Log lower = LogAt(1, {1.2, 0.0, 0.025}, 0.0, 0.0, 0.025, 0.7);
  const Log upper = LogAt(2, {1.2, 0.0, 0.07}, 0.5 * kPi, 0.0, 0.02, 0.6);
  const std::vector<Log> pile = {lower, upper};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.07}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kHeld) << out.detail;
  EXPECT_EQ(out.log_id, 2);
  EXPECT_GT(out.rest_lift, 0.02);
  EXPECT_GT(out.tip_depth, 0.25 * 0.02);
}

TEST(GraspOutcome, JawsLandOnAThickerLogBeneath) {
  // A thin log lying across a thick one beside its middle: the jaws stand on the thick log too
  // high to close under the thin one.
  const Log thick = LogAt(1, {1.2 + 0.05, 0.0, 0.04}, 0.5 * kPi, 0.0, 0.04, 0.8);
  const Log thin = LogAt(2, {1.2, 0.0, 0.015}, 0.5 * kPi, 0.0, 0.015, 0.5);
  const std::vector<Log> pile = {thick, thin};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.015}, 0.06), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kJawsOnOtherLog) << out.detail;
  EXPECT_EQ(out.log_id, 2);
  EXPECT_THAT(out.detail, HasSubstr("land on log 1"));
}

TEST(GraspOutcome, JawsLandOnALogInTheirWayDown) {
  // A log across the grapple's closing plane just above the jaws' pivots: coming down, the
  // grapple lands on it.
  const std::vector<Log> pile = {FloorLog(1), LogAt(2, {1.2, 0.0, 0.12}, 0.0, 0.0, 0.02, 0.5)};
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kJawsOnOtherLog) << out.detail;
  EXPECT_THAT(out.detail, HasSubstr("land on log 2"));
}

TEST(GraspOutcome, TooHigh) {
  const std::vector<Log> pile = {FloorLog()};
  // 0.1 m above the axis, the closed tips stay 50 mm above it.
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.0, 0.12}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kTooHigh);
  EXPECT_LT(out.tip_depth, 0.0);
  EXPECT_FALSE(out.clamps());
}

TEST(GraspOutcome, NotClosed) {
  const std::vector<Log> pile = {FloorLog()};
  GrappleState grapple = Closing({1.2, 0.0, 0.02});
  grapple.closed_opening = 0.06;
  const GraspOutcome out = EvaluateGrasp(pile, grapple, Grapple());
  EXPECT_EQ(out.reason, GraspReason::kNotClosed);
  grapple.closed_opening = 0.041;  // stopped on the log
  EXPECT_EQ(EvaluateGrasp(pile, grapple, Grapple()).reason, GraspReason::kHeld);
}

/// An 80 mm log, 0.9 m long (3.6 kg), on the floor along W y at x = 1.2 m.
Log HeavyLog(int id = 1) { return LogAt(id, {1.2, 0.0, 0.04}, 0.5 * kPi, 0.0, 0.04, 0.9); }

TEST(GraspOutcome, PinnedUnderAnotherLog) {
  // The light log taken 0.15 m off its centre holds alone; the heavy log lying across its other
  // end, 0.4 m from the jaws, tips it out.
  const Log target = FloorLog(1);
  const Log across = LogAt(2, {1.2, 0.25, 0.02 + 0.02 + 0.04}, 0.0, 0.0, 0.04, 0.9);
  ASSERT_TRUE(LiesOn(across, target, GraspRules{}).has_value());
  EXPECT_NEAR(*LiesOn(across, target, GraspRules{}), 0.25, 1e-6);
  EXPECT_EQ(EvaluateGrasp({target}, Closing({1.2, -0.15, 0.02}), Grapple()).reason,
            GraspReason::kHeld);
  const GraspOutcome out = EvaluateGrasp({target, across}, Closing({1.2, -0.15, 0.02}), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kPinned) << out.detail;
  EXPECT_THAT(out.detail, HasSubstr("log 2 lies on it"));
  EXPECT_GT(out.load_moment, GraspRules{}.hold_moment);
  EXPECT_TRUE(out.clamps());
  // Taken near the contact instead, the same log's weight is no lever: held.
  EXPECT_EQ(EvaluateGrasp({target, across}, Closing({1.2, 0.15, 0.02}), Grapple()).reason,
            GraspReason::kHeld);
  // A log touching its side on the floor, end on, does not lie on it.
  const Log far_along = LogAt(3, {1.2 + 0.29, 0.25, 0.02}, 0.0, 0.0, 0.02, 0.5);
  EXPECT_LT(CapsuleGap(target, far_along), 0.002);
  EXPECT_FALSE(LiesOn(far_along, target, GraspRules{}).has_value());
}

TEST(GraspOutcome, SlipsWhenHeldFarFromItsCentre) {
  // 3.6 kg: 0.15 m off the centre is 5.3 N·m (held), 0.2 m is 7.1 N·m (slips, 6 N·m hold).
  const std::vector<Log> pile = {HeavyLog()};
  const GraspOutcome held = EvaluateGrasp(pile, Closing({1.2, 0.15, 0.04}, 0.11), Grapple());
  EXPECT_EQ(held.reason, GraspReason::kHeld) << held.detail;
  EXPECT_NEAR(held.load_moment, LogMass(pile[0], 800.0) * 9.81 * 0.15, 1e-9);
  const GraspOutcome out = EvaluateGrasp(pile, Closing({1.2, 0.2, 0.04}, 0.11), Grapple());
  EXPECT_EQ(out.reason, GraspReason::kSlip) << out.detail;
  EXPECT_NEAR(out.axial_offset, 0.2, 1e-9);
  EXPECT_TRUE(out.clamps());
  // The light log holds anywhere along it.
  EXPECT_EQ(EvaluateGrasp({FloorLog()}, Closing({1.2, 0.29, 0.02}), Grapple()).reason,
            GraspReason::kHeld);
}

TEST(GraspOutcome, RefusesBadInput) {
  const std::vector<Log> pile = {FloorLog()};
  EXPECT_THAT(
      [&] {
        EvaluateGrasp(pile, Closing({NAN, 0.0, 0.02}), Grapple());
      },
      ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("grapple position")));
  EXPECT_THAT(
      [&] {
        EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}, 0.5), Grapple());
      },
      ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("opening of 0.5")));
  GraspRules rules;
  rules.max_angle = 2.0;
  EXPECT_THAT(
      [&] {
        EvaluateGrasp(pile, Closing({1.2, 0.0, 0.02}), Grapple(), rules);
      },
      ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("max_angle")));
}

TEST(GraspOutcome, ReasonsHaveNames) {
  EXPECT_EQ(GraspReasonName(GraspReason::kHeld), "held");
  EXPECT_EQ(GraspReasonName(GraspReason::kJawsOnOtherLog), "jaws_on_other_log");
  EXPECT_EQ(ReleasePlaceName(ReleasePlace::kRim), "rim");
  for (int i = 0; i < kNumGraspReasons; ++i) {
    EXPECT_NE(GraspReasonName(static_cast<GraspReason>(i)), "unknown");
  }
}

Container ShippedContainer() {
  Container box;
  box.X_WB.translation() = Eigen::Vector3d(0.15, 1.30, 0.0);
  box.length = 1.0;
  box.width = 0.4;
  return box;
}

TEST(ReleaseOutcome, FootprintInsideTheWalls) {
  const Container box = ShippedContainer();
  // Inner 0.976 × 0.376 m.
  EXPECT_TRUE(FootprintInContainer({0.15, 1.30, 0.5}, 0.0, 0.9, 0.04, box));
  EXPECT_FALSE(FootprintInContainer({0.15, 1.30, 0.5}, 0.0, 0.98, 0.02, box));
  EXPECT_FALSE(FootprintInContainer({0.15, 1.30, 0.5}, 0.5 * kPi, 0.6, 0.02, box));
  EXPECT_FALSE(FootprintInContainer({0.15, 1.30 + 0.17, 0.5}, 0.0, 0.6, 0.02, box));
  EXPECT_TRUE(FootprintInContainer({0.15, 1.30 + 0.16, 0.5}, 0.0, 0.6, 0.02, box));
  // The container turned by 90°: the same log across W x no longer fits.
  Container turned = box;
  turned.X_WB.linear() = Eigen::AngleAxisd(0.5 * kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_FALSE(FootprintInContainer({0.15, 1.30, 0.5}, 0.0, 0.6, 0.02, turned));
  EXPECT_TRUE(FootprintInContainer({0.15, 1.30, 0.5}, 0.5 * kPi, 0.6, 0.02, turned));
}

TEST(ReleaseOutcome, LandsInTheContainerAndStacks) {
  const Container box = ShippedContainer();
  // Released 0.1 m up, held a little tilted: it lands level on the container's floor.
  const Log held = LogAt(3, {0.15, 1.30, 0.10}, 0.02, 0.05, 0.03, 0.7);
  const ReleaseOutcome first = EvaluateRelease(held, box, {}, {});
  EXPECT_TRUE(first.in_container());
  EXPECT_NEAR(first.log.p_W().z(), box.wall + 0.03, 1e-9);
  EXPECT_NEAR(first.log.axis_W().z(), 0.0, 1e-12);
  EXPECT_EQ(first.log.id, 3);
  const ReleaseOutcome second = EvaluateRelease(held, box, {first.log}, {});
  EXPECT_TRUE(second.in_container());
  EXPECT_NEAR(second.log.p_W().z(), first.log.p_W().z() + 0.06, 1e-6);
}

TEST(ReleaseOutcome, OnTheRimOrOnTheFloor) {
  const Container box = ShippedContainer();
  const Log across = LogAt(4, {0.15, 1.30, 0.10}, 0.5 * kPi, 0.0, 0.02, 0.6);
  const ReleaseOutcome rim = EvaluateRelease(across, box, {}, {});
  EXPECT_EQ(rim.place, ReleasePlace::kRim);
  EXPECT_FALSE(rim.in_container());
  EXPECT_NEAR(rim.log.p_W().z(), box.height + 0.02, 1e-9);
  const Log away = LogAt(4, {1.0, 0.5, 0.30}, 0.3, 0.0, 0.02, 0.6);
  const ReleaseOutcome floor = EvaluateRelease(away, box, {}, {});
  EXPECT_EQ(floor.place, ReleasePlace::kFloor);
  EXPECT_NEAR(floor.log.p_W().z(), 0.02, 1e-9);
  // Onto a log already on the floor.
  const Log below = LogAt(1, {1.0, 0.5, 0.03}, 0.3 + 0.5 * kPi, 0.0, 0.03, 0.6);
  const ReleaseOutcome stacked = EvaluateRelease(away, box, {}, {below});
  EXPECT_NEAR(stacked.log.p_W().z(), 0.06 + 0.02, 1e-6);
}

}  // namespace
}  // namespace cranepick::sim
