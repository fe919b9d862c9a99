#pragma once

/// @file
/// Task-space paths between the sequencer's waypoints, solved point by point with the IK and
/// timed so that the PLC's ramp can follow them.
///
/// Why task space. The PLC ramps every joint on its own at its rate limit, so a joint-space move
/// between two waypoints at the safe height would let the boom and the jib arrive at different
/// times and G sag below that height on the way. The planner therefore interpolates G itself,
/// linearly in cylindrical coordinates about the slew axis (radius, bearing, height) and in yaw,
/// and solves every point with the IK seeded by the previous point's solution. A sideways move
/// between two points at the same height stays at that height (an arc around the crane, as an
/// operator would slew, never through the column); a move with fixed radius and bearing is a
/// vertical line. Points are at most `path_step` apart; each step gets the time its slowest joint
/// needs at `speed_fraction` of its rate limit, so the streamed setpoints never outrun the PLC's
/// ramp and the reference follows the path.
///
/// Yaw. The IK treats yaw modulo π (the two jaws are alike), but a held log turns physically:
/// the planner tracks the physical yaw slew + rotator continuously, and rejects a path on which
/// the IK would flip the rotator by π or jump in joint space.

#include <optional>
#include <string>
#include <vector>

#include "kinematics/ik_solver.h"
#include "kinematics/waypoints.h"
#include "sequencer/config.h"

namespace cranepick::sequencer {

/// One stretch of motion to a waypoint.
struct MotionSegment {
  std::string name;  ///< the waypoint's name ("above_pick", "park", ...)
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();  ///< G at the end, m
  double yaw = 0.0;      ///< physical yaw (slew + rotator) at the end, rad, not wrapped
  double opening = 0.0;  ///< grapple opening commanded during the segment, m
  kinematics::GrappleCommand grapple = kinematics::GrappleCommand::kHold;
  bool holding = false;  ///< a log may be between the jaws: the opening is not waited for
  /// The joint configuration to end in exactly (park); the seeds blend towards it.
  std::optional<kinematics::JointVector> end_configuration;
};

/// A point of a solved path: configuration and the PLC time since the segment's start.
struct PathPoint {
  kinematics::JointVector q = kinematics::JointVector::Zero();
  double t = 0.0;  ///< s
};

struct PlannedSegment {
  MotionSegment segment;
  /// The start configuration first, then one point per step; one point when G does not move.
  std::vector<PathPoint> points;
  double duration = 0.0;          ///< motion time of the joints, PLC s
  double grapple_duration = 0.0;  ///< time of the grapple's ramp to `opening`, PLC s
  const kinematics::JointVector& end() const { return points.back().q; }
};

struct PlannedMotion {
  std::vector<PlannedSegment> segments;
  std::string failure;  ///< empty when every point solved; else which point failed and why
  bool ok() const { return failure.empty(); }
};

/// The waypoints of a pick-and-place as motion segments with physical yaws. The first waypoint's
/// yaw is reached from `yaw_now` by the smaller turn, or the other one (π away, the same grasp)
/// when `other_yaw` is set; later yaws follow by the waypoints' own differences, so a held log
/// turns by exactly the turn PlanPickAndPlace chose. Waypoints from "grip" to "release" hold.
std::vector<MotionSegment> ToMotionSegments(const std::vector<kinematics::Waypoint>& waypoints,
                                            double yaw_now, bool other_yaw);

/// The segments that bring the crane from `q_now` to `park`: straight up to the safe height if
/// G is below it, then to the park configuration. The grapple holds `opening`.
std::vector<MotionSegment> ParkSegments(const kinematics::CraneModel& model,
                                        const kinematics::CellLayout& cell,
                                        const kinematics::JointVector& q_now,
                                        const kinematics::JointVector& park, double opening,
                                        bool holding);

/// A vertical segment from `q_now` up to the safe height ("raise"), holding `opening`.
MotionSegment RaiseSegment(const kinematics::CraneModel& model, const kinematics::CellLayout& cell,
                           const kinematics::JointVector& q_now, double opening, bool holding);

/// Solves and times `segments` from `q_start` with the grapple at `opening_start`. Never throws
/// for an unreachable or discontinuous path: the result's failure says where and why.
PlannedMotion PlanMotion(const kinematics::IkSolver& solver, const MotionSettings& settings,
                         const kinematics::JointVector& q_start, double opening_start,
                         const std::vector<MotionSegment>& segments);

}  // namespace cranepick::sequencer
