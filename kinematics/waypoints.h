#pragma once

/// @file
/// Waypoint geometry of one pick-and-place cycle, as the paper's motion sequencer builds it:
/// sideways motion only at a safe height, descent only over the pick point or the container.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "kinematics/crane_model.h"
#include "kinematics/ik_solver.h"

namespace cranepick::kinematics {

/// Where the cell's fixed things are, in W.
struct CellLayout {
  double safe_height = 0.0;  ///< G height for every sideways motion, m
  Eigen::Vector3d p_W_container = Eigen::Vector3d::Zero();  ///< container floor centre, m
  double container_yaw = 0.0;   ///< direction of the container's long axis, rad
  double release_height = 0.0;  ///< G height above the container floor at release, m
  /// The container's outside length (along its long axis), width and wall height, m.
  Eigen::Vector3d container_size = Eigen::Vector3d::Zero();
};

/// One grasp as detection reports it, in W.
struct GraspInW {
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();          ///< grasp centre, m
  double yaw = 0.0;                                        ///< closing direction, rad
  double opening = 0.0;                                    ///< optimised opening width, m
  Eigen::Vector3d p_W_centroid = Eigen::Vector3d::Zero();  ///< log's mask centroid, m
};

enum class GrappleCommand { kHold, kOpen, kClose };

/// One target of the sequence: where G goes, and what the grapple does once it is there.
struct Waypoint {
  std::string name;
  IkTarget target;
  double opening = 0.0;  ///< grapple opening to command while moving here, m
  GrappleCommand grapple = GrappleCommand::kHold;
};

/// The waypoints from the grapple's current position `p_WG_now` over the grasp, down, closing,
/// up, over the container, down, releasing and up again. At the container the rotator aligns the
/// log's axis (perpendicular to the closing direction) with the container's long axis, turning
/// by the smaller of the two equivalent angles, and G is offset so that the log's centroid (the
/// grasp-to-centroid vector, turned with the grapple) lands over the container centre.
/// Throws std::invalid_argument naming the field when an input is not finite, the opening is
/// outside the grapple's range, or a pick or release point is above the safe height.
std::vector<Waypoint> PlanPickAndPlace(const CraneModel& model, const CellLayout& cell,
                                       const GraspInW& grasp, const Eigen::Vector3d& p_WG_now);

/// Reads the `cell` section of a sequencer config: safe_height_m, container {x_m, y_m, z_m,
/// yaw_deg, and optionally length_m, width_m, height_m (default 0.80, 0.30, 0.12)},
/// release_height_m.
CellLayout ParseCellLayout(const ConfigNode& node);

}  // namespace cranepick::kinematics
