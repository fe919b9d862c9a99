#include "kinematics/waypoints.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "kinematics/forward_kinematics.h"

namespace cranepick::kinematics {

namespace {

void CheckFinite(const Eigen::Vector3d& v, const char* field) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(v[i])) {
      throw std::invalid_argument(std::string("waypoint input ") + field + "." + "xyz"[i] +
                                  " is not finite");
    }
  }
}

void CheckFinite(double v, const char* field) {
  if (!std::isfinite(v)) {
    throw std::invalid_argument(std::string("waypoint input ") + field + " is not finite");
  }
}

void CheckBelowSafeHeight(double z, double safe_height, const char* what) {
  if (z >= safe_height) {
    std::ostringstream message;
    message << what << " at height " << z << " m is not below the safe height " << safe_height
            << " m";
    throw std::invalid_argument(message.str());
  }
}

Waypoint At(std::string name, const Eigen::Vector3d& p_WG, double yaw, double opening,
            GrappleCommand grapple = GrappleCommand::kHold) {
  return Waypoint{std::move(name), IkTarget{p_WG, WrapAngle(yaw)}, opening, grapple};
}

}  // namespace

std::vector<Waypoint> PlanPickAndPlace(const CraneModel& model, const CellLayout& cell,
                                       const GraspInW& grasp, const Eigen::Vector3d& p_WG_now) {
  CheckFinite(grasp.p_WG, "grasp.position");
  CheckFinite(grasp.yaw, "grasp.yaw");
  CheckFinite(grasp.opening, "grasp.opening");
  CheckFinite(grasp.p_W_centroid, "grasp.centroid");
  CheckFinite(p_WG_now, "current_position");
  const GrappleGeometry& grapple = model.grapple;
  if (grasp.opening < grapple.min_opening || grasp.opening > grapple.max_opening) {
    std::ostringstream message;
    message << "grasp.opening " << grasp.opening << " m is outside the grapple's range ["
            << grapple.min_opening << ", " << grapple.max_opening << "] m";
    throw std::invalid_argument(message.str());
  }
  const double release_z = cell.p_W_container.z() + cell.release_height;
  CheckBelowSafeHeight(grasp.p_WG.z(), cell.safe_height, "grasp.position");
  CheckBelowSafeHeight(release_z, cell.safe_height, "container release point");

  // The log's axis is perpendicular to the closing direction; aligning it with the container's
  // long axis means closing across that axis. Of the two equivalent yaws take the nearer one.
  const double place_yaw_nominal = cell.container_yaw + std::numbers::pi / 2.0;
  const double turn = GraspYawDifference(place_yaw_nominal, grasp.yaw);
  const double place_yaw = grasp.yaw + turn;
  const Eigen::Vector2d grasp_to_centroid = (grasp.p_W_centroid - grasp.p_WG).head<2>();
  const Eigen::Vector2d turned = Eigen::Rotation2Dd(turn) * grasp_to_centroid;
  const Eigen::Vector2d place_xy = cell.p_W_container.head<2>() - turned;

  const auto at_height = [](const Eigen::Vector2d& xy, double z) {
    return Eigen::Vector3d(xy.x(), xy.y(), z);
  };
  const Eigen::Vector2d pick_xy = grasp.p_WG.head<2>();
  const double closed = grapple.min_opening;

  std::vector<Waypoint> plan;
  if (p_WG_now.z() < cell.safe_height) {
    plan.push_back(At("raise", at_height(p_WG_now.head<2>(), cell.safe_height), grasp.yaw,
                      grasp.opening, GrappleCommand::kOpen));
  }
  plan.push_back(At("above_pick", at_height(pick_xy, cell.safe_height), grasp.yaw, grasp.opening,
                    GrappleCommand::kOpen));
  plan.push_back(At("descend_pick", grasp.p_WG, grasp.yaw, grasp.opening));
  plan.push_back(At("grip", grasp.p_WG, grasp.yaw, closed, GrappleCommand::kClose));
  plan.push_back(At("lift", at_height(pick_xy, cell.safe_height), grasp.yaw, closed));
  plan.push_back(At("above_container", at_height(place_xy, cell.safe_height), place_yaw, closed));
  plan.push_back(At("descend_container", at_height(place_xy, release_z), place_yaw, closed));
  plan.push_back(At("release", at_height(place_xy, release_z), place_yaw, grasp.opening,
                    GrappleCommand::kOpen));
  plan.push_back(
      At("lift_container", at_height(place_xy, cell.safe_height), place_yaw, grasp.opening));
  return plan;
}

CellLayout ParseCellLayout(const ConfigNode& node) {
  node.ExpectOnlyKeys({"safe_height_m", "container", "release_height_m"});
  CellLayout cell;
  cell.safe_height = node.Positive("safe_height_m");
  const ConfigNode container = node.Child("container");
  container.ExpectOnlyKeys({"x_m", "y_m", "z_m", "yaw_deg", "length_m", "width_m", "height_m"});
  cell.p_W_container =
      Eigen::Vector3d(container.Number("x_m"), container.Number("y_m"), container.Number("z_m"));
  cell.container_yaw = container.Degrees("yaw_deg");
  // The size is optional (older configs): the default is the renderer's container, 0.80 × 0.30 m,
  // 0.12 m high.
  const auto size_or = [&container](const char* key, double fallback) {
    return container.Has(key) ? container.Positive(key) : fallback;
  };
  cell.container_size = Eigen::Vector3d(size_or("length_m", 0.80), size_or("width_m", 0.30),
                                        size_or("height_m", 0.12));
  cell.release_height = node.Positive("release_height_m");
  if (cell.p_W_container.z() + cell.release_height >= cell.safe_height) {
    node.Fail("release_height_m", "puts the release point above safe_height_m");
  }
  return cell;
}

}  // namespace cranepick::kinematics
