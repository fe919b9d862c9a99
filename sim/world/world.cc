#include "sim/world/world.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <deque>
#include <stdexcept>
#include <utility>

#include "kinematics/forward_kinematics.h"
#include "sim/world/log_pile.h"

namespace cranepick::sim {

namespace {

using kinematics::Joint;

/// The jaws count as having reached a log's width within this, m (the axis stops on the
/// obstacle; one tick may land it a little below).
constexpr double kReachSlack = 0.0015;
/// A closing on nothing counts as a grasp attempt when the jaws end this close to fully closed, m;
/// a closing that stops wider with nothing met only adjusted the opening.
constexpr double kClosedOnNothing = 0.01;

const Eigen::Vector3f kCraneYellow(0.10F, 0.62F, 0.88F);
const Eigen::Vector3f kSteelGrey(0.24F, 0.24F, 0.26F);

/// A frame at the middle of a → b with x along it and y as close to `y_hint` as x allows.
Eigen::Isometry3d FrameAlong(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& y_hint) {
  const Eigen::Vector3d x = (b - a).normalized();
  Eigen::Vector3d y = y_hint - y_hint.dot(x) * x;
  if (y.norm() < 1e-9) y = x.unitOrthogonal();
  y.normalize();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = x.cross(y);
  X.translation() = 0.5 * (a + b);
  return X;
}

CranePart BoxAlong(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                   const Eigen::Vector3d& y_hint, double half_y, double half_z,
                   const Eigen::Vector3f& bgr) {
  CranePart part;
  part.shape = CranePart::Shape::kBox;
  part.X_WP = FrameAlong(a, b, y_hint);
  part.half_extents = Eigen::Vector3d(0.5 * (b - a).norm(), half_y, half_z);
  part.bgr = bgr;
  return part;
}

CranePart CylinderAlong(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius,
                        const Eigen::Vector3f& bgr) {
  CranePart part;
  part.shape = CranePart::Shape::kCylinder;
  part.X_WP = FrameAlong(a, b, Eigen::Vector3d::UnitY());
  part.radius = radius;
  part.length = (b - a).norm();
  part.bgr = bgr;
  return part;
}

LogPlace PlaceOf(ReleasePlace place) {
  switch (place) {
    case ReleasePlace::kContainer:
      return LogPlace::kContainer;
    case ReleasePlace::kRim:
      return LogPlace::kRim;
    case ReleasePlace::kFloor:
      break;
  }
  return LogPlace::kFloor;
}

}  // namespace

void WorldSettings::Validate() const {
  const auto fail = [](const char* field, const std::string& problem) {
    throw std::invalid_argument(std::string("world settings: ") + field + " " + problem);
  };
  if (!(close_start > 0.0 && close_start < 0.05)) fail("close_start", "must lie in (0, 0.05) m");
  if (!(stall_motion > 0.0 && stall_motion < close_start)) {
    fail("stall_motion", "must lie in (0, close_start)");
  }
  if (!(stall_time > 0.0 && stall_time < 10.0)) fail("stall_time", "must lie in (0, 10) s");
  if (!(release_margin > 0.0 && release_margin < 0.05)) {
    fail("release_margin", "must lie in (0, 0.05) m");
  }
  if (!(lift_to_lose > 0.0 && lift_to_lose < 0.5)) fail("lift_to_lose", "must lie in (0, 0.5) m");
}

std::string FormatWorldEvent(const WorldEvent& event) {
  const bool grasp = event.kind == WorldEventKind::kGrasp;
  std::string detail = event.detail;
  std::replace(detail.begin(), detail.end(), '"', '\'');
  std::array<char, 512> line{};
  std::snprintf(
      line.data(), line.size(),
      "world-event kind=%s t=%.3f attempt=%u log=%d outcome=%s ideal=%s place=%s "
      "in_container=%d logs_left=%d detail=\"%s\"",
      grasp ? "grasp" : "release", event.time, event.attempt, event.log_id,
      std::string(GraspReasonName(event.reason)).c_str(),
      event.ideal_reason ? std::string(GraspReasonName(*event.ideal_reason)).c_str() : "-",
      grasp ? "-" : std::string(ReleasePlaceName(event.place)).c_str(),
      event.in_container() ? 1 : 0, event.logs_left, detail.c_str());
  return line.data();
}

Container ContainerInCell(const kinematics::CellLayout& cell) {
  Container container;
  container.X_WB.translation() = cell.p_W_container;
  container.X_WB.linear() =
      Eigen::AngleAxisd(cell.container_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (cell.container_size.minCoeff() > 0.0) {
    container.length = cell.container_size.x();
    container.width = cell.container_size.y();
    container.height = cell.container_size.z();
  }
  return container;
}

Scene WorldScene(const Container& container, int logs, std::uint64_t seed) {
  PileSpec pile;
  pile.min_logs = logs;
  pile.max_logs = logs;
  return GenerateScene(pile, container, seed);
}

std::vector<CranePart> CraneParts(const kinematics::CraneModel& model,
                                  const kinematics::JointVector& q, double opening) {
  const kinematics::CraneGeometry& g = model.geometry;
  const kinematics::GrappleGeometry& grapple = model.grapple;
  const double slew = q[static_cast<int>(Joint::kSlew)];
  const double boom = q[static_cast<int>(Joint::kBoom)];
  const Eigen::Vector3d radial(std::cos(slew), std::sin(slew), 0.0);
  const Eigen::Vector3d side(-std::sin(slew), std::cos(slew), 0.0);  // the boom joints' axis
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d p_boom = g.boom_pivot_offset * radial + g.column_height * up;
  const Eigen::Vector3d p_jib =
      p_boom + g.boom_length * (std::cos(boom) * radial + std::sin(boom) * up);
  const Eigen::Vector3d p_tip = kinematics::BoomTipPose(model, q).translation();
  const Eigen::Vector3d jib_dir = (p_tip - p_jib).normalized();
  const Eigen::Isometry3d X_WG = kinematics::GrappleFrame(model, q);
  const Eigen::Vector3d p_G = X_WG.translation();
  const double h = grapple.pivot_height;

  std::vector<CranePart> parts;
  parts.push_back(
      CylinderAlong(Eigen::Vector3d::Zero(), (g.column_height - 0.03) * up, 0.05, kCraneYellow));
  parts.push_back(BoxAlong(p_boom - 0.03 * (p_jib - p_boom).normalized(), p_jib, side, 0.022, 0.03,
                           kCraneYellow));
  parts.push_back(BoxAlong(p_jib - 0.03 * jib_dir, p_jib + g.jib_length * jib_dir, side, 0.02,
                           0.025, kCraneYellow));
  parts.push_back(
      BoxAlong(p_jib + (g.jib_length - 0.05) * jib_dir, p_tip, side, 0.015, 0.018, kCraneYellow));
  parts.push_back(CylinderAlong(p_tip, p_G + (h + 0.07) * up, 0.01, kSteelGrey));
  parts.push_back(CylinderAlong(p_G + (h + 0.03) * up, p_G + (h + 0.07) * up, 0.03, kSteelGrey));
  const Eigen::Vector3d y_G = X_WG.linear().col(1);
  CranePart body;
  body.shape = CranePart::Shape::kBox;
  body.X_WP = X_WG;
  body.X_WP.translation() = p_G + (h + 0.015) * up;
  body.half_extents =
      Eigen::Vector3d(0.5 * grapple.pivot_spacing + 0.02, 0.5 * grapple.plate_width, 0.015);
  body.bgr = kCraneYellow;
  parts.push_back(body);
  const double shown = std::clamp(opening, grapple.min_opening, grapple.max_opening);
  const double tip_z = JawTipHeight(grapple, shown);
  for (const double sign : {1.0, -1.0}) {
    const Eigen::Vector3d pivot = X_WG * Eigen::Vector3d(sign * 0.5 * grapple.pivot_spacing, 0, h);
    const Eigen::Vector3d tip = X_WG * Eigen::Vector3d(sign * 0.5 * shown, 0.0, tip_z);
    parts.push_back(BoxAlong(pivot, tip, y_G, 0.5 * grapple.plate_width,
                             0.25 * grapple.jaw_thickness, kSteelGrey));
  }
  return parts;
}

World::World(kinematics::CraneModel model, Scene scene, const GraspRules& rules,
             const WorldSettings& settings)
    : model_(std::move(model)), scene_(std::move(scene)), rules_(rules), settings_(settings) {
  rules_.Validate();
  settings_.Validate();
  logs_ = std::move(scene_.logs);
  scene_.logs.clear();
  for (int i = 0; i < static_cast<int>(logs_.size()); ++i) {
    if (logs_[i].id != i + 1) {
      throw std::invalid_argument("world: log " + std::to_string(i) + " has id " +
                                  std::to_string(logs_[i].id) + ", expected " +
                                  std::to_string(i + 1));
    }
  }
  places_.assign(logs_.size(), LogPlace::kPile);
}

int World::logs_left() const {
  return static_cast<int>(std::count_if(places_.begin(), places_.end(),
                                        [](LogPlace p) { return p != LogPlace::kContainer; }));
}

std::vector<Log> World::LogsAt(LogPlace place) const {
  std::vector<Log> out;
  for (std::size_t i = 0; i < logs_.size(); ++i) {
    const bool graspable = places_[i] != LogPlace::kHeld && places_[i] != LogPlace::kContainer;
    if (place == LogPlace::kPile ? graspable : places_[i] == place) out.push_back(logs_[i]);
  }
  return out;
}

void World::Resettle(const Log& removed) {
  // A re-dropped log falls from above onto the logs left on the ground, so the logs that rest on
  // it (directly or further up its stack) must not count as ground: it would land on top of them,
  // they would then lie on its old pose and land on top of it, and so on, the two climbing for
  // ever (the world tick would hang here with the world's lock held, and the camera with it).
  // And a log whose support goes never rises: a drop that would lift it leaves it where it lay.
  // Each log that moves moves down, and there are at most max_drops drops in all: this ends.
  constexpr double kMoved = 1e-6;  // m: a drop that moves a log less than this leaves it
  const int max_drops = 4 * static_cast<int>(logs_.size() * logs_.size()) + 4;
  int drops = 0;
  std::deque<Log> gone = {removed};
  const PileSpec spec;
  while (!gone.empty() && drops < max_drops) {
    const Log below = gone.front();
    gone.pop_front();
    // Lowest first, so that a log drops onto logs that have already settled.
    std::vector<int> upper;
    for (int j = 0; j < static_cast<int>(logs_.size()); ++j) {
      if (OnTheGround(j) && logs_[j].id != below.id && LiesOn(logs_[j], below, rules_)) {
        upper.push_back(j);
      }
    }
    std::sort(upper.begin(), upper.end(),
              [this](int a, int b) { return logs_[a].p_W().z() < logs_[b].p_W().z(); });
    for (const int j : upper) {
      if (drops++ >= max_drops) break;
      const Log before = logs_[j];
      const std::vector<bool> stacked = StackOn(j);
      std::vector<Log> rest;
      for (int k = 0; k < static_cast<int>(logs_.size()); ++k) {
        if (k != j && OnTheGround(k) && !stacked[k]) rest.push_back(logs_[k]);
      }
      const Eigen::Vector3d axis = before.axis_W();
      const double yaw = std::atan2(axis.y(), axis.x());
      const Eigen::Vector2d xy = before.p_W().head<2>();
      Eigen::Isometry3d X_WL = Eigen::Isometry3d::Identity();
      if (const auto dropped = DropLog(rest, xy, yaw, before.radius, before.length, spec)) {
        X_WL = *dropped;
      } else {
        const Eigen::Vector3d level(std::cos(yaw), std::sin(yaw), 0.0);
        const VerticalDrop drop = DropVertically(rest, xy, level, before.radius, before.length);
        X_WL.linear().col(0) = level;
        X_WL.translation() = Eigen::Vector3d(xy.x(), xy.y(), drop.z);
      }
      if (X_WL.translation().z() > before.p_W().z() - kMoved) continue;  // would not fall
      logs_[j].X_WL.linear() = RotationKeepingRoll(X_WL.linear().col(0), before.X_WL.linear());
      logs_[j].X_WL.translation() = X_WL.translation();
      gone.push_back(before);
    }
  }
}

std::vector<bool> World::StackOn(int index) const {
  std::vector<bool> stacked(logs_.size(), false);
  std::vector<int> open = {index};
  while (!open.empty()) {
    const int lower = open.back();
    open.pop_back();
    for (int k = 0; k < static_cast<int>(logs_.size()); ++k) {
      if (k == index || stacked[k] || !OnTheGround(k)) continue;
      if (LiesOn(logs_[k], logs_[lower], rules_)) {
        stacked[k] = true;
        open.push_back(k);
      }
    }
  }
  return stacked;
}

GraspOutcome World::Judge(const GrappleState& grapple) const {
  return EvaluateGrasp(LogsAt(LogPlace::kPile), grapple, model_.grapple, rules_);
}

GraspOutcome World::JudgeIdeal(const CommandedGrasp& grasp) const {
  const GrappleState ideal{
      grasp.p_WG, grasp.yaw,
      std::clamp(grasp.opening, model_.grapple.min_opening, model_.grapple.max_opening),
      model_.grapple.min_opening};
  return Judge(ideal);
}

GraspOutcome World::PickIdeal(const CommandedGrasp& grasp) {
  if (state_ == State::kHolding || state_ == State::kLosing) {
    throw std::logic_error("world: PickIdeal while the grapple holds or clamps log " +
                           std::to_string(held_index_ + 1));
  }
  GraspOutcome outcome = JudgeIdeal(grasp);
  if (!outcome.held()) return outcome;
  const int index = outcome.log_id - 1;
  const Log taken = logs_[index];
  places_[index] = LogPlace::kHeld;
  Resettle(taken);
  const Container& container = scene_.container;
  Log carried = taken;
  carried.X_WL.linear() = RotationKeepingRoll(container.X_WB.linear().col(0), taken.X_WL.linear());
  carried.X_WL.translation() = container.X_WB * Eigen::Vector3d(0.0, 0.0, container.height);
  const ReleaseOutcome released =
      EvaluateRelease(carried, container, LogsAt(LogPlace::kContainer), LogsAt(LogPlace::kPile));
  logs_[index] = released.log;
  places_[index] = PlaceOf(released.place);
  return outcome;
}

Scene World::SceneNow() const {
  Scene scene = scene_;
  scene.logs = logs_;
  scene.crane = CraneParts(model_, q_, opening_);
  return scene;
}

std::vector<WorldEvent> World::Update(double time, const kinematics::JointVector& q,
                                      double opening) {
  std::vector<WorldEvent> events;
  q_ = q;
  opening_ = opening;
  const kinematics::GrapplePose pose = kinematics::ComputeGrapplePose(model_, q);
  if (!started_) {
    started_ = true;
    peak_ = opening;
  }
  switch (state_) {
    case State::kOpen:
      peak_ = std::max(peak_, opening);
      if (opening >= peak_ - settings_.close_start) break;
      state_ = State::kClosing;
      came_down_with_ = peak_;
      low_ = opening;
      still_since_ = time;
      still_at_ = opening;
      [[fallthrough]];
    case State::kClosing: {
      if (std::abs(opening - still_at_) > settings_.stall_motion) {
        still_since_ = time;
        still_at_ = opening;
      }
      low_ = std::min(low_, opening);
      GrappleState grapple{
          pose.p_WG, pose.yaw,
          std::clamp(came_down_with_, model_.grapple.min_opening, model_.grapple.max_opening),
          model_.grapple.min_opening};
      const GraspOutcome predicted = Judge(grapple);
      obstacle_ =
          predicted.clamps() ? std::optional<double>(predicted.contact_opening) : std::nullopt;
      const bool reached = predicted.clamps() && opening <= predicted.contact_opening + kReachSlack;
      const bool stopped =
          time - still_since_ >= settings_.stall_time || opening > low_ + settings_.close_start;
      if (!reached && !stopped) break;
      grapple.closed_opening =
          std::clamp(opening, model_.grapple.min_opening, model_.grapple.max_opening);
      const GraspOutcome outcome = Judge(grapple);
      const bool attempt = outcome.clamps() || outcome.reason == GraspReason::kNotClosed ||
                           opening <= model_.grapple.min_opening + kClosedOnNothing;
      if (!attempt) {
        // The opening was only adjusted (narrowed in the air): no grasp.
        state_ = State::kOpen;
        peak_ = opening;
        obstacle_.reset();
        break;
      }
      events.push_back(Decide(time, grapple, outcome));
      break;
    }
    case State::kHolding:
      logs_[held_index_].X_WL = kinematics::GrappleFrame(model_, q) * X_GL_;
      if (opening > grip_width_ + settings_.release_margin) events.push_back(Release(time));
      break;
    case State::kLosing:
      if (pose.p_WG.z() > grip_height_ + settings_.lift_to_lose ||
          opening > grip_width_ + settings_.release_margin) {
        obstacle_.reset();
        held_index_ = -1;
        state_ = State::kClosedEmpty;
        low_ = opening;
      }
      break;
    case State::kClosedEmpty:
      low_ = std::min(low_, opening);
      if (opening > low_ + settings_.close_start) {
        state_ = State::kOpen;
        peak_ = opening;
      }
      break;
  }
  return events;
}

WorldEvent World::Decide(double time, const GrappleState& grapple, const GraspOutcome& outcome) {
  WorldEvent event;
  event.kind = WorldEventKind::kGrasp;
  event.time = time;
  event.reason = outcome.reason;
  event.detail = outcome.detail;
  if (commanded_) {
    event.attempt = commanded_->attempt;
    const GraspOutcome judged = JudgeIdeal(*commanded_);
    event.ideal_reason = judged.reason;
    event.ideal_detail = judged.detail;
  }
  const int index = outcome.log_id - 1;
  if (outcome.held()) {
    state_ = State::kHolding;
    held_index_ = index;
    places_[index] = LogPlace::kHeld;
    X_GL_ = outcome.X_GL;
    grip_width_ = outcome.contact_opening;
    obstacle_ = grip_width_;
    const Log taken = logs_[index];
    logs_[index].X_WL = grapple.X_WG() * X_GL_;
    Resettle(taken);
    event.log_id = outcome.log_id;
  } else if (outcome.clamps()) {
    state_ = State::kLosing;
    held_index_ = index;
    grip_height_ = grapple.p_WG.z();
    grip_width_ = outcome.contact_opening;
    obstacle_ = grip_width_;
  } else {
    state_ = State::kClosedEmpty;
    low_ = grapple.closed_opening;
    obstacle_.reset();
  }
  event.logs_left = logs_left();
  return event;
}

WorldEvent World::Release(double time) {
  const ReleaseOutcome outcome = EvaluateRelease(
      logs_[held_index_], scene_.container, LogsAt(LogPlace::kContainer), LogsAt(LogPlace::kPile));
  logs_[held_index_] = outcome.log;
  places_[held_index_] = PlaceOf(outcome.place);
  WorldEvent event;
  event.kind = WorldEventKind::kRelease;
  event.time = time;
  event.attempt = commanded_ ? commanded_->attempt : 0;
  event.log_id = held_index_ + 1;
  event.reason = GraspReason::kHeld;
  event.place = outcome.place;
  const Eigen::Vector3d p = outcome.log.p_W();
  std::array<char, 96> detail{};
  std::snprintf(detail.data(), detail.size(), "came to rest at (%.3f, %.3f, %.3f) m", p.x(), p.y(),
                p.z());
  event.detail = detail.data();
  held_index_ = -1;
  state_ = State::kOpen;
  peak_ = opening_;
  obstacle_.reset();
  event.logs_left = logs_left();
  return event;
}

}  // namespace cranepick::sim
