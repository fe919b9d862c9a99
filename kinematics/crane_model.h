#pragma once

/// @file
/// The crane model: geometry, joint limits and rates, grapple and cylinder geometry of the 1:5
/// forestry loader crane, loaded from `deploy/config/crane.yaml`. See docs/crane.md for the
/// drawing.

#include <array>
#include <filesystem>
#include <random>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "common/config.h"
#include "common/crane_axes.h"
#include "kinematics/cylinder_map.h"

namespace cranepick::kinematics {

/// The five actuated joints, in the order of JointVector: the crane's axes (common/crane_axes.h)
/// before the grapple, which is no joint of the kinematic chain.
using Joint = CraneAxis;
inline constexpr int kNumJoints = kNumCraneJoints;

/// Joint configuration q = (slew, boom, jib, telescope, rotator) in rad, rad, rad, m, rad.
using JointVector = Eigen::Matrix<double, kNumJoints, 1>;

/// The config key and display name of a joint ("slew", "boom", ...).
std::string_view JointName(Joint joint);
inline std::string_view JointName(int index) { return JointName(static_cast<Joint>(index)); }

/// Position range and rate limit of one joint, in joint units (rad or m, rad/s or m/s).
struct JointLimits {
  double min = 0.0;
  double max = 0.0;
  double max_rate = 0.0;

  bool Contains(double q) const { return q >= min && q <= max; }
  double Clamp(double q) const { return q < min ? min : (q > max ? max : q); }
};

/// Link geometry in the slew plane (x radial, z up), metres. W has its origin on the floor at
/// the slew axis.
struct CraneGeometry {
  double column_height = 0.0;      ///< floor to boom pivot height
  double boom_pivot_offset = 0.0;  ///< slew axis to boom pivot, radially
  double boom_length = 0.0;        ///< boom pivot to jib pivot
  double jib_length = 0.0;         ///< jib pivot to boom tip, telescope retracted
  double hang_length = 0.0;        ///< boom tip to grapple centre G, hanging plumb
};

/// Two-jaw grapple hanging below the rotator. Each jaw turns about a pivot at height
/// `pivot_height` above G, `pivot_spacing / 2` to either side of the hanging axis along the
/// closing direction; its tip lies `jaw_length` from the pivot. The opening is the tip-to-tip
/// distance along the closing direction.
struct GrappleGeometry {
  double min_opening = 0.0;
  double max_opening = 0.0;
  double max_rate = 0.0;  ///< opening rate limit, m/s
  double pivot_height = 0.0;
  double pivot_spacing = 0.0;
  double jaw_length = 0.0;
  double plate_width = 0.0;    ///< width of the jaw plates along the log, m
  double jaw_thickness = 0.0;  ///< room a jaw needs beyond the opening, across the log, m
};

/// Settings of the IK solver that belong to the crane (config section `ik`).
struct IkSettings {
  double position_tolerance = 5e-4;  ///< m; a solution is accepted within this
  double yaw_tolerance = 8.7e-4;     ///< rad (0.05°)
  int max_attempts = 12;             ///< starting points per solve (first is the seed)
  double default_budget = 5e-3;      ///< s
  /// Weight of each joint in the "stay close to the seed" objective, per joint unit squared.
  JointVector redundancy_weights = JointVector::Ones();
};

/// The whole crane model. Value type; cheap to copy.
struct CraneModel {
  std::string name;
  CraneGeometry geometry;
  std::array<JointLimits, kNumJoints> limits{};
  GrappleGeometry grapple;
  CylinderMap boom_cylinder;  ///< drives Joint::kBoom
  CylinderMap jib_cylinder;   ///< drives Joint::kJib
  IkSettings ik;

  const JointLimits& limit(Joint joint) const { return limits[static_cast<int>(joint)]; }
  JointVector LowerLimits() const;
  JointVector UpperLimits() const;
  /// True when every joint of q lies inside its limits (with `slack` in joint units).
  bool WithinLimits(const JointVector& q, double slack = 0.0) const;
  /// A configuration drawn uniformly inside the joint limits.
  JointVector RandomConfiguration(std::mt19937_64& rng) const;
  /// Euclidean distance between two configurations with each joint scaled by its range.
  double NormalisedDistance(const JointVector& a, const JointVector& b) const;
};

/// Loads and validates a crane model; throws ConfigError naming file, key and problem.
CraneModel LoadCraneModel(const std::filesystem::path& file);
/// Same, from an already parsed document (the `crane.yaml` layout).
CraneModel ParseCraneModel(const ConfigNode& root);

}  // namespace cranepick::kinematics
