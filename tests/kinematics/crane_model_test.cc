#include "kinematics/crane_model.h"

#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/kinematics/kinematics_test_support.h"

namespace cranepick::kinematics {
namespace {

using ::testing::AllOf;
using testing::DefaultCrane;
using testing::EditedCraneYaml;
using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

/// The ConfigError message of loading an edited crane.yaml from a real file.
std::string LoadError(const std::string& from, const std::string& to) {
  const cranepick::testing::ScratchFile file("crane.yaml", EditedCraneYaml(from, to));
  try {
    LoadCraneModel(file.path());
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), file.path().string());
    return e.what();
  }
  return "(loaded without error)";
}

TEST(CraneModel, LoadsTheShippedCraneInSiUnits) {
  const CraneModel model = DefaultCrane();
  EXPECT_EQ(model.name, "cranepick-1to5");
  EXPECT_DOUBLE_EQ(model.geometry.boom_length, 0.80);
  EXPECT_NEAR(model.limit(Joint::kBoom).min, -10.0 * kDeg, 1e-12);
  EXPECT_NEAR(model.limit(Joint::kBoom).max, 65.0 * kDeg, 1e-12);
  EXPECT_NEAR(model.limit(Joint::kSlew).max_rate, 25.0 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(model.limit(Joint::kTelescope).max, 0.40);
  EXPECT_DOUBLE_EQ(model.ik.position_tolerance, 0.0005);
  EXPECT_EQ(JointName(Joint::kTelescope), "telescope");
  // Reach of roughly 1.5 to 2 m: the fully stretched horizontal reach.
  const double reach = model.geometry.boom_pivot_offset + model.geometry.boom_length +
                       model.geometry.jib_length + model.limit(Joint::kTelescope).max;
  EXPECT_GT(reach, 1.5);
  EXPECT_LT(reach, 2.0);
}

TEST(CraneModel, WithinLimitsChecksEveryJoint) {
  const CraneModel model = DefaultCrane();
  JointVector q = JointVector::Zero();
  EXPECT_TRUE(model.WithinLimits(q));
  q[static_cast<int>(Joint::kTelescope)] = -0.01;
  EXPECT_FALSE(model.WithinLimits(q));
  EXPECT_TRUE(model.WithinLimits(q, 0.02));
}

TEST(CraneModel, ErrorsNameFileKeyAndProblem) {
  EXPECT_THAT(LoadError("boom:      {min_deg: -10,  max_deg: 65,",
                        "boom:      {min_deg: 70,  max_deg: 65,"),
              AllOf(HasSubstr("joints.boom.max_deg"), HasSubstr("greater than the lower limit")));
  EXPECT_THAT(LoadError("boom_length_m: 0.80", "boom_length_m: -0.80"),
              AllOf(HasSubstr("geometry.boom_length_m"), HasSubstr("must be positive")));
  EXPECT_THAT(LoadError("jib_length_m: 0.55", "jib_lenght_m: 0.55"),
              AllOf(HasSubstr("geometry.jib_lenght_m"), HasSubstr("not a known key")));
  EXPECT_THAT(LoadError("telescope: {min_m: 0.0,", "telescope: {min_m: abc,"),
              AllOf(HasSubstr("joints.telescope.min_m"), HasSubstr("must be a number")));
  EXPECT_THAT(LoadError("rotator:   {min_deg: -180,", "rotator:   {min_deg: -200,"),
              AllOf(HasSubstr("joints.rotator.min_deg"), HasSubstr("[-180, 180]")));
  EXPECT_THAT(LoadError("jaw_length_m: 0.14", "jaw_length_m: 0.05"),
              AllOf(HasSubstr("grapple.jaw_length_m"), HasSubstr("cannot reach")));
  EXPECT_THAT(LoadError("name: cranepick-1to5\n", ""),
              AllOf(HasSubstr("name"), HasSubstr("is missing")));
  EXPECT_THAT(LoadError("max_attempts: 12", "max_attempts: 0"),
              AllOf(HasSubstr("ik.max_attempts"), HasSubstr("[1, 1000]")));
}

TEST(CraneModel, RejectsCylindersThatCannotDriveTheirJointRange) {
  // A stroke too short for the boom's range of motion.
  EXPECT_THAT(LoadError("closed_length_m: 0.32\n    stroke_m: 0.30",
                        "closed_length_m: 0.32\n    stroke_m: 0.20"),
              AllOf(HasSubstr("cylinders.boom"), HasSubstr("outside the cylinder's")));
  // A jib range that drives its cylinder through dead centre.
  EXPECT_THAT(
      LoadError("jib:       {min_deg: -115, max_deg: 0,", "jib:       {min_deg: -179, max_deg: 0,"),
      AllOf(HasSubstr("cylinders.jib"), HasSubstr("dead centre")));
}

}  // namespace
}  // namespace cranepick::kinematics
