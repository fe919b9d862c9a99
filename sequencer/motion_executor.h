#pragma once

/// @file
/// Streams planned segments to the PLC and checks that the crane arrives.

#include <atomic>
#include <chrono>
#include <string>
#include <string_view>

#include "kinematics/crane_model.h"
#include "plc/client.h"
#include "sequencer/path_planner.h"

namespace cranepick::sequencer {

enum class MotionFailure {
  kNone,
  kTimeout,   ///< not in position in time
  kFault,     ///< the PLC reports a fault (watchdog, limit, emergency stop) or its clock stalled
  kLinkLost,  ///< the PLC link is down
  kRefused,   ///< a setpoint outside the joint limits (nothing was sent)
  kStopped,   ///< a stop was requested, or the client was deactivated
};
std::string_view MotionFailureName(MotionFailure failure);

struct MotionOutcome {
  MotionFailure failure = MotionFailure::kNone;
  std::string reason;          ///< empty on success
  plc::AxisValues measured{};  ///< the last measured configuration (joint units)
  bool ok() const { return failure == MotionFailure::kNone; }
};

/// Streams a PlannedSegment's path to a plc::Client and waits until the crane is in position.
///
/// Pacing. The setpoint is the path interpolated at the PLC's own time since the segment began
/// (its scan counter times its scan period), so the motion keeps its planned speed relative to
/// the hydraulics whether the world runs faster than real time or slows under load. The
/// grapple's setpoint changes at the segment's start; the PLC ramps it.
///
/// Arrival. After the last point, Client::WaitInPosition with the configured tolerances and
/// dwell; its deadline is the rest of the grapple's ramp plus `settle_timeout`, in PLC time,
/// turned into real time by dividing by the speed factor. While a log may be held the opening is
/// not checked (the jaws rest on the log). A closing grapple ("grip") is done when it reaches
/// its setpoint or stalls on a log: it moved less than `grip_stall_motion` in the last
/// `grip_stall_window` of PLC time.
///
/// Any failure returns at once with the crane where it is; SafeStop() then holds it.
class MotionExecutor final {
 public:
  /// `scan_period`: the PLC's scan period (s); `speed`: simulated time per real time.
  MotionExecutor(plc::Client& client, kinematics::CraneModel model, MotionSettings settings,
                 double scan_period, double speed);
  MotionExecutor(const MotionExecutor&) = delete;
  MotionExecutor& operator=(const MotionExecutor&) = delete;

  /// Moves along `segment`. Blocks until in position or a failure.
  MotionOutcome Execute(const PlannedSegment& segment);

  /// Hold where the crane stands: the PLC closes its valves and freezes its reference.
  void SafeStop();

  /// From any thread: the running Execute() returns kStopped, and the crane holds.
  void RequestStop();
  bool stop_requested() const { return stop_requested_.load(); }

  /// Why the link or the PLC is not fit to move right now; kNone when it is.
  MotionOutcome Diagnose() const;

  /// The latest measured configuration, or nullopt before the first feedback.
  std::optional<plc::AxisValues> Measured() const;

  const kinematics::CraneModel& model() const { return model_; }
  const MotionSettings& settings() const { return settings_; }
  double speed() const { return speed_; }

 private:
  MotionOutcome Stream(const PlannedSegment& segment, const plc::AxisValues& grapple_target);
  MotionOutcome WaitGrip(const PlannedSegment& segment, const plc::AxisValues& target);
  MotionOutcome Fail(MotionFailure failure, std::string reason) const;
  /// Real time for a span of PLC time.
  std::chrono::milliseconds RealTime(double plc_seconds) const;
  plc::AxisValues Setpoint(const kinematics::JointVector& q, double opening) const;

  plc::Client& client_;
  const kinematics::CraneModel model_;
  const MotionSettings settings_;
  const double scan_period_;
  const double speed_;
  std::atomic<bool> stop_requested_{false};
};

}  // namespace cranepick::sequencer
