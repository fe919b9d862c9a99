#include "kinematics/crane_model.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "common/angles.h"

namespace cranepick::kinematics {

namespace {

bool IsPrismatic(int joint) { return joint == static_cast<int>(Joint::kTelescope); }

std::string Format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

CraneGeometry ParseGeometry(const ConfigNode& node) {
  node.ExpectOnlyKeys(
      {"column_height_m", "boom_pivot_offset_m", "boom_length_m", "jib_length_m", "hang_length_m"});
  CraneGeometry geometry;
  geometry.column_height = node.Positive("column_height_m");
  geometry.boom_pivot_offset = node.NumberIn("boom_pivot_offset_m", 0.0, 10.0);
  geometry.boom_length = node.Positive("boom_length_m");
  geometry.jib_length = node.Positive("jib_length_m");
  geometry.hang_length = node.Positive("hang_length_m");
  return geometry;
}

JointLimits ParseJoint(const ConfigNode& node, int joint) {
  JointLimits limits;
  if (IsPrismatic(joint)) {
    node.ExpectOnlyKeys({"min_m", "max_m", "max_rate_m_s"});
    limits.min = node.Number("min_m");
    limits.max = node.Number("max_m");
    limits.max_rate = node.Positive("max_rate_m_s");
  } else {
    node.ExpectOnlyKeys({"min_deg", "max_deg", "max_rate_deg_s"});
    limits.min = node.Degrees("min_deg");
    limits.max = node.Degrees("max_deg");
    limits.max_rate = Radians(node.Positive("max_rate_deg_s"));
    if (limits.min < -std::numbers::pi || limits.max > std::numbers::pi) {
      node.Fail("min_deg", "revolute joint limits must lie in [-180, 180] degrees");
    }
  }
  const char* max_key = IsPrismatic(joint) ? "max_m" : "max_deg";
  if (!(limits.max > limits.min)) {
    node.Fail(max_key, "must be greater than the lower limit");
  }
  return limits;
}

GrappleGeometry ParseGrapple(const ConfigNode& node) {
  node.ExpectOnlyKeys({"min_opening_m", "max_opening_m", "max_rate_m_s", "pivot_height_m",
                       "pivot_spacing_m", "jaw_length_m", "plate_width_m", "jaw_thickness_m"});
  GrappleGeometry grapple;
  grapple.min_opening = node.NumberIn("min_opening_m", 0.0, 10.0);
  grapple.max_opening = node.Positive("max_opening_m");
  grapple.max_rate = node.Positive("max_rate_m_s");
  grapple.pivot_height = node.Number("pivot_height_m");
  grapple.pivot_spacing = node.NumberIn("pivot_spacing_m", 0.0, 10.0);
  grapple.jaw_length = node.Positive("jaw_length_m");
  grapple.plate_width = node.Positive("plate_width_m");
  grapple.jaw_thickness = node.Positive("jaw_thickness_m");
  if (!(grapple.max_opening > grapple.min_opening)) {
    node.Fail("max_opening_m", "must be greater than min_opening_m");
  }
  for (const double opening : {grapple.min_opening, grapple.max_opening}) {
    if (std::abs(opening - grapple.pivot_spacing) / 2.0 > grapple.jaw_length) {
      node.Fail("jaw_length_m", "jaws of " + Format(grapple.jaw_length) +
                                    " m cannot reach an opening of " + Format(opening) + " m");
    }
  }
  return grapple;
}

CylinderMap ParseCylinder(const ConfigNode& node, const JointLimits& limits) {
  node.ExpectOnlyKeys({"parent_anchor_m", "child_anchor_m", "closed_length_m", "stroke_m"});
  const auto a = node.Numbers("parent_anchor_m", 2);
  const auto b = node.Numbers("child_anchor_m", 2);
  CylinderMap map(Eigen::Vector2d(a[0], a[1]), Eigen::Vector2d(b[0], b[1]),
                  node.Positive("closed_length_m"), node.Positive("stroke_m"), limits.min,
                  limits.max);
  if (const std::string problem = map.Validate(); !problem.empty()) {
    node.Fail("(geometry)", problem);
  }
  return map;
}

IkSettings ParseIk(const ConfigNode& node, const std::array<JointLimits, kNumJoints>& limits) {
  node.ExpectOnlyKeys({"position_tolerance_mm", "yaw_tolerance_deg", "max_attempts",
                       "default_budget_ms", "redundancy_weights"});
  IkSettings ik;
  ik.position_tolerance = node.NumberIn("position_tolerance_mm", 1e-6, 100.0) / 1000.0;
  ik.yaw_tolerance = Radians(node.NumberIn("yaw_tolerance_deg", 1e-6, 10.0));
  ik.max_attempts = node.Integer("max_attempts", 1, 1000);
  ik.default_budget = node.NumberIn("default_budget_ms", 0.01, 60000.0) / 1000.0;
  const ConfigNode weights = node.Child("redundancy_weights");
  weights.ExpectOnlyKeys({kCraneAxisNames[0], kCraneAxisNames[1], kCraneAxisNames[2],
                          kCraneAxisNames[3], kCraneAxisNames[4]});
  for (int i = 0; i < kNumJoints; ++i) {
    // Relative weights; dividing by the range squared makes them independent of joint units.
    const double range = limits[i].max - limits[i].min;
    ik.redundancy_weights[i] = weights.Positive(kCraneAxisNames[i]) / (range * range);
  }
  return ik;
}

}  // namespace

std::string_view JointName(Joint joint) {
  if (joint == Joint::kGrapple) throw std::out_of_range("the grapple is no joint of the crane");
  return CraneAxisName(static_cast<int>(joint));
}

JointVector CraneModel::LowerLimits() const {
  JointVector q;
  for (int i = 0; i < kNumJoints; ++i) q[i] = limits[i].min;
  return q;
}

JointVector CraneModel::UpperLimits() const {
  JointVector q;
  for (int i = 0; i < kNumJoints; ++i) q[i] = limits[i].max;
  return q;
}

bool CraneModel::WithinLimits(const JointVector& q, double slack) const {
  for (int i = 0; i < kNumJoints; ++i) {
    if (!(q[i] >= limits[i].min - slack && q[i] <= limits[i].max + slack)) return false;
  }
  return true;
}

JointVector CraneModel::RandomConfiguration(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  JointVector q;
  for (int i = 0; i < kNumJoints; ++i)
    q[i] = limits[i].min + unit(rng) * (limits[i].max - limits[i].min);
  return q;
}

double CraneModel::NormalisedDistance(const JointVector& a, const JointVector& b) const {
  double sum = 0.0;
  for (int i = 0; i < kNumJoints; ++i) {
    const double d = (a[i] - b[i]) / (limits[i].max - limits[i].min);
    sum += d * d;
  }
  return std::sqrt(sum);
}

CraneModel ParseCraneModel(const ConfigNode& root) {
  // `hydraulics` belongs to the PLC emulator (plc/emulator/emulator_config.h).
  root.ExpectOnlyKeys({"name", "geometry", "joints", "grapple", "cylinders", "ik", "hydraulics"});
  CraneModel model;
  model.name = root.String("name");
  model.geometry = ParseGeometry(root.Child("geometry"));

  const ConfigNode joints = root.Child("joints");
  joints.ExpectOnlyKeys({kCraneAxisNames[0], kCraneAxisNames[1], kCraneAxisNames[2],
                         kCraneAxisNames[3], kCraneAxisNames[4]});
  for (int i = 0; i < kNumJoints; ++i) {
    model.limits[i] = ParseJoint(joints.Child(kCraneAxisNames[i]), i);
  }
  model.grapple = ParseGrapple(root.Child("grapple"));

  const ConfigNode cylinders = root.Child("cylinders");
  cylinders.ExpectOnlyKeys({"boom", "jib"});
  model.boom_cylinder = ParseCylinder(cylinders.Child("boom"), model.limit(Joint::kBoom));
  model.jib_cylinder = ParseCylinder(cylinders.Child("jib"), model.limit(Joint::kJib));
  model.ik = ParseIk(root.Child("ik"), model.limits);
  return model;
}

CraneModel LoadCraneModel(const std::filesystem::path& file) {
  return ParseCraneModel(ConfigNode::LoadFile(file));
}

}  // namespace cranepick::kinematics
