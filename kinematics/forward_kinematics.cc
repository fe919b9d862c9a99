#include "kinematics/forward_kinematics.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace cranepick::kinematics {

namespace {

constexpr int kSlew = static_cast<int>(Joint::kSlew);
constexpr int kBoom = static_cast<int>(Joint::kBoom);
constexpr int kJib = static_cast<int>(Joint::kJib);
constexpr int kTelescope = static_cast<int>(Joint::kTelescope);
constexpr int kRotator = static_cast<int>(Joint::kRotator);

/// The boom tip in the slew plane and the sines and cosines the Jacobian reuses.
struct PlanarTip {
  double r = 0.0;
  double z = 0.0;
  double cos_boom = 0.0, sin_boom = 0.0;
  double cos_jib = 0.0, sin_jib = 0.0;  // of φ = q_boom + q_jib, the jib's absolute angle
  double jib_length = 0.0;              // jib_length + telescope
};

PlanarTip ComputePlanarTip(const CraneGeometry& g, const JointVector& q) {
  PlanarTip tip;
  tip.cos_boom = std::cos(q[kBoom]);
  tip.sin_boom = std::sin(q[kBoom]);
  const double phi = q[kBoom] + q[kJib];
  tip.cos_jib = std::cos(phi);
  tip.sin_jib = std::sin(phi);
  tip.jib_length = g.jib_length + q[kTelescope];
  tip.r = g.boom_pivot_offset + g.boom_length * tip.cos_boom + tip.jib_length * tip.cos_jib;
  tip.z = g.column_height + g.boom_length * tip.sin_boom + tip.jib_length * tip.sin_jib;
  return tip;
}

}  // namespace

double WrapAngle(double angle) {
  const double wrapped = std::remainder(angle, 2.0 * std::numbers::pi);
  return wrapped <= -std::numbers::pi ? wrapped + 2.0 * std::numbers::pi : wrapped;
}

double GraspYawDifference(double yaw, double reference) {
  const double wrapped = std::remainder(yaw - reference, std::numbers::pi);
  return wrapped <= -std::numbers::pi / 2.0 ? wrapped + std::numbers::pi : wrapped;
}

Eigen::Isometry3d BoomTipPose(const CraneModel& model, const JointVector& q) {
  const PlanarTip tip = ComputePlanarTip(model.geometry, q);
  const double slew = q[kSlew];
  Eigen::Isometry3d X_WT = Eigen::Isometry3d::Identity();
  // Raising the boom turns x toward z: a rotation about the slew plane's −y axis.
  X_WT.linear() = (Eigen::AngleAxisd(slew, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(-(q[kBoom] + q[kJib]), Eigen::Vector3d::UnitY()))
                      .toRotationMatrix();
  X_WT.translation() = Eigen::Vector3d(tip.r * std::cos(slew), tip.r * std::sin(slew), tip.z);
  return X_WT;
}

GrapplePose ComputeGrapplePoseAndJacobian(const CraneModel& model, const JointVector& q,
                                          TaskJacobian* jacobian) {
  const PlanarTip tip = ComputePlanarTip(model.geometry, q);
  const double cos_slew = std::cos(q[kSlew]);
  const double sin_slew = std::sin(q[kSlew]);
  GrapplePose pose;
  pose.p_WG =
      Eigen::Vector3d(tip.r * cos_slew, tip.r * sin_slew, tip.z - model.geometry.hang_length);
  pose.yaw = WrapAngle(q[kSlew] + q[kRotator]);
  if (jacobian != nullptr) {
    // ∂(r, z)/∂q in the slew plane; x = r cos(slew), y = r sin(slew).
    const double dr_djib = -tip.jib_length * tip.sin_jib;
    const double dz_djib = tip.jib_length * tip.cos_jib;
    const double dr_dboom = -model.geometry.boom_length * tip.sin_boom + dr_djib;
    const double dz_dboom = model.geometry.boom_length * tip.cos_boom + dz_djib;
    const double dr_dtel = tip.cos_jib;
    const double dz_dtel = tip.sin_jib;
    TaskJacobian& J = *jacobian;
    J.setZero();
    J(0, kSlew) = -tip.r * sin_slew;
    J(1, kSlew) = tip.r * cos_slew;
    J(3, kSlew) = 1.0;
    J(0, kBoom) = dr_dboom * cos_slew;
    J(1, kBoom) = dr_dboom * sin_slew;
    J(2, kBoom) = dz_dboom;
    J(0, kJib) = dr_djib * cos_slew;
    J(1, kJib) = dr_djib * sin_slew;
    J(2, kJib) = dz_djib;
    J(0, kTelescope) = dr_dtel * cos_slew;
    J(1, kTelescope) = dr_dtel * sin_slew;
    J(2, kTelescope) = dz_dtel;
    J(3, kRotator) = 1.0;
  }
  return pose;
}

GrapplePose ComputeGrapplePose(const CraneModel& model, const JointVector& q) {
  return ComputeGrapplePoseAndJacobian(model, q, nullptr);
}

TaskJacobian ComputeTaskJacobian(const CraneModel& model, const JointVector& q) {
  TaskJacobian jacobian;
  ComputeGrapplePoseAndJacobian(model, q, &jacobian);
  return jacobian;
}

Eigen::Isometry3d GrappleFrame(const CraneModel& model, const JointVector& q) {
  const GrapplePose pose = ComputeGrapplePose(model, q);
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  X_WG.linear() = Eigen::AngleAxisd(pose.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X_WG.translation() = pose.p_WG;
  return X_WG;
}

JawTips ComputeJawTips(const CraneModel& model, const JointVector& q, double opening) {
  const GrappleGeometry& grapple = model.grapple;
  if (!std::isfinite(opening) || opening < grapple.min_opening || opening > grapple.max_opening) {
    std::ostringstream message;
    message << "opening " << opening << " m is outside the grapple's range [" << grapple.min_opening
            << ", " << grapple.max_opening << "] m";
    throw std::invalid_argument(message.str());
  }
  // Each tip lies on a circle of radius jaw_length about its pivot.
  const double half_offset = (opening - grapple.pivot_spacing) / 2.0;
  const double drop =
      std::sqrt(grapple.jaw_length * grapple.jaw_length - half_offset * half_offset);
  const double tip_z = grapple.pivot_height - drop;
  const Eigen::Isometry3d X_WG = GrappleFrame(model, q);
  JawTips tips;
  tips.p_W_first = X_WG * Eigen::Vector3d(opening / 2.0, 0.0, tip_z);
  tips.p_W_second = X_WG * Eigen::Vector3d(-opening / 2.0, 0.0, tip_z);
  return tips;
}

}  // namespace cranepick::kinematics
