#pragma once

/// @file
/// Forward kinematics of the crane: boom-tip pose, grapple centre and yaw, jaw tips, and the
/// analytic Jacobian of the IK task (grapple-centre position and yaw).
///
/// Conventions. W: origin on the floor at the slew axis, z up, x forward at slew 0. In the slew
/// plane (radial r, height z) the boom pivot sits at (boom_pivot_offset, column_height); the
/// boom makes angle q_boom with the horizontal (up positive); the jib makes q_jib with the boom;
/// the telescope extends the jib by q_tel. So with φ = q_boom + q_jib and L = jib_length + q_tel,
///   r_T = offset + boom_length·cos q_boom + L·cos φ,   z_T = column_height + boom_length·sin
///   q_boom + L·sin φ.
/// The boom tip T is at (r_T cos q_slew, r_T sin q_slew, z_T). The grapple hangs plumb, so its
/// centre is G = T − hang_length·ẑ, and its closing direction x_G is horizontal at yaw
/// q_slew + q_rotator from W's x axis.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "kinematics/crane_model.h"

namespace cranepick::kinematics {

/// Where the grapple is: the IK's task space.
struct GrapplePose {
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();  ///< grapple centre in W, m
  double yaw = 0.0;  ///< closing direction x_G from W's x axis about z, rad in (−π, π]
};

/// The two jaw tips in W, m.
struct JawTips {
  Eigen::Vector3d p_W_first = Eigen::Vector3d::Zero();   ///< on the +x_G side
  Eigen::Vector3d p_W_second = Eigen::Vector3d::Zero();  ///< on the −x_G side
};

/// Rows: ∂(x, y, z of G in W, yaw)/∂q.
using TaskJacobian = Eigen::Matrix<double, 4, kNumJoints>;

/// Boom-tip pose X_WT: origin at the tip, x along the jib, y along the boom joints' axis.
Eigen::Isometry3d BoomTipPose(const CraneModel& model, const JointVector& q);

/// Grapple-centre position and yaw.
GrapplePose ComputeGrapplePose(const CraneModel& model, const JointVector& q);

/// Grapple frame X_WG: origin at G, z up, x along the closing direction.
Eigen::Isometry3d GrappleFrame(const CraneModel& model, const JointVector& q);

/// Jaw-tip positions for an opening (m, tip to tip). Throws std::invalid_argument when the
/// opening is outside the grapple's [min_opening, max_opening] or not finite.
JawTips ComputeJawTips(const CraneModel& model, const JointVector& q, double opening);

/// Analytic Jacobian of (p_WG, yaw) with respect to q.
TaskJacobian ComputeTaskJacobian(const CraneModel& model, const JointVector& q);

/// Position and Jacobian together, sharing the trigonometry (the IK's inner loop).
GrapplePose ComputeGrapplePoseAndJacobian(const CraneModel& model, const JointVector& q,
                                          TaskJacobian* jacobian);

/// Angle wrapped to (−π, π].
double WrapAngle(double angle);
/// Difference of two grapple yaws for a symmetric two-jaw grapple, where yaw and yaw + π close
/// the same way: wrapped to (−π/2, π/2].
double GraspYawDifference(double yaw, double reference);

}  // namespace cranepick::kinematics
