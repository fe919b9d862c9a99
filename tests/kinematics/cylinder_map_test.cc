#include "kinematics/cylinder_map.h"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "tests/kinematics/kinematics_test_support.h"

namespace cranepick::kinematics {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(CylinderMap, LengthFollowsTheLawOfCosines) {
  // Anchors 0.3 m and 0.4 m from the joint, at right angles when q = 0: ℓ = 0.5 m there.
  const CylinderMap map(Eigen::Vector2d(0.0, -0.3), Eigen::Vector2d(0.4, 0.0), 0.2, 0.5,
                        -30.0 * kDeg, 60.0 * kDeg);
  EXPECT_NEAR(map.StrokeFromAngle(0.0), 0.5 - 0.2, 1e-12);
  // At q = 60° the angle between the anchors is 150°.
  const double expected = std::sqrt(0.09 + 0.16 - 2 * 0.3 * 0.4 * std::cos(150.0 * kDeg));
  EXPECT_NEAR(map.StrokeFromAngle(60.0 * kDeg), expected - 0.2, 1e-12);
  EXPECT_EQ(map.Validate(), "");
}

TEST(CylinderMap, ShippedMapsRoundTripOverTheJointRange) {
  const CraneModel model = testing::DefaultCrane();
  for (const auto& [map, joint] : {std::pair{&model.boom_cylinder, Joint::kBoom},
                                   std::pair{&model.jib_cylinder, Joint::kJib}}) {
    const JointLimits& limits = model.limit(joint);
    double previous_stroke = map->StrokeFromAngle(limits.min);
    for (int i = 0; i <= 1000; ++i) {
      const double q = limits.min + (limits.max - limits.min) * i / 1000.0;
      const double s = map->StrokeFromAngle(q);
      ASSERT_GE(s, 0.0) << JointName(joint) << " at " << q / kDeg << " deg";
      ASSERT_LE(s, map->max_stroke()) << JointName(joint) << " at " << q / kDeg << " deg";
      ASSERT_NEAR(map->AngleFromStroke(s), q, 1e-9) << JointName(joint);
      if (i > 0) {
        // One-to-one: the stroke moves the same way over the whole range.
        ASSERT_EQ(s > previous_stroke, map->StrokeAtMax() > map->StrokeAtMin());
      }
      previous_stroke = s;
    }
  }
}

TEST(CylinderMap, StrokeRateMatchesFiniteDifferences) {
  const CraneModel model = testing::DefaultCrane();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const JointLimits& limits = model.limit(Joint::kJib);
  for (int i = 0; i < 100; ++i) {
    const double q = limits.min + 0.01 + unit(rng) * (limits.max - limits.min - 0.02);
    const double h = 1e-6;
    const double numeric =
        (model.jib_cylinder.StrokeFromAngle(q + h) - model.jib_cylinder.StrokeFromAngle(q - h)) /
        (2 * h);
    EXPECT_NEAR(model.jib_cylinder.StrokeRate(q), numeric, 1e-8);
  }
}

TEST(CylinderMap, StrokeBeyondTheGeometryThrows) {
  const CraneModel model = testing::DefaultCrane();
  EXPECT_THROW(model.boom_cylinder.AngleFromStroke(5.0), std::domain_error);
  EXPECT_THROW(model.boom_cylinder.AngleFromStroke(-1.0), std::domain_error);
}

}  // namespace
}  // namespace cranepick::kinematics
