#include "kinematics/ik_solver.h"

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlopt.hpp>

namespace cranepick::kinematics {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kSlew = static_cast<int>(Joint::kSlew);
constexpr int kRotator = static_cast<int>(Joint::kRotator);
constexpr std::size_t kN = kNumJoints;
// Yaw residuals are scaled by this length so that position and yaw weigh alike in least squares.
constexpr double kYawLength = 1.0;  // m per rad
// Inner tolerances sit well below the acceptance tolerances of IkSettings.
constexpr double kConstraintTolerance = 1e-9;
constexpr int kMaxEvaluationsPerRun = 200;

struct Problem {
  const CraneModel* model = nullptr;
  const IkTarget* target = nullptr;
  JointVector seed;
  JointVector weights;
  int evaluations = 0;
};

JointVector ToJoints(const double* x) { return Eigen::Map<const JointVector>(x); }

/// Σ wᵢ(qᵢ − seedᵢ)²: stay close to the seed.
double SeedDistance(unsigned /*n*/, const double* x, double* grad, void* data) {
  const auto& problem = *static_cast<const Problem*>(data);
  const JointVector delta = ToJoints(x) - problem.seed;
  if (grad != nullptr) {
    Eigen::Map<JointVector> gradient(grad);
    gradient = 2.0 * problem.weights.cwiseProduct(delta);
  }
  return delta.dot(problem.weights.cwiseProduct(delta));
}

/// The four task equations: p_WG(q) − p_target = 0 and yaw(q) − yaw_target = 0 (mod π).
void TaskResidual(unsigned /*m*/, double* result, unsigned /*n*/, const double* x, double* grad,
                  void* data) {
  auto& problem = *static_cast<Problem*>(data);
  ++problem.evaluations;
  TaskJacobian jacobian;
  const GrapplePose pose = ComputeGrapplePoseAndJacobian(*problem.model, ToJoints(x), &jacobian);
  const Eigen::Vector3d error = pose.p_WG - problem.target->p_WG;
  result[0] = error.x();
  result[1] = error.y();
  result[2] = error.z();
  result[3] = GraspYawDifference(pose.yaw, problem.target->yaw);
  if (grad != nullptr) {
    // NLopt wants ∂resultᵢ/∂xⱼ at grad[i·n + j]: row-major.
    Eigen::Map<Eigen::Matrix<double, 4, kNumJoints, Eigen::RowMajor>> gradient(grad);
    gradient = jacobian;
  }
}

/// ½‖(p error, kYawLength·yaw error)‖²: for the nearest reachable point.
double TaskLeastSquares(unsigned n, const double* x, double* grad, void* data) {
  std::array<double, 4> residual{};
  std::array<double, 4 * kN> jacobian{};
  TaskResidual(4, residual.data(), n, x, grad != nullptr ? jacobian.data() : nullptr, data);
  residual[3] *= kYawLength;
  if (grad != nullptr) {
    for (std::size_t j = 0; j < kN; ++j) {
      grad[j] = residual[0] * jacobian[j] + residual[1] * jacobian[kN + j] +
                residual[2] * jacobian[2 * kN + j] +
                kYawLength * residual[3] * jacobian[3 * kN + j];
    }
  }
  return 0.5 * (residual[0] * residual[0] + residual[1] * residual[1] + residual[2] * residual[2] +
                residual[3] * residual[3]);
}

void Check(double value, const char* field) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument(std::string("IK input ") + field + " is not finite (" +
                                std::to_string(value) + ")");
  }
}

/// Of the angles `angle + k·period`, the one inside `limits` nearest `near`; `near` clamped
/// when none is inside.
double NearestEquivalent(double angle, double period, double near, const JointLimits& limits) {
  const double k = std::round((near - angle) / period);
  double best = limits.Clamp(near);
  double best_distance = std::numeric_limits<double>::infinity();
  for (int dk = -2; dk <= 2; ++dk) {
    const double candidate = angle + (k + dk) * period;
    if (limits.Contains(candidate) && std::abs(candidate - near) < best_distance) {
      best = candidate;
      best_distance = std::abs(candidate - near);
    }
  }
  return best;
}

/// Turns slew and rotator of a start towards the target, where the decoupled geometry says
/// they must end up: the remaining search is then in boom, jib and telescope.
JointVector AimStart(const CraneModel& model, const IkTarget& target, JointVector start) {
  const double bearing = std::atan2(target.p_WG.y(), target.p_WG.x());
  start[kSlew] =
      NearestEquivalent(bearing, 2.0 * std::numbers::pi, start[kSlew], model.limit(Joint::kSlew));
  start[kRotator] = NearestEquivalent(target.yaw - start[kSlew], std::numbers::pi, start[kRotator],
                                      model.limit(Joint::kRotator));
  return start;
}

struct Evaluation {
  double position_error = 0.0;
  double yaw_error = 0.0;
};

Evaluation Evaluate(const CraneModel& model, const IkTarget& target, const JointVector& q) {
  const GrapplePose pose = ComputeGrapplePose(model, q);
  return {(pose.p_WG - target.p_WG).norm(), std::abs(GraspYawDifference(pose.yaw, target.yaw))};
}

bool Accepted(const IkSettings& settings, const Evaluation& e) {
  return e.position_error <= settings.position_tolerance && e.yaw_error <= settings.yaw_tolerance;
}

/// Runs one NLopt optimisation from `x` (updated in place) until convergence, the evaluation
/// cap or the deadline. NLopt's failures are expected outcomes here (an infeasible start, a
/// round-off stop): the caller judges the result by its residual.
void RunOptimizer(nlopt::opt& optimizer, std::vector<double>& x, Clock::time_point deadline) {
  const double remaining = std::chrono::duration<double>(deadline - Clock::now()).count();
  if (remaining <= 0.0) return;
  optimizer.set_maxtime(remaining);
  double value = 0.0;
  try {
    optimizer.optimize(x, value);
  } catch (const nlopt::roundoff_limited&) {
  } catch (const nlopt::forced_stop&) {
  } catch (const std::runtime_error&) {
  }
}

}  // namespace

std::string_view IkStatusName(IkStatus status) {
  switch (status) {
    case IkStatus::kSolved:
      return "solved";
    case IkStatus::kUnreachable:
      return "unreachable";
    case IkStatus::kTimedOut:
      return "timed_out";
  }
  return "unknown";
}

IkSolver::IkSolver(CraneModel model) : model_(std::move(model)) {}

IkResult IkSolver::Solve(const IkTarget& target, const JointVector& seed) const {
  return Solve(target, seed,
               std::chrono::duration_cast<std::chrono::nanoseconds>(
                   std::chrono::duration<double>(model_.ik.default_budget)));
}

IkResult IkSolver::Solve(const IkTarget& target, const JointVector& seed,
                         std::chrono::nanoseconds budget) const {
  Check(target.p_WG.x(), "target.position.x");
  Check(target.p_WG.y(), "target.position.y");
  Check(target.p_WG.z(), "target.position.z");
  Check(target.yaw, "target.yaw");
  for (int i = 0; i < kNumJoints; ++i) {
    Check(seed[i], ("seed." + std::string(JointName(i))).c_str());
  }
  if (budget.count() <= 0) {
    throw std::invalid_argument("IK budget must be positive (got " +
                                std::to_string(budget.count()) + " ns)");
  }
  const Clock::time_point deadline = Clock::now() + budget;
  const IkSettings& settings = model_.ik;
  const JointVector lower = model_.LowerLimits();
  const JointVector upper = model_.UpperLimits();
  const JointVector seed_in_limits = seed.cwiseMax(lower).cwiseMin(upper);

  Problem problem;
  problem.model = &model_;
  problem.target = &target;
  problem.seed = seed_in_limits;
  problem.weights = settings.redundancy_weights;

  const std::vector<double> lower_bounds(lower.data(), lower.data() + kN);
  const std::vector<double> upper_bounds(upper.data(), upper.data() + kN);
  const std::vector<double> tolerances(4, kConstraintTolerance);

  nlopt::opt constrained(nlopt::LD_SLSQP, kN);
  constrained.set_lower_bounds(lower_bounds);
  constrained.set_upper_bounds(upper_bounds);
  constrained.set_min_objective(SeedDistance, &problem);
  constrained.add_equality_mconstraint(TaskResidual, &problem, tolerances);
  constrained.set_xtol_abs(1e-10);
  constrained.set_maxeval(kMaxEvaluationsPerRun);

  nlopt::opt least_squares(nlopt::LD_LBFGS, kN);
  least_squares.set_lower_bounds(lower_bounds);
  least_squares.set_upper_bounds(upper_bounds);
  least_squares.set_min_objective(TaskLeastSquares, &problem);
  least_squares.set_ftol_abs(1e-16);
  least_squares.set_xtol_abs(1e-12);
  least_squares.set_maxeval(kMaxEvaluationsPerRun);

  // Restarts are pseudo-random but reproducible: the same call gives the same answer.
  std::mt19937_64 rng(0x63726e70);  // "crnp"

  IkResult result;
  result.q = seed_in_limits;
  result.position_error = std::numeric_limits<double>::infinity();
  result.yaw_error = std::numeric_limits<double>::infinity();
  const auto keep = [&](const JointVector& q, const Evaluation& e) {
    result.q = q;
    result.position_error = e.position_error;
    result.yaw_error = e.yaw_error;
  };
  // Keeps q when it is accepted or nearer the target than anything before; true when accepted.
  const auto consider = [&](const JointVector& q) {
    const Evaluation e = Evaluate(model_, target, q);
    const bool accepted = Accepted(settings, e);
    if (accepted || e.position_error + kYawLength * e.yaw_error <
                        result.position_error + kYawLength * result.yaw_error) {
      keep(q, e);
    }
    return accepted;
  };

  std::vector<double> x(kN);
  while (result.attempts < settings.max_attempts && Clock::now() < deadline) {
    const JointVector start = AimStart(
        model_, target, result.attempts == 0 ? seed_in_limits : model_.RandomConfiguration(rng));
    ++result.attempts;

    Eigen::Map<JointVector> start_x(x.data());
    start_x = start;
    RunOptimizer(constrained, x, deadline);
    if (consider(ToJoints(x.data()))) {
      result.status = IkStatus::kSolved;
      break;
    }
    // SLSQP could not meet the equations from here: find the nearest reachable point, and when
    // it is on target let SLSQP take it back towards the seed from there.
    RunOptimizer(least_squares, x, deadline);
    if (consider(ToJoints(x.data()))) {
      RunOptimizer(constrained, x, deadline);
      const JointVector q_polished = ToJoints(x.data());
      const Evaluation e = Evaluate(model_, target, q_polished);
      if (Accepted(settings, e)) keep(q_polished, e);
      result.status = IkStatus::kSolved;
      break;
    }
  }
  if (result.status != IkStatus::kSolved) {
    result.status =
        result.attempts >= settings.max_attempts ? IkStatus::kUnreachable : IkStatus::kTimedOut;
  }
  result.evaluations = problem.evaluations;
  return result;
}

}  // namespace cranepick::kinematics
