#pragma once

/// @file
/// Inverse kinematics of the crane: joint configuration for a grapple-centre position and yaw.

#include <chrono>
#include <string_view>

#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"

namespace cranepick::kinematics {

/// What the IK should reach: grapple centre in W (m) and yaw of the closing direction (rad).
/// The grapple is symmetric, so yaw and yaw + π are the same target.
struct IkTarget {
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();
  double yaw = 0.0;
};

enum class IkStatus {
  kSolved,       ///< within the position and yaw tolerances, inside the joint limits
  kUnreachable,  ///< every starting point ended outside the tolerances: not in the workspace
  kTimedOut,     ///< the budget ran out before the solver could tell
};
std::string_view IkStatusName(IkStatus status);

struct IkResult {
  IkStatus status = IkStatus::kTimedOut;
  /// The solution when solved; otherwise the configuration nearest the target that was found.
  JointVector q = JointVector::Zero();
  double position_error = 0.0;  ///< |p_WG(q) − target|, m
  double yaw_error = 0.0;       ///< |grasp-yaw difference|, rad
  int attempts = 0;             ///< starting points tried
  int evaluations = 0;          ///< forward-kinematics evaluations
};

/// Solves the crane's position-plus-yaw IK with NLopt's SLSQP.
///
/// The crane has five joints and the task four coordinates, so one degree of freedom (boom, jib
/// and telescope share the two planar coordinates) is free. The solver resolves it by staying
/// close to the seed: it minimises Σ wᵢ(qᵢ − seedᵢ)² subject to the four task equations, with
/// the joint limits as bounds and analytic gradients. The first start is the seed with slew
/// and rotator aimed at the target; later starts are pseudo-random (deterministic) inside the
/// limits. When SLSQP cannot meet the equations from a start, a bound-constrained least-squares
/// run (L-BFGS) finds the nearest reachable point, and its residual is what an unreachable
/// result reports. Thread-safe: Solve() keeps no state between calls.
class IkSolver final {
 public:
  explicit IkSolver(CraneModel model);

  /// Solves for `target` from `seed` (the current configuration; clamped into the limits)
  /// within `budget`. Throws std::invalid_argument naming the field when an input is not
  /// finite or the budget is not positive.
  IkResult Solve(const IkTarget& target, const JointVector& seed,
                 std::chrono::nanoseconds budget) const;
  /// Same, with the model's default budget (`ik.default_budget_ms`).
  IkResult Solve(const IkTarget& target, const JointVector& seed) const;

  const CraneModel& model() const { return model_; }

 private:
  CraneModel model_;
};

}  // namespace cranepick::kinematics
