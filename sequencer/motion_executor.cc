#include "sequencer/motion_executor.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

namespace cranepick::sequencer {

namespace {

using plc::SteadyClock;
using namespace std::chrono_literals;

constexpr int kGrapple = static_cast<int>(plc::Axis::kGrapple);
/// How often the streaming and waiting loops look at the newest feedback (real time).
constexpr auto kPollPeriod = 1ms;

/// The PLC's time since a start, counted on its scan counter, and whether that counter stalls
/// while feedback keeps arriving.
class PlcClock {
 public:
  PlcClock(const plc::FeedbackSample& sample, double scan_period)
      : scan_period_(scan_period),
        start_(sample.feedback.scan_counter),
        last_(sample.feedback.scan_counter),
        last_change_(SteadyClock::now()) {}

  /// Takes a sample; true when the scan counter moved on.
  bool Update(const plc::FeedbackSample& sample) {
    if (sample.feedback.scan_counter == last_) return false;
    last_ = sample.feedback.scan_counter;
    last_change_ = SteadyClock::now();
    return true;
  }
  /// PLC seconds since the start (the counter wraps after 2³² scans; the difference does not).
  double elapsed() const { return static_cast<std::uint32_t>(last_ - start_) * scan_period_; }
  bool Stalled(std::chrono::milliseconds limit) const {
    return SteadyClock::now() - last_change_ > limit;
  }
  std::uint32_t last() const { return last_; }

 private:
  double scan_period_;
  std::uint32_t start_;
  std::uint32_t last_;
  SteadyClock::time_point last_change_;
};

/// The path's configuration at time t (linear between points; the end after the last).
kinematics::JointVector Interpolate(const std::vector<PathPoint>& points, double t) {
  const auto after = std::upper_bound(points.begin(), points.end(), t,
                                      [](double value, const PathPoint& p) { return value < p.t; });
  if (after == points.begin()) return points.front().q;
  if (after == points.end()) return points.back().q;
  const PathPoint& a = *(after - 1);
  const PathPoint& b = *after;
  const double s = b.t > a.t ? (t - a.t) / (b.t - a.t) : 1.0;
  return a.q + s * (b.q - a.q);
}

}  // namespace

std::string_view MotionFailureName(MotionFailure failure) {
  switch (failure) {
    case MotionFailure::kNone:
      return "none";
    case MotionFailure::kTimeout:
      return "timeout";
    case MotionFailure::kFault:
      return "plc_fault";
    case MotionFailure::kLinkLost:
      return "link_lost";
    case MotionFailure::kRefused:
      return "setpoint_refused";
    case MotionFailure::kStopped:
      return "stopped";
  }
  return "unknown";
}

MotionExecutor::MotionExecutor(plc::Client& client, kinematics::CraneModel model,
                               MotionSettings settings, double scan_period, double speed)
    : client_(client),
      model_(std::move(model)),
      settings_(settings),
      scan_period_(scan_period),
      speed_(speed) {
  if (!(scan_period > 0.0) || !std::isfinite(scan_period)) {
    throw std::invalid_argument("PLC scan period " + std::to_string(scan_period) +
                                " s must be positive");
  }
  if (!(speed > 0.0) || !std::isfinite(speed)) {
    throw std::invalid_argument("speed factor " + std::to_string(speed) + " must be positive");
  }
}

std::chrono::milliseconds MotionExecutor::RealTime(double plc_seconds) const {
  return std::chrono::milliseconds(
      static_cast<std::int64_t>(std::ceil(plc_seconds * 1000.0 / speed_)));
}

plc::AxisValues MotionExecutor::Setpoint(const kinematics::JointVector& q, double opening) const {
  plc::AxisValues setpoint{};
  for (int i = 0; i < kinematics::kNumJoints; ++i) setpoint[i] = q[i];
  setpoint[kGrapple] = opening;
  return setpoint;
}

MotionOutcome MotionExecutor::Fail(MotionFailure failure, std::string reason) const {
  MotionOutcome outcome;
  outcome.failure = failure;
  outcome.reason = std::move(reason);
  if (const auto measured = Measured()) outcome.measured = *measured;
  return outcome;
}

std::optional<plc::AxisValues> MotionExecutor::Measured() const {
  const auto sample = client_.LatestFeedback();
  if (!sample) return std::nullopt;
  return sample->feedback.joint;
}

MotionOutcome MotionExecutor::Diagnose() const {
  if (stop_requested_) return Fail(MotionFailure::kStopped, "stop requested");
  // A zero-length wait reports the link's or the PLC's failure reason in the client's words.
  const auto reason = [this](plc::WaitResult expected, const std::string& fallback) {
    const plc::WaitOutcome w = client_.WaitInPosition(plc::AxisValues{}, 0ms, 0ms);
    return w.result == expected ? w.reason : fallback;
  };
  const plc::LinkState state = client_.state();
  if (state == plc::LinkState::kLinkLost) {
    return Fail(MotionFailure::kLinkLost, reason(plc::WaitResult::kLinkLost, "PLC link lost"));
  }
  if (state != plc::LinkState::kActive) {
    return Fail(MotionFailure::kStopped,
                "PLC client is " + std::string(plc::LinkStateName(state)) + ", not active");
  }
  const auto sample = client_.LatestFeedback();
  if (!sample) return Fail(MotionFailure::kLinkLost, "no feedback from the PLC yet");
  if ((sample->feedback.status & plc::status::kFaults) != 0) {
    std::ostringstream fallback;
    fallback << "PLC reports faults (status 0x" << std::hex << sample->feedback.status << ")";
    return Fail(MotionFailure::kFault, reason(plc::WaitResult::kFault, fallback.str()));
  }
  return {};
}

MotionOutcome MotionExecutor::Stream(const PlannedSegment& segment,
                                     const plc::AxisValues& end_setpoint) {
  const double opening = end_setpoint[kGrapple];
  const auto first = client_.LatestFeedback();
  if (!first) return Fail(MotionFailure::kLinkLost, "no feedback from the PLC yet");
  PlcClock clock(*first, scan_period_);
  std::uint64_t last_cycle = first->cycle;
  bool first_setpoint = true;
  while (true) {
    MotionOutcome health = Diagnose();
    if (!health.ok()) return health;
    const auto sample = client_.LatestFeedback();
    const bool fresh = sample->cycle != last_cycle;
    last_cycle = sample->cycle;
    const bool advanced = clock.Update(*sample);
    if (clock.Stalled(settings_.plc_clock_stall)) {
      return Fail(MotionFailure::kFault, "PLC scan counter stalled at " +
                                             std::to_string(clock.last()) + " for more than " +
                                             std::to_string(settings_.plc_clock_stall.count()) +
                                             " ms");
    }
    const double t = clock.elapsed();
    if (t >= segment.duration) break;
    if (advanced || first_setpoint || fresh) {
      try {
        client_.SetTarget(Setpoint(Interpolate(segment.points, t), opening));
      } catch (const std::invalid_argument& e) {
        return Fail(MotionFailure::kRefused, e.what());
      }
      first_setpoint = false;
    }
    std::this_thread::sleep_for(kPollPeriod);
  }
  try {
    client_.SetTarget(end_setpoint);
  } catch (const std::invalid_argument& e) {
    return Fail(MotionFailure::kRefused, e.what());
  }
  return {};
}

MotionOutcome MotionExecutor::Execute(const PlannedSegment& segment) {
  MotionOutcome health = Diagnose();
  if (!health.ok()) return health;
  const plc::AxisValues target = Setpoint(segment.end(), segment.segment.opening);
  MotionOutcome streamed = Stream(segment, target);
  if (!streamed.ok()) return streamed;
  if (segment.segment.grapple == kinematics::GrappleCommand::kClose) {
    return WaitGrip(segment, target);
  }
  plc::AxisValues tolerance = settings_.tolerance;
  if (segment.segment.holding) tolerance[kGrapple] = std::numeric_limits<double>::infinity();
  const double rest = std::max(0.0, segment.grapple_duration - segment.duration);
  const std::chrono::milliseconds timeout = RealTime(rest + settings_.settle_timeout);
  const plc::WaitOutcome wait =
      client_.WaitInPosition(tolerance, RealTime(settings_.dwell), timeout);
  const std::string where = "segment '" + segment.segment.name + "': ";
  switch (wait.result) {
    case plc::WaitResult::kInPosition: {
      MotionOutcome done;
      if (const auto measured = Measured()) done.measured = *measured;
      return done;
    }
    case plc::WaitResult::kTimeout:
      return Fail(MotionFailure::kTimeout, where + wait.reason);
    case plc::WaitResult::kFault:
      return Fail(MotionFailure::kFault, where + wait.reason);
    case plc::WaitResult::kLinkLost:
      return Fail(MotionFailure::kLinkLost, where + wait.reason);
    case plc::WaitResult::kNotActive:
      break;
  }
  return Fail(MotionFailure::kStopped, where + (stop_requested_ ? "stop requested" : wait.reason));
}

MotionOutcome MotionExecutor::WaitGrip(const PlannedSegment& segment,
                                       const plc::AxisValues& target) {
  const auto deadline =
      SteadyClock::now() + RealTime(segment.grapple_duration + settings_.settle_timeout);
  const auto first = client_.LatestFeedback();
  if (!first) return Fail(MotionFailure::kLinkLost, "no feedback from the PLC yet");
  PlcClock clock(*first, scan_period_);
  std::deque<std::pair<double, double>> history;  // (PLC time, opening)
  std::optional<double> inside_since;
  while (true) {
    MotionOutcome health = Diagnose();
    if (!health.ok()) return health;
    const auto sample = client_.LatestFeedback();
    if (clock.Update(*sample)) {
      const double t = clock.elapsed();
      const plc::AxisValues& q = sample->feedback.joint;
      bool arms = true;
      for (int i = 0; i < kinematics::kNumJoints; ++i) {
        arms = arms && std::abs(q[i] - target[i]) <= settings_.tolerance[i];
      }
      const double opening = q[kGrapple];
      const bool closed = std::abs(opening - target[kGrapple]) <= settings_.tolerance[kGrapple];
      inside_since =
          arms && closed ? std::optional<double>(inside_since.value_or(t)) : std::nullopt;
      if (inside_since && t - *inside_since >= settings_.dwell) break;
      history.emplace_back(t, opening);
      while (history.size() > 2 && history[1].first <= t - settings_.grip_stall_window) {
        history.pop_front();
      }
      if (arms && history.front().first <= t - settings_.grip_stall_window) {
        double lo = opening;
        double hi = opening;
        for (const auto& [when, value] : history) {
          lo = std::min(lo, value);
          hi = std::max(hi, value);
        }
        if (hi - lo < settings_.grip_stall_motion) break;  // stalled on a log
      }
    } else if (clock.Stalled(settings_.plc_clock_stall)) {
      return Fail(MotionFailure::kFault, "PLC scan counter stalled at " +
                                             std::to_string(clock.last()) + " for more than " +
                                             std::to_string(settings_.plc_clock_stall.count()) +
                                             " ms");
    }
    if (SteadyClock::now() > deadline) {
      std::ostringstream why;
      why << "segment '" << segment.segment.name << "': grapple neither closed nor stalled within "
          << std::chrono::duration_cast<std::chrono::milliseconds>(
                 RealTime(segment.grapple_duration + settings_.settle_timeout))
                 .count()
          << " ms; opening " << sample->feedback.joint[kGrapple] << " m";
      return Fail(MotionFailure::kTimeout, why.str());
    }
    std::this_thread::sleep_for(kPollPeriod);
  }
  MotionOutcome done;
  if (const auto measured = Measured()) done.measured = *measured;
  return done;
}

void MotionExecutor::SafeStop() { client_.Deactivate(); }

void MotionExecutor::RequestStop() {
  stop_requested_ = true;
  client_.Deactivate();
}

}  // namespace cranepick::sequencer
