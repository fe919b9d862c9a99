// crane-plan: plans one pick-and-place waypoint sequence for a grasp and prints the joint
// configuration the IK finds for each waypoint (the demo until the closed loop exists).

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <numbers>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/angles.h"
#include "common/config.h"
#include "common/install_paths.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"
#include "kinematics/ik_solver.h"
#include "kinematics/waypoints.h"

namespace {

using namespace cranepick::kinematics;  // NOLINT(google-build-using-namespace)

JointVector ParsePark(const cranepick::ConfigNode& node) {
  node.ExpectOnlyKeys({"slew_deg", "boom_deg", "jib_deg", "telescope_m", "rotator_deg"});
  // Read before stored: a ConfigError thrown inside Eigen's comma initializer aborts.
  const double slew = node.Degrees("slew_deg");
  const double boom = node.Degrees("boom_deg");
  const double jib = node.Degrees("jib_deg");
  const double telescope = node.Number("telescope_m");
  const double rotator = node.Degrees("rotator_deg");
  JointVector q;
  q << slew, boom, jib, telescope, rotator;
  return q;
}

const char* CommandName(GrappleCommand command) {
  switch (command) {
    case GrappleCommand::kOpen:
      return "open";
    case GrappleCommand::kClose:
      return "close";
    case GrappleCommand::kHold:
      break;
  }
  return "hold";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Plan one pick-and-place cycle and solve every waypoint's joint configuration."};
  std::string crane_file = cranepick::DefaultConfig("crane.yaml");
  std::string sequencer_file = cranepick::DefaultConfig("sequencer.yaml");
  std::vector<double> grasp = {1.25, 0.10, 0.04};
  double yaw_deg = 30.0;
  double opening = 0.09;
  double centroid_offset = 0.10;
  double budget_ms = 50.0;
  app.add_option("--config", crane_file, "crane model YAML")->check(CLI::ExistingFile);
  app.add_option("--sequencer", sequencer_file, "sequencer YAML (cell, park)")
      ->check(CLI::ExistingFile);
  app.add_option("--grasp", grasp, "grasp centre x y z in W, m")->expected(3);
  app.add_option("--yaw", yaw_deg, "grasp yaw (closing direction) in W, degrees");
  app.add_option("--opening", opening, "optimised opening width, m");
  app.add_option("--centroid-offset", centroid_offset,
                 "log centroid along the log axis from the grasp centre, m");
  app.add_option("--budget-ms", budget_ms, "IK time budget per waypoint, ms")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  try {
    const CraneModel model = LoadCraneModel(crane_file);
    const auto sequencer = cranepick::ConfigNode::LoadFile(sequencer_file);
    const CellLayout cell = ParseCellLayout(sequencer.Child("cell"));
    const JointVector park = ParsePark(sequencer.Child("park"));
    if (!model.WithinLimits(park)) {
      sequencer.Child("park").Fail("(configuration)", "is outside the crane's joint limits");
    }
    GraspInW request;
    request.p_WG = Eigen::Vector3d(grasp[0], grasp[1], grasp[2]);
    request.yaw = cranepick::Radians(yaw_deg);
    request.opening = opening;
    const double axis = request.yaw + std::numbers::pi / 2.0;
    request.p_W_centroid =
        request.p_WG + centroid_offset * Eigen::Vector3d(std::cos(axis), std::sin(axis), 0.0);

    const IkSolver solver(model);
    const GrapplePose start = ComputeGrapplePose(model, park);
    const std::vector<Waypoint> plan = PlanPickAndPlace(model, cell, request, start.p_WG);

    std::printf(
        "crane-plan: crane '%s', grasp at (%.3f, %.3f, %.3f) m, yaw %.1f deg, opening %.3f m\n",
        model.name.c_str(), grasp[0], grasp[1], grasp[2], yaw_deg, opening);
    std::printf("%-18s %7s %7s %7s %7s %6s %5s | %7s %7s %7s %6s %7s | %6s %6s | %7s %6s %s\n",
                "waypoint", "x_m", "y_m", "z_m", "yaw", "open", "grip", "slew", "boom", "jib",
                "tel_m", "rot", "s_boom", "s_jib", "err_mm", "err_deg", "ik");
    JointVector q = park;
    std::printf(
        "%-18s %7.3f %7.3f %7.3f %7.1f %6s %5s | %7.1f %7.1f %7.1f %6.3f %7.1f | %6.3f %6.3f | %7s "
        "%6s %s\n",
        "park", start.p_WG.x(), start.p_WG.y(), start.p_WG.z(), cranepick::Degrees(start.yaw), "-",
        "-", cranepick::Degrees(q[0]), cranepick::Degrees(q[1]), cranepick::Degrees(q[2]), q[3],
        cranepick::Degrees(q[4]), model.boom_cylinder.StrokeFromAngle(q[1]),
        model.jib_cylinder.StrokeFromAngle(q[2]), "-", "-", "configured");
    bool all_solved = true;
    for (const Waypoint& waypoint : plan) {
      const IkResult result =
          solver.Solve(waypoint.target, q,
                       std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::duration<double, std::milli>(budget_ms)));
      all_solved = all_solved && result.status == IkStatus::kSolved;
      if (result.status == IkStatus::kSolved) q = result.q;
      const JointVector& shown = result.q;
      std::printf(
          "%-18s %7.3f %7.3f %7.3f %7.1f %6.3f %5s | %7.1f %7.1f %7.1f %6.3f %7.1f | %6.3f %6.3f | "
          "%7.3f %6.3f %s\n",
          waypoint.name.c_str(), waypoint.target.p_WG.x(), waypoint.target.p_WG.y(),
          waypoint.target.p_WG.z(), cranepick::Degrees(waypoint.target.yaw), waypoint.opening,
          CommandName(waypoint.grapple), cranepick::Degrees(shown[0]), cranepick::Degrees(shown[1]),
          cranepick::Degrees(shown[2]), shown[3], cranepick::Degrees(shown[4]),
          model.boom_cylinder.StrokeFromAngle(shown[1]),
          model.jib_cylinder.StrokeFromAngle(shown[2]), result.position_error * 1e3,
          cranepick::Degrees(result.yaw_error), std::string(IkStatusName(result.status)).c_str());
    }
    std::printf("crane-plan: %zu waypoints, %s\n", plan.size(),
                all_solved ? "every waypoint solved within the joint limits"
                           : "some waypoints have no IK solution");
    return all_solved ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crane-plan: %s\n", e.what());
    return 2;
  }
}
