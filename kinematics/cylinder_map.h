#pragma once

/// @file
/// Maps between the angle of a cylinder-driven revolute joint and its cylinder's stroke, the
/// quantity the PLC's linear displacement sensors measure.

#include <string>

#include <Eigen/Core>

namespace cranepick::kinematics {

/// A hydraulic cylinder acting directly across a revolute joint, in the joint's plane.
///
/// Anchor `a` is fixed on the parent link, `b` on the child link, both relative to the joint
/// axis: `a` in the parent's frame, `b` in the child's frame at joint angle 0 (x along the
/// link, z up). At joint angle q the pin-to-pin length is
///   ℓ(q) = |a − R(q)·b| = sqrt(|a|² + |b|² − 2|a||b|·cos ψ),  ψ(q) = q + ∠b − ∠a,
/// and the stroke is s = ℓ − closed_length, in [0, stroke_max]. The map is one-to-one while
/// ψ stays inside (0, π) or inside (−π, 0); Validate() checks that over the joint range.
class CylinderMap {
 public:
  CylinderMap() = default;
  /// Anchors in m; `closed_length` the pin-to-pin length fully retracted; `max_stroke` in m;
  /// [q_min, q_max] the joint's range in rad, which picks the branch of the inverse map.
  CylinderMap(const Eigen::Vector2d& a_parent, const Eigen::Vector2d& b_child, double closed_length,
              double max_stroke, double q_min, double q_max);

  /// Stroke (m) at joint angle q (rad). Not clamped to [0, max_stroke].
  double StrokeFromAngle(double q) const;
  /// Joint angle (rad) at stroke s (m). Throws std::domain_error when no angle on the valid
  /// branch gives that stroke.
  double AngleFromStroke(double s) const;
  /// ds/dq (m/rad) at joint angle q: how fast the cylinder extends as the joint turns.
  double StrokeRate(double q) const;

  /// Empty when the map is one-to-one over the joint range, with ψ at least 5° from the dead
  /// centres, and the strokes it needs there fit in [0, max_stroke]; else the problem.
  std::string Validate() const;

  /// Strokes at the joint's lower and upper limit (the lower may be the larger).
  double StrokeAtMin() const { return StrokeFromAngle(q_min_); }
  double StrokeAtMax() const { return StrokeFromAngle(q_max_); }

  double closed_length() const { return closed_length_; }
  double max_stroke() const { return max_stroke_; }
  const Eigen::Vector2d& a_parent() const { return a_; }
  const Eigen::Vector2d& b_child() const { return b_; }

 private:
  double Psi(double q) const { return q + angle_offset_; }

  Eigen::Vector2d a_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d b_ = Eigen::Vector2d::Zero();
  double closed_length_ = 0.0;
  double max_stroke_ = 0.0;
  double sum_sq_ = 0.0;        // |a|² + |b|²
  double two_ab_ = 0.0;        // 2|a||b|
  double angle_offset_ = 0.0;  // ∠b − ∠a, so ψ = q + angle_offset_
  double q_min_ = 0.0;
  double q_max_ = 0.0;
  double branch_ = 1.0;  // sign of ψ over the joint range
};

}  // namespace cranepick::kinematics
