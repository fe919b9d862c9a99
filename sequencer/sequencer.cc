#include "sequencer/sequencer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include "kinematics/forward_kinematics.h"
#include "kinematics/waypoints.h"

namespace cranepick::sequencer {

namespace {

using namespace std::chrono_literals;
using kinematics::GrappleCommand;
using kinematics::JointVector;

constexpr int kGrapple = static_cast<int>(plc::Axis::kGrapple);

/// Whether `candidate` lies on the log of the earlier grasp `earlier` (OnATriedLog's test).
bool OnTheLogOf(const DetectedGrasp& earlier, const DetectedGrasp& candidate,
                const DetectSettings& detect) {
  if (std::abs(kinematics::GraspYawDifference(earlier.grasp.yaw, candidate.grasp.yaw)) >
      detect.same_grasp_yaw) {
    return false;
  }
  const Eigen::Vector3d d = candidate.grasp.p_WG - earlier.grasp.p_WG;
  const Eigen::Vector2d closing(std::cos(earlier.grasp.yaw), std::sin(earlier.grasp.yaw));
  const Eigen::Vector2d axis(-closing.y(), closing.x());
  const double near = 0.5 * earlier.diameter + detect.same_grasp_radius;
  return std::abs(d.head<2>().dot(closing)) <= near && std::abs(d.z()) <= near &&
         std::abs(d.head<2>().dot(axis)) <= detect.same_log_length;
}

/// The pick event a segment's start announces, if any.
std::string_view PhaseOfSegment(const MotionSegment& segment) {
  if (segment.grapple == GrappleCommand::kClose) return "close";
  if (segment.name == "lift") return "lift";
  if (segment.name == "release") return "release";
  return {};
}

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, value);
  return buffer;
}

}  // namespace

kinematics::GraspInW CommandedGrasp(const kinematics::CraneModel& model, const GripSettings& grip,
                                    const DetectedGrasp& detected) {
  kinematics::GraspInW grasp = detected.grasp;
  double floor_z = 0.0;
  const kinematics::GrappleGeometry& g = model.grapple;
  if (std::isfinite(grasp.opening) && grasp.opening >= g.min_opening &&
      grasp.opening <= g.max_opening) {
    // The jaw tips' depth below G at this opening (any configuration: the grapple hangs plumb).
    const JointVector q = JointVector::Zero();
    const double tips_below_G = kinematics::ComputeGrapplePose(model, q).p_WG.z() -
                                kinematics::ComputeJawTips(model, q, grasp.opening).p_W_first.z();
    floor_z = tips_below_G + grip.floor_clearance;
  }
  const double axis_z = grasp.p_WG.z() - grip.surface_to_axis * detected.diameter;
  grasp.p_WG.z() = std::max(axis_z, floor_z);
  return grasp;
}

int TriesAt(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
            const DetectSettings& detect) {
  int tries = 0;
  for (const DetectedGrasp& earlier : tried) {
    const double distance = (earlier.grasp.p_WG - candidate.grasp.p_WG).norm();
    const double yaw =
        std::abs(kinematics::GraspYawDifference(earlier.grasp.yaw, candidate.grasp.yaw));
    if (distance <= detect.same_grasp_radius && yaw <= detect.same_grasp_yaw) ++tries;
  }
  return tries;
}

bool OnATriedLog(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
                 const DetectSettings& detect) {
  return std::any_of(tried.begin(), tried.end(), [&](const DetectedGrasp& earlier) {
    return OnTheLogOf(earlier, candidate, detect);
  });
}

int TriesOnLogInARow(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
                     const DetectSettings& detect) {
  int tries = 0;
  for (auto earlier = tried.rbegin(); earlier != tried.rend(); ++earlier) {
    if (!OnTheLogOf(*earlier, candidate, detect)) break;
    ++tries;
  }
  return tries;
}

std::vector<int> ChoiceOrder(const std::vector<DetectedGrasp>& tried,
                             const std::vector<DetectedGrasp>& candidates,
                             const DetectSettings& detect) {
  std::vector<int> order(candidates.size());
  for (std::size_t i = 0; i < candidates.size(); ++i) order[i] = static_cast<int>(i);
  if (detect.prefer_untried_logs) {
    std::stable_partition(order.begin(), order.end(), [&](int i) {
      return !OnATriedLog(tried, candidates[static_cast<std::size_t>(i)], detect);
    });
  }
  return order;
}

std::string SkipBeforePlanning(const std::vector<DetectedGrasp>& tried,
                               const DetectedGrasp& candidate, const DetectSettings& detect) {
  if (detect.sanity_checks && !candidate.passed) {
    return "failed the sanity checks: " + candidate.rejection;
  }
  if (const int tries = TriesAt(tried, candidate, detect); tries >= detect.max_tries_per_grasp) {
    return "the same grasp was tried " + std::to_string(tries) + " times in this run";
  }
  if (detect.max_tries_per_log > 0) {
    if (const int tries = TriesOnLogInARow(tried, candidate, detect);
        tries >= detect.max_tries_per_log) {
      return "its log was tried " + std::to_string(tries) + " times in a row";
    }
  }
  return {};
}

bool EndsWithNoGrasp(const Detection& detection, const DetectSettings& detect) {
  return detection.status == DetectionStatus::kNoGrasp &&
         (detect.sanity_checks || detection.candidates.empty());
}

std::string_view EndReasonName(EndReason reason) {
  switch (reason) {
    case EndReason::kNoGrasp:
      return "no_grasp";
    case EndReason::kAttemptLimit:
      return "attempt_limit";
    case EndReason::kNoUsableCandidate:
      return "no_usable_candidate";
    case EndReason::kDetectionFailed:
      return "detection_failed";
    case EndReason::kMotionFailed:
      return "motion_failed";
    case EndReason::kPlcUnavailable:
      return "plc_unavailable";
    case EndReason::kStopped:
      return "stopped";
  }
  return "unknown";
}

std::string_view DetectionStatusName(DetectionStatus status) {
  switch (status) {
    case DetectionStatus::kOk:
      return "OK";
    case DetectionStatus::kNoGrasp:
      return "NO_GRASP";
    case DetectionStatus::kError:
      return "ERROR";
  }
  return "unknown";
}

Sequencer::Sequencer(SequencerConfig config, kinematics::CraneModel model, plc::Client& client,
                     DetectionSource& detector, double scan_period, std::string run_id,
                     SequencerObserver* observer)
    : config_(std::move(config)),
      solver_(model),
      client_(client),
      detector_(detector),
      executor_(client, std::move(model), config_.motion, scan_period, config_.speed),
      run_id_(std::move(run_id)),
      observer_(observer) {}

std::string Sequencer::state() const {
  const std::lock_guard lock(state_mutex_);
  return state_;
}

void Sequencer::SetState(std::string_view state) {
  {
    const std::lock_guard lock(state_mutex_);
    if (state_ == state) return;
    state_ = std::string(state);
  }
  if (observer_ != nullptr) observer_->OnState(state);
}

void Sequencer::Emit(int attempt, std::string_view phase, const std::optional<DetectedGrasp>& grasp,
                     std::string outcome) {
  if (observer_ == nullptr) return;
  observer_->OnPickEvent(
      PickEvent{run_id_, attempt, std::string(phase), grasp, std::move(outcome)});
}

void Sequencer::RequestStop() { executor_.RequestStop(); }

JointVector Sequencer::MeasuredJoints(double* opening) const {
  const auto measured = executor_.Measured();
  if (!measured) throw std::logic_error("sequencer: no PLC feedback");
  JointVector q;
  for (int i = 0; i < kinematics::kNumJoints; ++i) {
    q[i] = solver_.model().limits[i].Clamp((*measured)[i]);
  }
  if (opening != nullptr) {
    *opening = std::clamp((*measured)[kGrapple], solver_.model().grapple.min_opening,
                          solver_.model().grapple.max_opening);
  }
  return q;
}

std::optional<Detection> Sequencer::DetectWithRetries(double parked_s, DetectionRecord& record,
                                                      std::string& failure) {
  const DetectionQuery query{config_.detect.max_candidates, config_.detect.sanity_checks};
  for (int request = 0; request <= config_.detect.retries; ++request) {
    if (executor_.stop_requested()) return std::nullopt;
    if (request > 0) std::this_thread::sleep_for(config_.detect.retry_delay);
    record.requests = request + 1;
    try {
      Detection detection = detector_.Detect(query, config_.detect.timeout);
      if (detection.status == DetectionStatus::kError) {
        failure = "detector answered ERROR: " + detection.message;
      } else if (config_.detect.frame_after_park && detection.frame_stamp_s > 0.0 &&
                 detection.frame_stamp_s < parked_s) {
        failure = "the detector's frame was taken " +
                  Format("%.3f s", parked_s - detection.frame_stamp_s) + " before the crane parked";
      } else {
        return detection;
      }
    } catch (const DetectionTimeout& e) {
      failure = e.what();
    } catch (const std::exception& e) {
      failure = std::string("detection request failed: ") + e.what();
    }
    if (request < config_.detect.retries) {
      // Said as it happens: a graspd that went away and came back shows here, not only at the end.
      Emit(0, "detect", std::nullopt,
           "request " + std::to_string(request + 1) + " failed: " + failure + "; retrying");
    }
  }
  failure += " (after " + std::to_string(record.requests) + " requests)";
  return std::nullopt;
}

Sequencer::Choice Sequencer::Choose(const Detection& detection, DetectionRecord& record) {
  double opening_now = 0.0;
  const JointVector q_now = MeasuredJoints(&opening_now);
  const Eigen::Vector3d p_WG_now = kinematics::ComputeGrapplePose(solver_.model(), q_now).p_WG;
  const double yaw_now = q_now[0] + q_now[4];
  for (const int i : ChoiceOrder(tried_, detection.candidates, config_.detect)) {
    const DetectedGrasp& candidate = detection.candidates[static_cast<std::size_t>(i)];
    if (std::string skip = SkipBeforePlanning(tried_, candidate, config_.detect); !skip.empty()) {
      record.skipped.push_back({i, std::move(skip)});
      continue;
    }
    std::vector<kinematics::Waypoint> waypoints;
    try {
      waypoints = kinematics::PlanPickAndPlace(
          solver_.model(), config_.cell, CommandedGrasp(solver_.model(), config_.grip, candidate),
          p_WG_now);
    } catch (const std::invalid_argument& e) {
      record.skipped.push_back({i, e.what()});
      continue;
    }
    std::string why;
    for (const bool other_yaw : {false, true}) {
      PlannedMotion motion = PlanMotion(solver_, config_.motion, q_now, opening_now,
                                        ToMotionSegments(waypoints, yaw_now, other_yaw));
      if (motion.ok()) {
        const PlannedSegment& last = motion.segments.back();
        PlannedMotion park = PlanMotion(solver_, config_.motion, last.end(), last.segment.opening,
                                        ParkSegments(solver_.model(), config_.cell, last.end(),
                                                     config_.park, last.segment.opening, false));
        if (park.ok()) {
          for (PlannedSegment& s : park.segments) motion.segments.push_back(std::move(s));
          record.chosen = i;
          tried_.push_back(candidate);
          return Choice{i, std::move(motion)};
        }
        motion.failure = "way back to park: " + park.failure;
      }
      if (why.empty()) why = motion.failure;
    }
    record.skipped.push_back({i, "no IK solution along the path: " + why});
  }
  return Choice{};
}

bool Sequencer::Execute(const PlannedMotion& motion, int attempt,
                        const std::optional<DetectedGrasp>& grasp, RunResult& result,
                        AttemptRecord* record, int* failed) {
  double opening = 0.0;
  MeasuredJoints(&opening);
  bool holding = false;
  for (std::size_t index = 0; index < motion.segments.size(); ++index) {
    const PlannedSegment& segment = motion.segments[index];
    SetState(segment.segment.name);
    if (record != nullptr) record->last_segment = segment.segment.name;
    const std::string_view phase = PhaseOfSegment(segment.segment);
    if (!phase.empty() && attempt > 0) {
      std::string outcome = "commanded";
      if (phase == "lift" && record != nullptr) {
        outcome = "grapple closed to " + Format("%.3f m", record->held_opening);
      }
      Emit(attempt, phase, grasp, outcome);
    }
    const MotionOutcome outcome = executor_.Execute(segment);
    if (!outcome.ok()) {
      if (attempt > 0) {
        Emit(attempt, "failed", grasp,
             std::string(MotionFailureName(outcome.failure)) + ": " + outcome.reason);
      }
      MakeSafe(
          segment.segment.name, outcome, segment.segment.opening,
          holding || segment.segment.holding || segment.segment.grapple == GrappleCommand::kClose,
          result);
      if (failed != nullptr) *failed = static_cast<int>(index);
      return false;
    }
    opening = segment.segment.opening;
    holding = segment.segment.holding;
    if (segment.segment.grapple == GrappleCommand::kClose) {
      holding = true;
      if (record != nullptr) record->held_opening = outcome.measured[kGrapple];
    }
  }
  return true;
}

void Sequencer::MakeSafe(const std::string& segment, const MotionOutcome& outcome, double opening,
                         bool holding, RunResult& result) {
  executor_.SafeStop();
  SetState("stopped");
  SafeStopRecord stop;
  stop.failure = outcome.failure;
  stop.reason = outcome.reason;
  stop.segment = segment;
  stop.held_at = outcome.measured;
  const auto note = [&](std::string text) {
    stop.raise_note = std::move(text);
    result.safe_stop = stop;
  };
  if (executor_.stop_requested()) return note("not raised: stop requested");
  if (!config_.recovery.raise_after_stop)
    return note("not raised: recovery.raise_after_stop is off");
  const auto link_up = [this] { return client_.state() != plc::LinkState::kLinkLost; };
  const auto until = plc::SteadyClock::now() + config_.recovery.reconnect_wait;
  while (!link_up() && plc::SteadyClock::now() < until) std::this_thread::sleep_for(5ms);
  if (!link_up()) {
    return note("not raised: the PLC link is still down after " +
                std::to_string(config_.recovery.reconnect_wait.count()) +
                " ms (the PLC's watchdog holds the crane)");
  }
  // A fresh sample after the reconnect tells what the PLC reports now.
  const auto sample = client_.LatestFeedback();
  if (!sample) return note("not raised: no feedback from the PLC");
  const std::uint16_t blocking = plc::status::kEmergencyStop | plc::status::kLimitFault;
  if ((sample->feedback.status & blocking) != 0) {
    return note((sample->feedback.status & plc::status::kEmergencyStop) != 0
                    ? "not raised: the PLC reports an emergency stop"
                    : "not raised: the PLC reports a limit fault");
  }
  const JointVector q = MeasuredJoints(nullptr);
  stop.held_at = sample->feedback.joint;
  if (kinematics::ComputeGrapplePose(solver_.model(), q).p_WG.z() >=
      config_.cell.safe_height - config_.motion.path_step) {
    stop.at_safe_height = true;
    return note("not raised: already at the safe height");
  }
  PlannedMotion raise =
      PlanMotion(solver_, config_.motion, q, opening,
                 {RaiseSegment(solver_.model(), config_.cell, q, opening, holding)});
  if (!raise.ok()) return note("not raised: " + raise.failure);
  const std::string activated = client_.Activate(config_.plc.activate_timeout);
  if (!activated.empty()) return note("not raised: " + activated);
  SetState("raise");
  const MotionOutcome raised = executor_.Execute(raise.segments.front());
  executor_.SafeStop();
  SetState("stopped");
  stop.raised = raised.ok();
  stop.at_safe_height = raised.ok();
  return note(raised.ok() ? "raised to the safe height and held there"
                          : "raise failed: " + std::string(MotionFailureName(raised.failure)) +
                                ": " + raised.reason);
}

std::optional<PlannedMotion> Sequencer::Resumption(const PlannedMotion& motion, int failed,
                                                   const RunResult& result, bool& abandoned,
                                                   std::string& why) {
  abandoned = false;
  why.clear();
  const int allowed = config_.recovery.resume_after_link_loss;
  if (allowed == 0 || !result.safe_stop || executor_.stop_requested()) return std::nullopt;
  const SafeStopRecord& stop = *result.safe_stop;
  if (stop.failure != MotionFailure::kLinkLost) {
    why = "not resumed: only a PLC link loss is (this was " +
          std::string(MotionFailureName(stop.failure)) + ")";
    return std::nullopt;
  }
  if (resumes_ >= allowed) {
    why = "not resumed: " + std::to_string(resumes_) +
          " resumes used (recovery.resume_after_link_loss)";
    return std::nullopt;
  }
  if (!stop.at_safe_height) {
    why = "not resumed: the crane is not held at the safe height";
    return std::nullopt;
  }
  if (failed < 0 || failed >= static_cast<int>(motion.segments.size())) return std::nullopt;
  const MotionSegment& at = motion.segments[static_cast<std::size_t>(failed)].segment;
  // A grapple that was closing or opening may hold a log half-gripped: a person looks first.
  if (at.grapple != GrappleCommand::kHold) {
    why = "not resumed: the grapple was " +
          std::string(at.grapple == GrappleCommand::kClose ? "closing" : "opening") + " in '" +
          at.name + "'";
    return std::nullopt;
  }
  bool gripped = false;
  for (int i = 0; i < failed; ++i) {
    if (motion.segments[static_cast<std::size_t>(i)].segment.grapple == GrappleCommand::kClose) {
      gripped = true;
    }
  }
  double opening = 0.0;
  const JointVector q = MeasuredJoints(&opening);
  std::vector<MotionSegment> rest;
  if (!gripped && !at.holding) {
    // Nothing held yet: park and detect again (the pile may have been disturbed meanwhile).
    abandoned = true;
    rest = ParkSegments(solver_.model(), config_.cell, q, config_.park, opening, false);
  } else {
    // The log held (or already released): the pick's own segments from the one it stopped in,
    // planned from where the crane stands; the first setpoint is the measured configuration.
    for (std::size_t i = static_cast<std::size_t>(failed); i < motion.segments.size(); ++i) {
      rest.push_back(motion.segments[i].segment);
    }
  }
  PlannedMotion next = PlanMotion(solver_, config_.motion, q, opening, rest);
  if (!next.ok()) {
    why = "not resumed: " + next.failure;
    return std::nullopt;
  }
  const std::string activated = client_.Activate(config_.plc.activate_timeout);
  if (!activated.empty()) {
    why = "not resumed: " + activated;
    return std::nullopt;
  }
  return next;
}

RunResult Sequencer::Run() {
  RunResult result;
  tried_.clear();
  resumes_ = 0;
  const auto end = [&](EndReason reason, std::string detail) {
    result.reason = reason;
    result.detail = std::move(detail);
    executor_.SafeStop();
    SetState(reason == EndReason::kMotionFailed ? "stopped" : "done");
    return result;
  };
  SetState("activate");
  const std::string activated = client_.Activate(config_.plc.activate_timeout);
  if (!activated.empty()) return end(EndReason::kPlcUnavailable, activated);

  SetState("park");
  double opening = 0.0;
  JointVector q = MeasuredJoints(&opening);
  const PlannedMotion park =
      PlanMotion(solver_, config_.motion, q, opening,
                 ParkSegments(solver_.model(), config_.cell, q, config_.park, opening, false));
  if (!park.ok())
    return end(EndReason::kMotionFailed, "cannot plan the way to park: " + park.failure);
  if (!Execute(park, 0, std::nullopt, result, nullptr)) {
    return end(executor_.stop_requested() ? EndReason::kStopped : EndReason::kMotionFailed,
               "on the way to park: " + result.safe_stop->reason);
  }

  double parked_s = UnixNow();
  int unusable = 0;
  while (true) {
    if (executor_.stop_requested()) return end(EndReason::kStopped, "stop requested");
    if (config_.max_attempts > 0 &&
        static_cast<int>(result.attempts.size()) >= config_.max_attempts) {
      return end(EndReason::kAttemptLimit,
                 std::to_string(result.attempts.size()) + " attempts made (run.max_attempts)");
    }
    SetState("detect");
    std::this_thread::sleep_for(std::chrono::milliseconds(
        static_cast<std::int64_t>(std::ceil(config_.detect.settle * 1000.0 / config_.speed))));
    DetectionRecord record;
    std::string failure;
    const std::optional<Detection> detection = DetectWithRetries(parked_s, record, failure);
    if (!detection) {
      result.detections.push_back(record);
      if (executor_.stop_requested()) return end(EndReason::kStopped, "stop requested");
      Emit(0, "detect", std::nullopt, "failed: " + failure);
      return end(EndReason::kDetectionFailed, failure);
    }
    record.status = detection->status;
    record.candidates = static_cast<int>(detection->candidates.size());
    record.message = detection->message;
    if (EndsWithNoGrasp(*detection, config_.detect)) {
      result.detections.push_back(record);
      Emit(0, "detect", std::nullopt, "NO_GRASP");
      return end(EndReason::kNoGrasp, "detection found no grasp candidate after " +
                                          std::to_string(result.attempts.size()) + " attempts");
    }
    SetState("plan");
    Choice choice = Choose(*detection, record);
    result.detections.push_back(record);
    Emit(0, "detect", std::nullopt,
         "OK: " + std::to_string(record.candidates) + " candidates, " +
             (choice.index >= 0 ? "chose " + std::to_string(choice.index) : "none usable"));
    if (choice.index < 0) {
      if (++unusable >= config_.detect.max_unusable_detections) {
        std::string detail =
            std::to_string(unusable) + " detections in a row without a usable candidate";
        if (!record.skipped.empty()) detail += "; last: " + record.skipped.front().reason;
        return end(EndReason::kNoUsableCandidate, detail);
      }
      continue;
    }
    unusable = 0;
    AttemptRecord attempt;
    attempt.number = static_cast<int>(result.attempts.size()) + 1;
    attempt.detection = static_cast<int>(result.detections.size()) - 1;
    attempt.candidate_index = choice.index;
    attempt.candidate = detection->candidates[choice.index];
    attempt.commanded = CommandedGrasp(solver_.model(), config_.grip, attempt.candidate);
    DetectedGrasp commanded = attempt.candidate;
    commanded.grasp = attempt.commanded;
    const auto started = plc::SteadyClock::now();
    Emit(attempt.number, "approach", commanded,
         "candidate " + std::to_string(choice.index) +
             Format(", score %.3f", attempt.candidate.score));
    int failed = -1;
    bool done = Execute(choice.motion, attempt.number, commanded, result, &attempt, &failed);
    PlannedMotion resumed;
    const PlannedMotion* executing = &choice.motion;
    while (!done) {
      bool abandoned = false;
      std::string why;
      std::optional<PlannedMotion> next = Resumption(*executing, failed, result, abandoned, why);
      if (!next) {
        if (!why.empty()) result.safe_stop->raise_note += "; " + why;
        break;
      }
      ++resumes_;
      ++attempt.resumes;
      const std::string stopped_in = result.safe_stop->segment;
      result.resumed_stops.push_back(*result.safe_stop);
      result.safe_stop.reset();
      if (abandoned) {
        attempt.abandoned = true;
        tried_.pop_back();  // the grasp was never tried: it may be chosen again
      }
      Emit(attempt.number, "resume", commanded,
           "resuming (" + std::to_string(resumes_) + " of " +
               std::to_string(config_.recovery.resume_after_link_loss) + "): " +
               (abandoned ? "to park, nothing held; the pile is detected again"
                          : "the pick goes on from '" + stopped_in + "'"));
      resumed = std::move(*next);
      executing = &resumed;
      failed = -1;
      done = Execute(resumed, abandoned ? 0 : attempt.number, commanded, result,
                     abandoned ? nullptr : &attempt, &failed);
      if (done && abandoned) break;
    }
    attempt.seconds = std::chrono::duration<double>(plc::SteadyClock::now() - started).count();
    attempt.completed = done && !attempt.abandoned;
    result.attempts.push_back(attempt);
    if (attempt.abandoned && done) {
      parked_s = UnixNow();
      continue;
    }
    if (!done) {
      return end(executor_.stop_requested() ? EndReason::kStopped : EndReason::kMotionFailed,
                 "attempt " + std::to_string(attempt.number) + ", segment '" +
                     result.safe_stop->segment + "': " + result.safe_stop->reason);
    }
    parked_s = UnixNow();
    Emit(attempt.number, "done", commanded, "parked");
  }
}

}  // namespace cranepick::sequencer
