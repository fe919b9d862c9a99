#include "sim/world/grasp_outcome.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "common/angles.h"
#include "sim/world/geometry.h"
#include "sim/world/log_pile.h"

namespace cranepick::sim {

namespace {

constexpr double kPi = std::numbers::pi;
/// The jaws of a skewed closing meet an elliptic cross-section; past this angle its width is
/// taken at this angle (such closings fail the angle rule anyway).
constexpr double kMaxWidthAngle = Radians(80.0);
/// The jaws count as having reached the log when they stopped within this of its width, m.
constexpr double kContactSlack = 0.002;
/// Spacing of the samples along another log's axis in the jaw-sweep test, m.
constexpr double kSampleStep = 0.003;
/// How far the jaws may be lifted by logs beneath them before the rules call it blocked, m.
constexpr double kMaxRest = 0.4;
/// Other logs farther than this from G cannot reach the jaws, m.
constexpr double kJawReach = 0.35;
constexpr double kGravity = 9.81;
/// Openings at which the jaw sweep's outline takes the tips.
constexpr int kSweepSteps = 6;
/// A cut end's disc in the jaw-sweep test: rings, and samples on the outer one.
constexpr int kDiscRings = 6;
constexpr int kDiscRimSamples = 72;

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  std::array<char, 160> buffer{};
  std::snprintf(buffer.data(), buffer.size(), format, a, b, c);
  return buffer.data();
}

double Mm(double metres) { return metres * 1000.0; }

void CheckFinite(double value, const char* what) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument(std::string("grasp outcome: ") + what + " is not finite");
  }
}

/// A convex polygon in the x–z plane of G, counter-clockwise.
using Polygon = std::vector<Eigen::Vector2d>;

double Cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

/// Andrew's monotone chain.
Polygon ConvexHull(std::vector<Eigen::Vector2d> points) {
  std::sort(points.begin(), points.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  Polygon hull(2 * points.size());
  std::size_t k = 0;
  for (const Eigen::Vector2d& p : points) {
    while (k >= 2 && Cross(hull[k - 2], hull[k - 1], p) <= 0.0) --k;
    hull[k++] = p;
  }
  const std::size_t lower = k + 1;
  for (auto it = points.rbegin() + 1; it != points.rend(); ++it) {
    while (k >= lower && Cross(hull[k - 2], hull[k - 1], *it) <= 0.0) --k;
    hull[k++] = *it;
  }
  hull.resize(k > 1 ? k - 1 : k);
  return hull;
}

/// Distance from `p` to the convex polygon (0 inside).
double DistanceToPolygon(const Polygon& polygon, const Eigen::Vector2d& p) {
  bool inside = true;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[(i + 1) % polygon.size()];
    if (Cross(a, b, p) < 0.0) inside = false;
    const Eigen::Vector2d ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-18), 0.0, 1.0);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return inside ? 0.0 : best;
}

/// The log's axis in G, and where it crosses G's closing plane (y_G = 0).
struct Crossing {
  Eigen::Vector3d centre_G;
  Eigen::Vector3d axis_G;
  double t = 0.0;           ///< along the axis from the centre, m
  Eigen::Vector3d point_G;  ///< the axis point at t
  double angle = 0.0;       ///< rad in [0, π/2]
};

Crossing CrossClosingPlane(const Log& log, const Eigen::Isometry3d& X_GW) {
  Crossing c;
  c.centre_G = X_GW * log.p_W();
  c.axis_G = X_GW.linear() * log.axis_W();
  const Eigen::Vector2d plan(c.axis_G.x(), c.axis_G.y());
  c.angle = plan.norm() < 1e-9 ? 0.5 * kPi : std::atan2(std::abs(plan.x()), std::abs(plan.y()));
  if (std::abs(c.axis_G.y()) > 1e-9) {
    c.t = -c.centre_G.y() / c.axis_G.y();
  } else {
    // Along the closing direction: the axis point nearest G's hanging line.
    c.t = plan.squaredNorm() > 1e-18
              ? -(c.centre_G.x() * plan.x() + c.centre_G.y() * plan.y()) / plan.squaredNorm()
              : 0.0;
  }
  c.point_G = c.centre_G + c.t * c.axis_G;
  return c;
}

/// Horizontal distance from G's hanging line to the log's axis segment, and the 3-D distance
/// from G to the axis point there (for choosing the log the grapple came down on).
struct PlanDistance {
  double horizontal = 0.0;
  double to_g = 0.0;
};

PlanDistance DistanceFromHangingLine(const Log& log, const Eigen::Isometry3d& X_GW) {
  const Eigen::Vector3d c = X_GW * log.p_W();
  const Eigen::Vector3d a = X_GW.linear() * log.axis_W();
  const Eigen::Vector2d c2(c.x(), c.y());
  const Eigen::Vector2d a2(a.x(), a.y());
  const double half = 0.5 * log.length;
  const double t =
      a2.squaredNorm() > 1e-18 ? std::clamp(-c2.dot(a2) / a2.squaredNorm(), -half, half) : 0.0;
  const Eigen::Vector3d p = c + t * a;
  return {std::hypot(p.x(), p.y()), p.norm()};
}

}  // namespace

std::string_view GraspReasonName(GraspReason reason) {
  switch (reason) {
    case GraspReason::kHeld:
      return "held";
    case GraspReason::kNothingBetweenJaws:
      return "nothing_between_jaws";
    case GraspReason::kTooLittleOpening:
      return "too_little_opening";
    case GraspReason::kAngle:
      return "angle";
    case GraspReason::kOffAxis:
      return "off_axis";
    case GraspReason::kJawsOnOtherLog:
      return "jaws_on_other_log";
    case GraspReason::kTooHigh:
      return "too_high";
    case GraspReason::kNotClosed:
      return "not_closed";
    case GraspReason::kPinned:
      return "pinned";
    case GraspReason::kSlip:
      return "slip";
  }
  return "unknown";
}

std::string_view ReleasePlaceName(ReleasePlace place) {
  switch (place) {
    case ReleasePlace::kContainer:
      return "container";
    case ReleasePlace::kRim:
      return "rim";
    case ReleasePlace::kFloor:
      return "floor";
  }
  return "unknown";
}

void GraspRules::Validate() const {
  const auto fail = [](const char* field, const std::string& problem) {
    throw std::invalid_argument(std::string("grasp rules: ") + field + " " + problem);
  };
  if (!(max_angle > 0.0 && max_angle < 0.5 * kPi)) fail("max_angle", "must lie in (0, π/2)");
  if (!(grip_depth >= 0.0 && grip_depth <= 1.0)) fail("grip_depth", "must lie in [0, 1]");
  if (!(hold_moment > 0.0 && std::isfinite(hold_moment))) fail("hold_moment", "must be positive");
  if (!(wood_density > 0.0 && wood_density < 2000.0)) {
    fail("wood_density", "must lie in (0, 2000) kg/m³");
  }
  if (!(contact_gap >= 0.0 && contact_gap < 0.05)) fail("contact_gap", "must lie in [0, 0.05) m");
  if (!(pin_elevation >= 0.0 && pin_elevation < 0.5 * kPi)) {
    fail("pin_elevation", "must lie in [0, π/2)");
  }
  if (!(resting_share >= 0.0 && resting_share <= 1.0)) {
    fail("resting_share", "must lie in [0, 1]");
  }
}

double LogMass(const Log& log, double density) {
  return density * kPi * log.radius * log.radius * log.length;
}

Eigen::Matrix3d RotationKeepingRoll(const Eigen::Vector3d& axis_W,
                                    const Eigen::Matrix3d& R_WL_original) {
  const auto upright_frame = [](const Eigen::Vector3d& axis) {
    Eigen::Vector3d y = Eigen::Vector3d::UnitZ().cross(axis);
    y = y.norm() > 1e-9 ? y.normalized() : Eigen::Vector3d::UnitY();
    Eigen::Matrix3d R;
    R.col(0) = axis;
    R.col(1) = y;
    R.col(2) = axis.cross(y);
    return R;
  };
  const Eigen::Matrix3d R_original = upright_frame(R_WL_original.col(0).normalized());
  const double roll = std::atan2(R_WL_original.col(1).dot(R_original.col(2)),
                                 R_WL_original.col(1).dot(R_original.col(1)));
  return upright_frame(axis_W.normalized()) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
}

std::optional<double> LiesOn(const Log& upper, const Log& lower, const GraspRules& rules) {
  if (CapsuleGap(lower, upper) >= rules.contact_gap) return std::nullopt;
  const SegmentClosest closest =
      ClosestBetweenSegments(lower.End(-1.0), lower.End(1.0), upper.End(-1.0), upper.End(1.0));
  const Eigen::Vector3d p = lower.End(-1.0) + closest.s * (lower.End(1.0) - lower.End(-1.0));
  const Eigen::Vector3d q = upper.End(-1.0) + closest.u * (upper.End(1.0) - upper.End(-1.0));
  const Eigen::Vector3d d = q - p;
  const bool above = d.norm() > 1e-9
                         ? std::asin(std::clamp(d.z() / d.norm(), -1.0, 1.0)) >= rules.pin_elevation
                         : upper.p_W().z() > lower.p_W().z();
  if (!above) return std::nullopt;
  return (closest.s - 0.5) * lower.length;
}

Eigen::Isometry3d GrappleState::X_WG() const {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X.translation() = p_WG;
  return X;
}

double JawTipHeight(const kinematics::GrappleGeometry& shape, double opening) {
  const double half_offset = 0.5 * (opening - shape.pivot_spacing);
  if (!std::isfinite(opening) || opening < 0.0 || std::abs(half_offset) > shape.jaw_length) {
    throw std::invalid_argument("grasp outcome: the jaws cannot reach an opening of " +
                                std::to_string(opening) + " m");
  }
  return shape.pivot_height -
         std::sqrt(shape.jaw_length * shape.jaw_length - half_offset * half_offset);
}

namespace {

void CheckGrapple(const GrappleState& grapple, const kinematics::GrappleGeometry& shape) {
  for (int i = 0; i < 3; ++i) CheckFinite(grapple.p_WG[i], "grapple position");
  CheckFinite(grapple.yaw, "grapple yaw");
  CheckFinite(grapple.opening, "opening");
  CheckFinite(grapple.closed_opening, "closed opening");
  JawTipHeight(shape, grapple.opening);         // throws when out of reach
  JawTipHeight(shape, grapple.closed_opening);  // likewise
}

/// The log the grapple came down on: of the logs whose axis passes within reach of the jaws
/// (open by `opening`) in plan view, the one nearest G; -1 when there is none.
int LogUnderTheJaws(const std::vector<Log>& pile, const Eigen::Isometry3d& X_GW, double opening) {
  double nearest = std::numeric_limits<double>::infinity();
  int index = -1;
  for (int i = 0; i < static_cast<int>(pile.size()); ++i) {
    const PlanDistance d = DistanceFromHangingLine(pile[i], X_GW);
    if (d.horizontal <= 0.5 * opening + pile[i].radius && d.to_g < nearest) {
      nearest = d.to_g;
      index = i;
    }
  }
  return index;
}

/// The region the jaws sweep from open to the log, in G's x–z plane (y within the plates), and
/// whether it meets another log with G raised by some lift.
class JawSweep {
 public:
  JawSweep(const kinematics::GrappleGeometry& shape, double contact, double open)
      : shape_(shape), reach_(0.5 * shape.jaw_thickness) {
    std::vector<Eigen::Vector2d> outline = {{-0.5 * shape.pivot_spacing, shape.pivot_height},
                                            {0.5 * shape.pivot_spacing, shape.pivot_height}};
    for (int k = 0; k <= kSweepSteps; ++k) {
      const double opening = contact + (open - contact) * k / kSweepSteps;
      const double z = JawTipHeight(shape, opening);
      outline.emplace_back(0.5 * opening, z);
      outline.emplace_back(-0.5 * opening, z);
    }
    sweep_ = ConvexHull(outline);
  }

  /// Does the sweep, with G `lift` higher, run into `other` (given in the world, X_GW to G)? The
  /// log is the solid cylinder it is drawn as: a ball of its radius around each sample of its
  /// axis stands for it where the ball lies between the end planes; within a radius of an end the
  /// ball would reach past the flat cut into air, so there the cross-section disc is taken.
  bool Meets(const Log& other, const Eigen::Isometry3d& X_GW, double lift) const {
    const Eigen::Vector3d a = X_GW * other.End(-1.0);
    const Eigen::Vector3d b = X_GW * other.End(1.0);
    const int samples = 1 + static_cast<int>(std::ceil(other.length / kSampleStep));
    for (int k = 0; k <= samples; ++k) {
      const double along = static_cast<double>(k) / samples;
      const Eigen::Vector3d p = a + (b - a) * along;
      if (Distance(p, lift) >= other.radius + reach_) continue;
      const double to_end = other.length * std::min(along, 1.0 - along);
      if (to_end >= other.radius) return true;
      if (DiscMeets(p, (b - a) / other.length, other.radius, lift)) return true;
    }
    return false;
  }

 private:
  /// From `p` (in G) to the sweep with G `lift` higher, the plates' width included, m.
  double Distance(const Eigen::Vector3d& p, double lift) const {
    const double dy = std::max(0.0, std::abs(p.y()) - 0.5 * shape_.plate_width);
    return std::hypot(DistanceToPolygon(sweep_, {p.x(), p.z() - lift}), dy);
  }

  /// Whether the disc of `radius` around `centre` across the unit `axis` (in G) comes within the
  /// jaws' reach of the sweep: sampled on rings, the outer one every 2πr/kDiscRimSamples (so the
  /// reach, a radius of curvature the sweep's boundary never goes under, hides at most a fraction
  /// of a millimetre between two samples).
  bool DiscMeets(const Eigen::Vector3d& centre, const Eigen::Vector3d& axis, double radius,
                 double lift) const {
    const Eigen::Vector3d u = axis.unitOrthogonal();
    const Eigen::Vector3d v = axis.cross(u);
    if (Distance(centre, lift) < reach_) return true;
    for (int ring = 1; ring <= kDiscRings; ++ring) {
      const double rho = radius * ring / kDiscRings;
      const int around = kDiscRimSamples * ring / kDiscRings;
      for (int j = 0; j < around; ++j) {
        const double phi = 2.0 * kPi * j / around;
        const Eigen::Vector3d q = centre + rho * (std::cos(phi) * u + std::sin(phi) * v);
        if (Distance(q, lift) < reach_) return true;
      }
    }
    return false;
  }

  const kinematics::GrappleGeometry& shape_;
  double reach_;
  Polygon sweep_;
};

/// The logs other than `skip` that come within kJawReach of G.
std::vector<int> LogsNearG(const std::vector<Log>& pile, const Eigen::Isometry3d& X_GW, int skip) {
  std::vector<int> near;
  for (int j = 0; j < static_cast<int>(pile.size()); ++j) {
    if (j == skip) continue;
    const Eigen::Vector3d a = X_GW * pile[j].End(-1.0);
    const Eigen::Vector3d b = X_GW * pile[j].End(1.0);
    const Eigen::Vector3d ab = b - a;
    const double t = std::clamp(-a.dot(ab) / std::max(ab.squaredNorm(), 1e-18), 0.0, 1.0);
    if ((a + t * ab).norm() < kJawReach + pile[j].radius) near.push_back(j);
  }
  return near;
}

/// Where the grapple comes to rest on its way down onto the other logs.
struct Landing {
  double rest_lift = 0.0;  ///< G's rise above where it was sent, m
  int resting_on = -1;     ///< the pile index of the log that holds it up; -1: none
  int too_high_on = -1;    ///< a log it lands on more than kMaxRest above; -1: none
};

/// The grapple comes down from above: on each log in its way it lands at the highest lift at
/// which the sweep meets it (scanned from kMaxRest down, then bisected).
Landing LandOnTheOthers(const std::vector<Log>& pile, const std::vector<int>& near,
                        const JawSweep& sweep, const Eigen::Isometry3d& X_GW, double base_lift) {
  constexpr double kScanStep = 0.005;
  constexpr int kScanSteps = 80;  // kMaxRest / kScanStep
  Landing landing;
  landing.rest_lift = base_lift;
  for (const int j : near) {
    const auto meets = [&](double lift) { return sweep.Meets(pile[j], X_GW, lift); };
    if (meets(base_lift + kMaxRest)) {
      landing.too_high_on = j;
      return landing;
    }
    double clear = base_lift + kMaxRest;
    double hit = -1.0;
    for (int step = kScanSteps - 1; step >= 0; --step) {
      const double lift = base_lift + step * kScanStep;
      if (meets(lift)) {
        hit = lift;
        break;
      }
      clear = lift;
    }
    if (hit < 0.0) continue;
    while (clear - hit > 1e-4) {
      const double mid = 0.5 * (hit + clear);
      (meets(mid) ? hit : clear) = mid;
    }
    if (clear > landing.rest_lift) {
      landing.rest_lift = clear;
      landing.resting_on = j;
    }
  }
  return landing;
}

/// The rise of G that the floor (under the jaw tips) and the log itself (under the body) force
/// before any other log is met.
double BaseLift(const GrappleState& grapple, const kinematics::GrappleGeometry& shape,
                const Crossing& c, double radius, double contact) {
  const double o = grapple.opening;
  double tip_lowest = std::min(JawTipHeight(shape, o), JawTipHeight(shape, contact));
  if (contact < shape.pivot_spacing && o > shape.pivot_spacing) {
    tip_lowest = std::min(tip_lowest, JawTipHeight(shape, shape.pivot_spacing));
  }
  const double floor_lift = std::max(0.0, -(grapple.p_WG.z() + tip_lowest));
  const double body_lift = std::max(0.0, c.point_G.z() + radius - shape.pivot_height);
  return std::max(floor_lift, body_lift);
}

/// The load's moment about the jaws on lifting: the log's weight at its centre, and a share of
/// the weight of every log lying on it at its contact.
struct LoadMoment {
  double own = 0.0;    ///< the log's own, N·m (signed)
  double total = 0.0;  ///< with the logs on it, N·m (signed)
  int heaviest = -1;   ///< the pile index of the log on it with the largest moment; -1: none
};

LoadMoment MomentAboutTheJaws(const std::vector<Log>& pile, int index, double t,
                              const GraspRules& rules) {
  const Log& log = pile[index];
  LoadMoment m;
  m.own = LogMass(log, rules.wood_density) * kGravity * (0.0 - t);
  m.total = m.own;
  double heaviest_moment = 0.0;
  for (int j = 0; j < static_cast<int>(pile.size()); ++j) {
    if (j == index) continue;
    const std::optional<double> s_contact = LiesOn(pile[j], log, rules);
    if (!s_contact) continue;
    const double load =
        rules.resting_share * LogMass(pile[j], rules.wood_density) * kGravity * (*s_contact - t);
    m.total += load;
    if (std::abs(load) > std::abs(heaviest_moment)) {
      heaviest_moment = load;
      m.heaviest = j;
    }
  }
  return m;
}

}  // namespace

GraspOutcome EvaluateGrasp(const std::vector<Log>& pile, const GrappleState& grapple,
                           const kinematics::GrappleGeometry& shape, const GraspRules& rules) {
  rules.Validate();
  CheckGrapple(grapple, shape);
  const double o = grapple.opening;
  const Eigen::Isometry3d X_GW = grapple.X_WG().inverse();
  GraspOutcome out;

  out.log_index = LogUnderTheJaws(pile, X_GW, o);
  if (out.log_index < 0) {
    out.detail = "no log's axis passes within the open jaws' reach";
    return out;
  }
  const Log& log = pile[out.log_index];
  const double r = log.radius;
  const Crossing c = CrossClosingPlane(log, X_GW);
  out.log_id = log.id;
  out.angle_error = c.angle;
  out.axial_offset = c.t;
  out.lateral_offset = c.point_G.x();
  if (std::abs(c.t) > 0.5 * log.length + 0.5 * shape.plate_width) {
    out.log_index = -1;
    out.log_id = -1;
    out.detail = Format("the jaw plates pass %.0f mm beyond the log's end",
                        Mm(std::abs(c.t) - 0.5 * log.length - 0.5 * shape.plate_width));
    return out;
  }
  const double w = 2.0 * r / std::cos(std::min(c.angle, kMaxWidthAngle));
  out.contact_opening = w;
  const auto fail = [&out](GraspReason reason, std::string detail) {
    out.reason = reason;
    out.detail = std::move(detail);
    return out;
  };

  // Coming down open.
  if (o < w) {
    return fail(
        GraspReason::kTooLittleOpening,
        Format("the log is %.0f mm wide across the jaws, the opening %.0f mm", Mm(w), Mm(o)));
  }
  if (c.angle > rules.max_angle) {
    return fail(GraspReason::kAngle, Format("closing %.1f° off the log's normal (limit %.1f°)",
                                            Degrees(c.angle), Degrees(rules.max_angle)));
  }
  if (std::abs(out.lateral_offset) + 0.5 * w > 0.5 * o) {
    return fail(GraspReason::kOffAxis,
                Format("the log's axis is %.0f mm across from G; a jaw %.0f mm out lands on it",
                       Mm(std::abs(out.lateral_offset)), Mm(0.5 * o)));
  }

  // Where the grapple really stops: the jaws stand on the floor, the body on the log, the jaws on
  // logs beneath them (they then close along those logs' tops).
  const double contact = std::max(w, shape.min_opening);
  const double base_lift = BaseLift(grapple, shape, c, r, contact);
  const JawSweep sweep(shape, contact, o);
  const Landing landing =
      LandOnTheOthers(pile, LogsNearG(pile, X_GW, out.log_index), sweep, X_GW, base_lift);
  out.rest_lift = landing.rest_lift;
  if (landing.too_high_on >= 0) {
    return fail(GraspReason::kJawsOnOtherLog,
                "the grapple lands on log " + std::to_string(pile[landing.too_high_on].id) +
                    Format(" more than %.0f mm above where it was sent", Mm(kMaxRest)));
  }
  const double h = c.point_G.z() - out.rest_lift;  // the log's axis above the resting G

  // Closing.
  out.tip_depth = h - JawTipHeight(shape, contact);
  if (out.tip_depth < rules.grip_depth * r) {
    const std::string depth =
        out.tip_depth >= 0.0
            ? Format("the tips close %.0f mm below the log's axis, %.0f mm needed",
                     Mm(out.tip_depth), Mm(rules.grip_depth * r))
            : Format("the tips close %.0f mm above the log's axis, %.0f mm below needed",
                     Mm(-out.tip_depth), Mm(rules.grip_depth * r));
    if (landing.resting_on >= 0 && out.rest_lift > base_lift) {
      return fail(
          GraspReason::kJawsOnOtherLog,
          "the jaws land on log " + std::to_string(pile[landing.resting_on].id) + ": " + depth);
    }
    return fail(GraspReason::kTooHigh, depth);
  }
  if (grapple.closed_opening > w + kContactSlack) {
    return fail(GraspReason::kNotClosed,
                Format("the jaws stopped at %.0f mm, the log is %.0f mm wide",
                       Mm(grapple.closed_opening), Mm(w)));
  }

  // Lifting.
  const LoadMoment moment = MomentAboutTheJaws(pile, out.log_index, c.t, rules);
  out.load_moment = std::abs(moment.total);
  if (out.load_moment > rules.hold_moment) {
    if (std::abs(moment.own) <= rules.hold_moment && moment.heaviest >= 0) {
      return fail(GraspReason::kPinned,
                  "log " + std::to_string(pile[moment.heaviest].id) +
                      Format(" lies on it: %.1f N·m about the jaws, %.1f N·m hold", out.load_moment,
                             rules.hold_moment));
    }
    return fail(GraspReason::kSlip,
                Format("held %.0f mm from its centre: %.1f N·m about the jaws, %.1f N·m hold",
                       Mm(std::abs(c.t)), out.load_moment, rules.hold_moment));
  }

  // Held: the jaws square the log, centred between them, level, where it was taken.
  const double sign = c.axis_G.y() >= 0.0 ? 1.0 : -1.0;
  const Eigen::Vector3d axis_G = sign * Eigen::Vector3d::UnitY();
  out.X_GL.linear() = RotationKeepingRoll(axis_G, X_GW.linear() * log.X_WL.linear());
  out.X_GL.translation() = Eigen::Vector3d(0.0, 0.0, c.point_G.z()) - c.t * axis_G;
  out.reason = GraspReason::kHeld;
  out.detail = Format("held %.0f mm from its centre, %.0f mm across, %.1f° off", Mm(c.t),
                      Mm(out.lateral_offset), Degrees(c.angle));
  return out;
}

bool FootprintInContainer(const Eigen::Vector3d& p_W, double yaw, double length, double radius,
                          const Container& container) {
  const Eigen::Vector3d p_B = container.X_WB.inverse() * p_W;
  const Eigen::Vector3d u_W(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector3d u_B = container.X_WB.linear().transpose() * u_W;
  const Eigen::Vector2d u = Eigen::Vector2d(u_B.x(), u_B.y()).normalized();
  const Eigen::Vector2d n(-u.y(), u.x());
  const double half_x = 0.5 * container.length - container.wall;
  const double half_y = 0.5 * container.width - container.wall;
  for (const double along : {-0.5 * length, 0.5 * length}) {
    for (const double across : {-radius, radius}) {
      const Eigen::Vector2d corner = p_B.head<2>() + along * u + across * n;
      if (std::abs(corner.x()) > half_x || std::abs(corner.y()) > half_y) return false;
    }
  }
  return true;
}

ReleaseOutcome EvaluateRelease(const Log& log, const Container& container,
                               const std::vector<Log>& in_container,
                               const std::vector<Log>& on_floor) {
  const Eigen::Vector3d axis = log.axis_W();
  const Eigen::Vector2d plan(axis.x(), axis.y());
  if (plan.norm() < 1e-9) throw std::invalid_argument("release: the log hangs vertically");
  const double yaw = std::atan2(plan.y(), plan.x());
  const Eigen::Vector3d level(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector2d xy = log.p_W().head<2>();
  ReleaseOutcome out;
  out.log = log;
  double z = 0.0;
  if (FootprintInContainer(log.p_W(), yaw, log.length, log.radius, container)) {
    out.place = ReleasePlace::kContainer;
    const double floor_z = container.X_WB.translation().z() + container.wall;
    z = std::max(floor_z + log.radius,
                 DropVertically(in_container, xy, level, log.radius, log.length).z);
  } else {
    // Does the footprint cross the container's outline? Then it rests on a wall's rim.
    const Eigen::Isometry3d X_BW = container.X_WB.inverse();
    bool crosses = false;
    const int samples = 1 + static_cast<int>(std::ceil(log.length / 0.01));
    for (int k = 0; k <= samples && !crosses; ++k) {
      const Eigen::Vector3d p_W = Eigen::Vector3d(xy.x(), xy.y(), 0.0) +
                                  (static_cast<double>(k) / samples - 0.5) * log.length * level;
      const Eigen::Vector3d p_B = X_BW * p_W;
      crosses = std::abs(p_B.x()) < 0.5 * container.length + log.radius &&
                std::abs(p_B.y()) < 0.5 * container.width + log.radius;
    }
    if (crosses) {
      out.place = ReleasePlace::kRim;
      z = container.X_WB.translation().z() + container.height + log.radius;
    } else {
      out.place = ReleasePlace::kFloor;
      z = DropVertically(on_floor, xy, level, log.radius, log.length).z;
    }
  }
  out.log.X_WL.linear() = RotationKeepingRoll(level, log.X_WL.linear());
  out.log.X_WL.translation() = Eigen::Vector3d(xy.x(), xy.y(), z);
  return out;
}

}  // namespace cranepick::sim
