#pragma once

/// @file
/// The motion sequencer: the paper's pick cycle as a state machine over the PLC link and a
/// detection source.

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "kinematics/ik_solver.h"
#include "plc/client.h"
#include "sequencer/config.h"
#include "sequencer/detection_source.h"
#include "sequencer/motion_executor.h"
#include "sequencer/path_planner.h"

namespace cranepick::sequencer {

/// The grasp to command for a detected one: G lowered from the detected surface point to the
/// log's axis (grip.surface_to_axis diameters), but no lower than keeps the jaw tips, open to the
/// grasp's opening, grip.floor_clearance above the floor (z = 0). Position in xy, yaw, opening
/// and centroid are detection's.
kinematics::GraspInW CommandedGrasp(const kinematics::CraneModel& model, const GripSettings& grip,
                                    const DetectedGrasp& detected);

/// How many of the grasps in `tried` (the candidates attempted so far in a run) count as the same
/// grasp as `candidate`: detected centres within detect.same_grasp_radius (m, in W) and yaws
/// within detect.same_grasp_yaw (rad, modulo pi).
int TriesAt(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
            const DetectSettings& detect);

/// Whether `candidate` lies on the log of a grasp in `tried`: its yaw within detect.same_grasp_yaw
/// of that grasp's, its centre within half that log's diameter and detect.same_grasp_radius of
/// the log's axis (the line through the earlier centre across its closing direction, in plan
/// view) and of its height, and at most detect.same_log_length along it.
bool OnATriedLog(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
                 const DetectSettings& detect);

/// How many of the last grasps in `tried`, counted back from the latest to the first on another
/// log, lie on the log of `candidate` (as OnATriedLog recognises it).
int TriesOnLogInARow(const std::vector<DetectedGrasp>& tried, const DetectedGrasp& candidate,
                     const DetectSettings& detect);

/// The order in which the sequencer considers `candidates`: detection's own (best first), with
/// detect.prefer_untried_logs those on a log already tried in the run (OnATriedLog) after all the
/// others, each part in detection's order.
std::vector<int> ChoiceOrder(const std::vector<DetectedGrasp>& tried,
                             const std::vector<DetectedGrasp>& candidates,
                             const DetectSettings& detect);

/// Why the sequencer passes over `candidate` before planning its motion: it failed detection's
/// sanity checks (when detect.sanity_checks is on), the same grasp was tried
/// detect.max_tries_per_grasp times already (TriesAt over `tried`), or, with
/// detect.max_tries_per_log > 0, its log that many times in a row (TriesOnLogInARow). Empty
/// when it may be planned.
std::string SkipBeforePlanning(const std::vector<DetectedGrasp>& tried,
                               const DetectedGrasp& candidate, const DetectSettings& detect);

/// Whether `detection` ends the run as "no grasp": graspd answered NO_GRASP and either the
/// sanity checks count (detect.sanity_checks) or it sent no candidate at all. Without the checks
/// the candidates that failed them are still taken (graspd answers NO_GRASP when none passed).
bool EndsWithNoGrasp(const Detection& detection, const DetectSettings& detect);

/// Why a run ended.
enum class EndReason {
  kNoGrasp,            ///< detection found no grasp candidate: the pile is done
  kAttemptLimit,       ///< the configured number of picks was made
  kNoUsableCandidate,  ///< detections in a row had candidates, none passing checks and IK
  kDetectionFailed,    ///< the detector timed out or failed on every retry
  kMotionFailed,       ///< a motion failed (timeout, PLC fault, lost link): stopped safely
  kPlcUnavailable,     ///< the PLC could not be enabled
  kStopped,            ///< a stop was requested (SIGTERM)
};
std::string_view EndReasonName(EndReason reason);

/// A candidate that was passed over, and why.
struct SkippedCandidate {
  int index = 0;  ///< in the detection's list, best first
  std::string reason;
};

/// What a detection request brought.
struct DetectionRecord {
  DetectionStatus status = DetectionStatus::kError;
  int candidates = 0;
  int requests = 0;  ///< requests made, retries included
  std::string message;
  std::vector<SkippedCandidate> skipped;
  int chosen = -1;  ///< index of the candidate picked, -1 for none
};

/// How a failed motion was made safe.
struct SafeStopRecord {
  MotionFailure failure = MotionFailure::kNone;
  std::string reason;
  std::string segment;          ///< the waypoint being approached
  plc::AxisValues held_at{};    ///< measured configuration at the stop
  bool raised = false;          ///< raised to the safe height afterwards
  bool at_safe_height = false;  ///< held at the safe height at the end (raised, or already there)
  std::string raise_note;       ///< why not, or how it went
};

/// One pick: from the chosen candidate to parked again (or the failure).
struct AttemptRecord {
  int number = 0;     ///< 1-based
  int detection = 0;  ///< index into RunResult::detections
  int candidate_index = 0;
  DetectedGrasp candidate;         ///< as detected
  kinematics::GraspInW commanded;  ///< as commanded (CommandedGrasp)
  bool completed = false;          ///< every segment executed and the crane parked
  std::string last_segment;        ///< the segment reached (or failed in)
  int resumes = 0;                 ///< times it went on after a PLC link loss
  /// A link loss before the grapple closed: the crane parked and the run went on detecting (the
  /// candidate may be chosen again).
  bool abandoned = false;
  double held_opening = 0.0;  ///< grapple opening measured after closing, m
  double seconds = 0.0;       ///< real time from approach to parked
};

struct RunResult {
  EndReason reason = EndReason::kStopped;
  std::string detail;  ///< human-readable, with the cause
  std::vector<DetectionRecord> detections;
  std::vector<AttemptRecord> attempts;
  std::optional<SafeStopRecord> safe_stop;    ///< set when a motion failed and the run ended held
  std::vector<SafeStopRecord> resumed_stops;  ///< safe stops the run went on from, in order
};

/// One phase of a pick, for monitors and the world (`crane/pick_events`).
struct PickEvent {
  std::string run_id;
  int attempt = 0;    ///< 0 for events outside an attempt (detection)
  std::string phase;  ///< detect, approach, close, lift, release, done, failed, resume
  /// The candidate from approach on, its `grasp` as commanded (CommandedGrasp).
  std::optional<DetectedGrasp> grasp;
  std::string outcome;
};

/// Told what the sequencer does, on the sequencer's thread. Keep the callbacks short.
class SequencerObserver {
 public:
  virtual ~SequencerObserver() = default;
  virtual void OnState(std::string_view /*state*/) {}
  virtual void OnPickEvent(const PickEvent& /*event*/) {}
};

/// The pick cycle: park (outside the camera's view) → detect → choose → execute → detect again,
/// until detection finds no grasp or the attempt limit is reached.
///
/// Detect: a request with the configured timeout; a timeout or an ERROR reply is retried up to
/// `detect.retries` times, then the run ends. Choose: candidates in score order; the first that
/// passed detection's sanity checks (unless they are off) and whose whole motion (waypoints
/// from PlanPickAndPlace, every streamed point between them, and the way back to park) has IK
/// solutions, seeded along the chain from the measured configuration, is executed; the others
/// are recorded with the reason. Execute: segment by segment through MotionExecutor. A failed
/// motion is never retried: the crane is held (SafeStop), raised to the safe height if the link
/// comes back and the PLC reports neither an emergency stop nor a limit fault, held again, and
/// the run ends with kMotionFailed.
///
/// The client must be configured (Client::Configure) before Run(); Run() activates it and leaves
/// it deactivated (holding).
class Sequencer final {
 public:
  /// `scan_period`: the PLC's scan period, s (crane.yaml hydraulics.scan_rate_hz).
  Sequencer(SequencerConfig config, kinematics::CraneModel model, plc::Client& client,
            DetectionSource& detector, double scan_period, std::string run_id,
            SequencerObserver* observer = nullptr);
  Sequencer(const Sequencer&) = delete;
  Sequencer& operator=(const Sequencer&) = delete;

  /// Runs until the end; never throws for what the crane or the detector does.
  RunResult Run();

  /// From any thread (a signal handler's helper thread): the crane holds, Run() returns.
  void RequestStop();

  /// The current state's name ("park", "detect", "descend_pick", ...). Thread-safe.
  std::string state() const;
  const std::string& run_id() const { return run_id_; }

 private:
  struct Choice {
    int index = -1;
    PlannedMotion motion;
  };

  void SetState(std::string_view state);
  void Emit(int attempt, std::string_view phase, const std::optional<DetectedGrasp>& grasp,
            std::string outcome);
  /// `parked_s`: when the crane reached park, Unix s (frames must be newer).
  std::optional<Detection> DetectWithRetries(double parked_s, DetectionRecord& record,
                                             std::string& failure);
  Choice Choose(const Detection& detection, DetectionRecord& record);
  /// Executes `motion`; on failure makes the crane safe, fills result.safe_stop, sets `failed`
  /// (when given) to the index of the segment it failed in and returns false.
  bool Execute(const PlannedMotion& motion, int attempt, const std::optional<DetectedGrasp>& grasp,
               RunResult& result, AttemptRecord* record, int* failed = nullptr);
  void MakeSafe(const std::string& segment, const MotionOutcome& outcome, double opening,
                bool holding, RunResult& result);
  /// After the safe stop in result.safe_stop, met in segment `failed` of `motion`: the motion
  /// that goes on from where the crane is held, when recovery.resume_after_link_loss allows it
  /// (docs/reliability.md): the rest of the pick when the grapple holds a log or has released it,
  /// the way to park when it had not closed yet (`abandoned`). nullopt when the run stops held;
  /// `why` says why (empty when resuming is off).
  std::optional<PlannedMotion> Resumption(const PlannedMotion& motion, int failed,
                                          const RunResult& result, bool& abandoned,
                                          std::string& why);
  kinematics::JointVector MeasuredJoints(double* opening) const;

  const SequencerConfig config_;
  const kinematics::IkSolver solver_;
  plc::Client& client_;
  DetectionSource& detector_;
  MotionExecutor executor_;
  const std::string run_id_;
  SequencerObserver* observer_;
  std::vector<DetectedGrasp> tried_;  ///< the candidates attempted in this run
  int resumes_ = 0;                   ///< times this run went on after a link loss
  mutable std::mutex state_mutex_;
  std::string state_ = "idle";
};

}  // namespace cranepick::sequencer
