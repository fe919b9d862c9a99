// The sequencer against the real PLC emulator over loopback TCP: whole runs with a scripted
// detector, the recorded trajectory, link cuts, infeasible candidates and the attempt limit.

#include "sequencer/sequencer.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <numbers>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "kinematics/waypoints.h"
#include "plc/client.h"
#include "tests/sequencer/sequencer_test_support.h"

namespace cranepick::sequencer {
namespace {

using ::testing::HasSubstr;
using namespace testing;  // NOLINT(google-build-using-namespace)

/// Events as the observer saw them.
class EventLog final : public SequencerObserver {
 public:
  void OnState(std::string_view state) override {
    const std::lock_guard lock(mutex_);
    states_.emplace_back(state);
  }
  void OnPickEvent(const PickEvent& event) override {
    const std::lock_guard lock(mutex_);
    events_.push_back(event);
  }
  std::vector<std::string> phases() const {
    const std::lock_guard lock(mutex_);
    std::vector<std::string> out;
    for (const PickEvent& e : events_) out.push_back(e.phase);
    return out;
  }
  std::vector<PickEvent> events() const {
    const std::lock_guard lock(mutex_);
    return events_;
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> states_;
  std::vector<PickEvent> events_;
};

class SequencerRunTest : public ::testing::Test {
 protected:
  /// Configures a client on the emulator and makes a sequencer over `detector`.
  void Make(DetectionSource& detector) {
    client_ = std::make_unique<plc::Client>(MakeClientOptions(config_, model_));
    ASSERT_EQ(client_->Configure(5s), "");
    sequencer_ =
        std::make_unique<Sequencer>(config_, model_, *client_, detector,
                                    emulator_.core().config().scan_period, "test-run", &events_);
    recorder_ = std::make_unique<TrajectoryRecorder>(emulator_.core(), model_, sequencer_.get());
  }

  RunResult RunToEnd() {
    RunResult result = sequencer_->Run();
    recorder_->Stop();
    return result;
  }

  /// The waypoints the sequencer plans for `grasp` from park (the pick and place points).
  std::vector<kinematics::Waypoint> PlanFromPark(const DetectedGrasp& grasp) const {
    const Eigen::Vector3d p_park = kinematics::ComputeGrapplePose(model_, config_.park).p_WG;
    return kinematics::PlanPickAndPlace(model_, config_.cell, Commanded(grasp), p_park);
  }

  /// Where the sequencer sends G for a detected grasp.
  kinematics::GraspInW Commanded(const DetectedGrasp& grasp) const {
    return CommandedGrasp(model_, config_.grip, grasp);
  }

  static const kinematics::Waypoint& Find(const std::vector<kinematics::Waypoint>& plan,
                                          const std::string& name) {
    for (const kinematics::Waypoint& w : plan) {
      if (w.name == name) return w;
    }
    throw std::runtime_error("no waypoint " + name);
  }

  kinematics::CraneModel model_ = DefaultCrane();
  Emulator emulator_;
  SequencerConfig config_ = TestConfig(model_, emulator_.port());
  EventLog events_;
  std::unique_ptr<plc::Client> client_;
  std::unique_ptr<Sequencer> sequencer_;
  std::unique_ptr<TrajectoryRecorder> recorder_;
};

// Horizontal distance within which G counts as over a descent point, and how far below the safe
// height G may sag before that counts as being below it. The joint tolerances (0.3° at up to
// 1.3 m) allow about 7 mm; the P-loops' lag on the way a little more.
constexpr double kOverPointTolerance = 0.02;   // m
constexpr double kSafeHeightTolerance = 0.02;  // m
// G counts as having reached a point within this: the in-position tolerances allow up to about
// 8 mm at full reach, the P-loops settle within their deadbands (2 to 3 mm).
constexpr double kReached = 0.01;  // m

TEST_F(SequencerRunTest, PicksAndPlacesOneLogThenEndsOnNoGrasp) {
  // A log 6 cm thick, seen at 10 cm: G goes down to its axis, 2.6 cm below the detected point.
  DetectedGrasp grasp = Grasp({1.25, 0.10, 0.10}, 30 * kDeg);
  grasp.diameter = 0.06;
  ScriptedDetector detector({Found({grasp})});
  Make(detector);
  const RunResult result = RunToEnd();

  EXPECT_EQ(result.reason, EndReason::kNoGrasp) << result.detail;
  ASSERT_EQ(result.attempts.size(), 1u) << result.detail;
  EXPECT_TRUE(result.attempts[0].completed);
  EXPECT_EQ(result.attempts[0].last_segment, "park");
  EXPECT_FALSE(result.safe_stop.has_value());
  EXPECT_EQ(detector.requests(), 2);
  ASSERT_EQ(result.detections.size(), 2u);
  EXPECT_EQ(result.detections[1].status, DetectionStatus::kNoGrasp);

  // The recorded motion reached the grasp with the grapple open, closed there (on nothing: the
  // world is empty), reached the release point over the container and ended at park.
  const std::vector<TrajectorySample> samples = recorder_->samples();
  ASSERT_FALSE(samples.empty());
  const auto plan = PlanFromPark(grasp);
  const Eigen::Vector3d p_pick = Commanded(grasp).p_WG;
  ASSERT_NEAR(p_pick.z(), 0.10 - config_.grip.surface_to_axis * 0.06, 1e-12);
  EXPECT_LT(ClosestApproach(samples, p_pick), kReached);
  double lowest_at_pick = std::numeric_limits<double>::infinity();
  for (const TrajectorySample& s : samples) {
    if ((s.p_WG - p_pick).head<2>().norm() < kOverPointTolerance) {
      lowest_at_pick = std::min(lowest_at_pick, s.p_WG.z());
    }
  }
  EXPECT_LT(lowest_at_pick, grasp.grasp.p_WG.z() - 0.02) << "G stopped at the surface";
  EXPECT_LT(ClosestApproach(samples, Find(plan, "release").target.p_WG), kReached);
  bool closed_at_pick = false;
  bool opened_at_release = false;
  for (const TrajectorySample& s : samples) {
    if ((s.p_WG - p_pick).norm() < kReached && s.opening < 0.01) closed_at_pick = true;
    if ((s.p_WG - Find(plan, "release").target.p_WG).norm() < kReached &&
        std::abs(s.opening - grasp.grasp.opening) < 0.01) {
      opened_at_release = true;
    }
  }
  EXPECT_TRUE(closed_at_pick);
  EXPECT_TRUE(opened_at_release);
  const Eigen::Vector3d p_park = kinematics::ComputeGrapplePose(model_, config_.park).p_WG;
  EXPECT_LT((samples.back().p_WG - p_park).norm(), kReached);

  // One event per phase, in order, the commanded grasp on the close.
  EXPECT_THAT(events_.phases(), ::testing::ElementsAre("detect", "approach", "close", "lift",
                                                       "release", "done", "detect"));
  for (const PickEvent& e : events_.events()) {
    if (e.phase != "close") continue;
    ASSERT_TRUE(e.grasp.has_value());
    EXPECT_EQ(e.grasp->grasp.p_WG, p_pick);
    EXPECT_EQ(e.attempt, 1);
    EXPECT_EQ(e.run_id, "test-run");
  }
}

/// Whether G at `p` is over the container (its outside footprint in the cell layout).
bool OverContainer(const kinematics::CellLayout& cell, const Eigen::Vector3d& p) {
  const Eigen::Vector2d d = p.head<2>() - cell.p_W_container.head<2>();
  const Eigen::Vector2d local = Eigen::Rotation2Dd(-cell.container_yaw) * d;
  return std::abs(local.x()) <= cell.container_size.x() / 2.0 &&
         std::abs(local.y()) <= cell.container_size.y() / 2.0;
}

TEST_F(SequencerRunTest, MovesSidewaysOnlyAtTheSafeHeightOnTheRecordedTrajectory) {
  // A grasp whose log must turn at the container, its centroid off the grasp centre.
  const DetectedGrasp grasp = Grasp({1.10, -0.25, 0.05}, 110 * kDeg, 0.12, -0.08);
  ScriptedDetector detector({Found({grasp})});
  Make(detector);
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return recorder_->latest().has_value(); }, 10s));
  const Eigen::Vector3d p_start = recorder_->latest()->p_WG;
  const RunResult result = RunToEnd();
  ASSERT_EQ(result.reason, EndReason::kNoGrasp) << result.detail;
  const std::vector<TrajectorySample> samples = recorder_->samples();
  ASSERT_GT(samples.size(), 100u);

  // Below the safe height (less its tolerance) G is only ever on the vertical over the start,
  // over the pick point, or over the container.
  const double low = config_.cell.safe_height - kSafeHeightTolerance;
  double sag = 0.0;
  int below = 0;
  bool picking = false;  // from the first detection on (the first park starts below)
  for (const TrajectorySample& s : samples) {
    picking = picking || s.state == "detect";
    if (picking && (s.state == "above_pick" || s.state == "above_container" || s.state == "park")) {
      sag = std::max(sag, config_.cell.safe_height - s.p_WG.z());
    }
    if (s.p_WG.z() >= low) continue;
    ++below;
    const bool over_start = (s.p_WG - p_start).head<2>().norm() < kOverPointTolerance;
    const bool over_pick = (s.p_WG - grasp.grasp.p_WG).head<2>().norm() < kOverPointTolerance;
    const bool over_container = OverContainer(config_.cell, s.p_WG);
    EXPECT_TRUE(over_start || over_pick || over_container)
        << "G at (" << s.p_WG.transpose() << ") below the safe height in state " << s.state
        << " at PLC time " << s.t;
  }
  EXPECT_GT(below, 100) << "the crane never went down";
  std::printf("largest sag below the safe height on sideways moves: %.1f mm\n", sag * 1e3);

  // Before it went down at the pick, the grapple was open to the optimised width and turned to
  // the grasp yaw.
  const auto first_low_at_pick =
      std::find_if(samples.begin(), samples.end(), [&](const TrajectorySample& s) {
        return s.p_WG.z() < low &&
               (s.p_WG - grasp.grasp.p_WG).head<2>().norm() < kOverPointTolerance;
      });
  ASSERT_NE(first_low_at_pick, samples.end());
  EXPECT_NEAR(first_low_at_pick->opening, grasp.grasp.opening, 0.01);
  EXPECT_NEAR(kinematics::GraspYawDifference(first_low_at_pick->yaw, grasp.grasp.yaw), 0.0,
              2 * kDeg);

  // The log turned with the grapple lands centred and along the container's long axis: the
  // physical turn between closing and releasing carries the grasp-to-centroid vector.
  const auto plan = PlanFromPark(grasp);
  const TrajectorySample* at_grip = nullptr;
  const TrajectorySample* at_release = nullptr;
  for (const TrajectorySample& s : samples) {
    if (s.state == "grip" && at_grip == nullptr) at_grip = &s;
    if (s.state == "release" && at_release == nullptr) at_release = &s;
  }
  ASSERT_NE(at_grip, nullptr);
  ASSERT_NE(at_release, nullptr);
  EXPECT_LT((at_release->p_WG - Find(plan, "release").target.p_WG).norm(), kReached);
  const double turn = kinematics::WrapAngle(at_release->yaw - at_grip->yaw);
  const Eigen::Vector2d offset = (grasp.grasp.p_W_centroid - grasp.grasp.p_WG).head<2>();
  const Eigen::Vector2d centroid = at_release->p_WG.head<2>() + Eigen::Rotation2Dd(turn) * offset;
  EXPECT_LT((centroid - config_.cell.p_W_container.head<2>()).norm(), 0.015)
      << "log centroid lands at (" << centroid.transpose() << ")";
  const double log_axis = at_release->yaw + std::numbers::pi / 2.0;
  EXPECT_NEAR(kinematics::GraspYawDifference(log_axis, config_.cell.container_yaw), 0.0, 2 * kDeg);
}

TEST_F(SequencerRunTest, SkipsCandidatesThatFailTheChecksOrHaveNoIkSolution) {
  DetectedGrasp rejected = Grasp({1.20, 0.0, 0.04}, 0.0);
  rejected.passed = false;
  rejected.rejection = "two pieces under the jaws";
  const DetectedGrasp out_of_reach = Grasp({2.60, 0.0, 0.04}, 0.0);
  const DetectedGrasp reachable = Grasp({1.00, 0.20, 0.04}, 60 * kDeg);
  ScriptedDetector detector({Found({rejected, out_of_reach, reachable})});
  Make(detector);
  const RunResult result = RunToEnd();

  ASSERT_EQ(result.reason, EndReason::kNoGrasp) << result.detail;
  ASSERT_EQ(result.attempts.size(), 1u);
  EXPECT_EQ(result.attempts[0].candidate_index, 2);
  EXPECT_TRUE(result.attempts[0].completed);
  const DetectionRecord& detection = result.detections.at(0);
  EXPECT_EQ(detection.chosen, 2);
  ASSERT_EQ(detection.skipped.size(), 2u);
  EXPECT_EQ(detection.skipped[0].index, 0);
  EXPECT_THAT(detection.skipped[0].reason, HasSubstr("two pieces under the jaws"));
  EXPECT_EQ(detection.skipped[1].index, 1);
  EXPECT_THAT(detection.skipped[1].reason, HasSubstr("no IK solution"));
  const std::vector<TrajectorySample> samples = recorder_->samples();
  EXPECT_LT(ClosestApproach(samples, Commanded(reachable).p_WG), kReached);
  EXPECT_GT(ClosestApproach(samples, Commanded(rejected).p_WG), 0.10);
}

TEST_F(SequencerRunTest, EndsAtTheAttemptLimit) {
  config_.max_attempts = 2;
  config_.detect.max_tries_per_grasp = 3;  // the limit under test is the attempts', not the grasp's
  // A detector that would find this grasp for ever (the empty world never changes).
  ScriptedDetector detector({Found({Grasp({1.25, 0.10, 0.04}, 30 * kDeg)})}, /*repeat=*/true);
  Make(detector);
  const RunResult result = RunToEnd();
  EXPECT_EQ(result.reason, EndReason::kAttemptLimit) << result.detail;
  EXPECT_EQ(result.attempts.size(), 2u);
  EXPECT_EQ(detector.requests(), 2);
  for (const AttemptRecord& a : result.attempts) EXPECT_TRUE(a.completed) << a.number;
}

TEST_F(SequencerRunTest, TriesTheSameGraspOnlyAsOftenAsConfigured) {
  config_.detect.max_tries_per_grasp = 2;
  config_.detect.max_tries_per_log = 0;  // the limit under test is the grasp's, not the log's
  // The empty world never changes, so the detector offers the same grasp for ever (up to a few
  // mm and degrees of detection noise); a second candidate a log's width away stays usable once.
  const DetectedGrasp same = Grasp({1.25, 0.10, 0.04}, 30 * kDeg);
  const DetectedGrasp jittered = Grasp({1.26, 0.095, 0.04}, 208 * kDeg);  // yaw modulo 180 deg
  const DetectedGrasp neighbour = Grasp({1.25, 0.18, 0.04}, 30 * kDeg);
  ScriptedDetector detector({Found({same}), Found({jittered, neighbour}), Found({same, neighbour})},
                            /*repeat=*/true);
  Make(detector);
  const RunResult result = RunToEnd();
  // same, jittered (its second try), neighbour twice (the same grasp skipped each time), then
  // nothing is left to try
  ASSERT_EQ(result.attempts.size(), 4u) << result.detail;
  EXPECT_EQ(result.attempts[0].candidate_index, 0);
  EXPECT_EQ(result.attempts[1].candidate_index, 0);
  EXPECT_EQ(result.attempts[2].candidate_index, 1);
  EXPECT_EQ(result.attempts[3].candidate_index, 1);
  EXPECT_EQ(result.reason, EndReason::kNoUsableCandidate) << result.detail;
  EXPECT_THAT(result.detail, HasSubstr("tried"));
}

TEST(ChoiceOrder, CandidatesOnATriedLogComeAfterTheOthers) {
  DetectSettings detect;
  // The log of the earlier attempt runs across its closing direction (yaw 30°): along 120°.
  const DetectedGrasp earlier = Grasp({1.25, 0.10, 0.04}, 30 * kDeg);
  const Eigen::Vector3d along(std::cos(120 * kDeg), std::sin(120 * kDeg), 0.0);
  const Eigen::Vector3d across(std::cos(30 * kDeg), std::sin(30 * kDeg), 0.0);
  const std::vector<DetectedGrasp> candidates = {
      Grasp(earlier.grasp.p_WG + 0.30 * along, 210 * kDeg),  // the same log, farther on
      Grasp(earlier.grasp.p_WG + 0.09 * across, 30 * kDeg),  // the neighbour beside it
      Grasp(earlier.grasp.p_WG + 0.10 * along, 120 * kDeg),  // a log crossing it
      Grasp(earlier.grasp.p_WG + Eigen::Vector3d(0, 0, -0.06), 30 * kDeg),  // the log under it
      Grasp(earlier.grasp.p_WG + 1.20 * along, 30 * kDeg),                  // beyond a log's length
  };
  const std::vector<DetectedGrasp> tried = {earlier};
  EXPECT_TRUE(OnATriedLog(tried, candidates[0], detect));
  for (std::size_t i = 1; i < candidates.size(); ++i) {
    EXPECT_FALSE(OnATriedLog(tried, candidates[i], detect)) << i;
  }
  EXPECT_FALSE(OnATriedLog({}, candidates[0], detect));
  // Off (the default): detection's order.
  EXPECT_EQ(ChoiceOrder(tried, candidates, detect), (std::vector<int>{0, 1, 2, 3, 4}));
  detect.prefer_untried_logs = true;
  EXPECT_EQ(ChoiceOrder(tried, candidates, detect), (std::vector<int>{1, 2, 3, 4, 0}));
  EXPECT_EQ(ChoiceOrder({}, candidates, detect), (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(TriesOnLogInARow, CountsTheLatestTriesOnTheCandidatesLogAndSkipsItAtTheLimit) {
  DetectSettings detect;
  // One log running along W y, tried at 0.10, then its neighbour, then the log twice more.
  const DetectedGrasp log_at_10 = Grasp({1.25, 0.10, 0.04}, 0.0);
  const DetectedGrasp neighbour = Grasp({1.40, 0.10, 0.04}, 0.0);
  std::vector<DetectedGrasp> tried = {log_at_10, neighbour, Grasp({1.25, 0.35, 0.04}, 0.0),
                                      Grasp({1.25, 0.20, 0.04}, 0.0)};
  const DetectedGrasp on_it = Grasp({1.25, -0.15, 0.04}, 0.0);
  const DetectedGrasp beside = Grasp({1.40, 0.30, 0.04}, 0.0);
  const DetectedGrasp elsewhere = Grasp({1.60, 0.10, 0.04}, 0.0);
  EXPECT_EQ(TriesOnLogInARow(tried, on_it, detect), 2);  // the try before the neighbour's not
  EXPECT_EQ(TriesOnLogInARow(tried, beside, detect), 0);
  EXPECT_EQ(TriesOnLogInARow(tried, elsewhere, detect), 0);
  EXPECT_EQ(TriesOnLogInARow({}, on_it, detect), 0);
  // Off (the default) nothing is skipped for its log; at 2 the log tried twice in a row is.
  EXPECT_EQ(SkipBeforePlanning(tried, on_it, detect), "");
  detect.max_tries_per_log = 2;
  EXPECT_EQ(SkipBeforePlanning(tried, on_it, detect), "its log was tried 2 times in a row");
  EXPECT_EQ(SkipBeforePlanning(tried, beside, detect), "");
  EXPECT_EQ(SkipBeforePlanning(tried, elsewhere, detect), "");
  // An attempt on another log since (it may have freed this one) lets the log be tried again.
  tried.push_back(elsewhere);
  EXPECT_EQ(TriesOnLogInARow(tried, on_it, detect), 0);
  EXPECT_EQ(SkipBeforePlanning(tried, on_it, detect), "");
}

TEST_F(SequencerRunTest, ALogTriedAsOftenAsAllowedIsLeftAndTheRunEndsForAPerson) {
  config_.max_attempts = 5;
  config_.detect.max_tries_per_log = 2;
  // The empty world never changes: the detector offers the one log at a new point along it every
  // time (no grasp is the same twice).
  ScriptedDetector detector(
      {Found({Grasp({1.25, 0.10, 0.04}, 0.0)}), Found({Grasp({1.25, 0.25, 0.04}, 0.0)}),
       Found({Grasp({1.25, -0.05, 0.04}, 0.0)})},
      /*repeat=*/true);
  Make(detector);
  const RunResult result = RunToEnd();
  ASSERT_EQ(result.attempts.size(), 2u) << result.detail;
  EXPECT_EQ(result.reason, EndReason::kNoUsableCandidate) << result.detail;
  EXPECT_THAT(result.detail, HasSubstr("its log was tried 2 times in a row"));
}

TEST_F(SequencerRunTest, WithPreferUntriedLogsAnotherLogIsTakenBeforeTheTriedOneAgain) {
  config_.max_attempts = 2;
  config_.detect.prefer_untried_logs = true;
  // The empty world never changes: the first grasp's log is offered again 0.2 m along it, first.
  const DetectedGrasp first = Grasp({1.25, 0.10, 0.04}, 0.0);  // the log runs along W y
  const DetectedGrasp same_log = Grasp({1.25, 0.30, 0.04}, 0.0);
  const DetectedGrasp other_log = Grasp({1.40, 0.10, 0.04}, 0.0);
  ScriptedDetector detector({Found({first}), Found({same_log, other_log})}, /*repeat=*/true);
  Make(detector);
  const RunResult result = RunToEnd();
  ASSERT_EQ(result.attempts.size(), 2u) << result.detail;
  EXPECT_EQ(result.attempts[0].candidate_index, 0);
  EXPECT_EQ(result.attempts[1].candidate_index, 1);  // the other log, though ranked second
}

TEST(EndsWithNoGrasp, WithoutTheChecksRejectedCandidatesAreStillTaken) {
  DetectSettings detect;
  Detection none;
  none.status = DetectionStatus::kNoGrasp;
  Detection rejected_only = none;
  DetectedGrasp rejected;
  rejected.passed = false;
  rejected.rejection = "mask in 2 pieces: log occluded";
  rejected_only.candidates.push_back(rejected);
  Detection ok = rejected_only;
  ok.status = DetectionStatus::kOk;

  detect.sanity_checks = true;
  EXPECT_TRUE(EndsWithNoGrasp(none, detect));
  EXPECT_TRUE(EndsWithNoGrasp(rejected_only, detect));
  EXPECT_FALSE(EndsWithNoGrasp(ok, detect));
  detect.sanity_checks = false;
  EXPECT_TRUE(EndsWithNoGrasp(none, detect));
  EXPECT_FALSE(EndsWithNoGrasp(rejected_only, detect));
  EXPECT_FALSE(EndsWithNoGrasp(ok, detect));
}

TEST_F(SequencerRunTest, EndsWhenNoCandidateIsUsable) {
  const DetectedGrasp out_of_reach = Grasp({2.60, 0.0, 0.04}, 0.0);
  ScriptedDetector detector({Found({out_of_reach})}, /*repeat=*/true);
  Make(detector);
  const RunResult result = RunToEnd();
  EXPECT_EQ(result.reason, EndReason::kNoUsableCandidate) << result.detail;
  EXPECT_THAT(result.detail, HasSubstr("no IK solution"));
  EXPECT_TRUE(result.attempts.empty());
  EXPECT_EQ(detector.requests(), config_.detect.max_unusable_detections);
}

TEST_F(SequencerRunTest, RetriesTimeoutsErrorsAndStaleFramesThenEndsOnDetectionFailure) {
  config_.detect.retries = 2;
  Detection error{DetectionStatus::kError, {}, "no fresh camera frame", "scripted", 0.0};
  Detection stale = Found({Grasp({1.25, 0.10, 0.04}, 30 * kDeg)});
  stale.frame_stamp_s = 1.0;  // 1970: long before the crane parked
  ScriptedDetector detector({std::nullopt, error, stale, Found({})});
  Make(detector);
  const RunResult result = RunToEnd();
  EXPECT_EQ(result.reason, EndReason::kDetectionFailed) << result.detail;
  EXPECT_THAT(result.detail, HasSubstr("before the crane parked"));
  EXPECT_THAT(result.detail, HasSubstr("after 3 requests"));
  EXPECT_EQ(detector.requests(), 3);
  EXPECT_TRUE(result.attempts.empty());
  ASSERT_EQ(result.detections.size(), 1u);
  EXPECT_EQ(result.detections[0].requests, 3);
}

/// Starts a one-grasp run on its own thread, to be interfered with once G is on its way down.
class SequencerFailureTest : public SequencerRunTest {
 protected:
  void StartRun(int detections = 1) {
    std::deque<std::optional<Detection>> script;
    for (int i = 0; i < detections; ++i) script.push_back(Found({grasp_}));
    detector_ = std::make_unique<ScriptedDetector>(std::move(script));
    Make(*detector_);
    run_ = std::thread([this] { result_ = sequencer_->Run(); });
  }
  /// Waits until G is 10 cm below the safe height on its way down to the pick.
  void WaitUntilDescending() {
    ASSERT_TRUE(cranepick::testing::WaitFor(
        [&] {
          const auto s = recorder_->latest();
          return s && s->state == "descend_pick" && s->p_WG.z() < config_.cell.safe_height - 0.10;
        },
        60s))
        << "the crane never descended";
    stopped_at_ = recorder_->latest()->p_WG;
    stopped_time_ = emulator_.core().time();
  }
  /// Waits until G, holding the log, is on its way over to the container at the safe height.
  void WaitUntilCarrying() {
    ASSERT_TRUE(cranepick::testing::WaitFor(
        [&] {
          const auto s = recorder_->latest();
          return s && s->state == "above_container" &&
                 (s->p_WG - Commanded(grasp_).p_WG).head<2>().norm() > 0.15;
        },
        60s))
        << "the crane never carried the log towards the container";
    stopped_at_ = recorder_->latest()->p_WG;
    stopped_time_ = emulator_.core().time();
  }
  void CutLinkFor(std::chrono::milliseconds span) {
    emulator_.CutLink();
    std::this_thread::sleep_for(span);
    emulator_.RestoreLink();
  }
  void Join() {
    run_.join();
    recorder_->Stop();
  }
  /// G's displacement over a span of real time (the crane should stand still).
  double MotionOver(std::chrono::milliseconds span) {
    const plc::AxisValues before = emulator_.core().true_joints();
    std::this_thread::sleep_for(span);
    const plc::AxisValues after = emulator_.core().true_joints();
    kinematics::JointVector a;
    kinematics::JointVector b;
    for (int i = 0; i < kinematics::kNumJoints; ++i) {
      a[i] = before[i];
      b[i] = after[i];
    }
    return (kinematics::ComputeGrapplePose(model_, a).p_WG -
            kinematics::ComputeGrapplePose(model_, b).p_WG)
        .norm();
  }
  ~SequencerFailureTest() override {
    if (run_.joinable()) {
      sequencer_->RequestStop();
      run_.join();
    }
  }

  DetectedGrasp grasp_ = Grasp({1.25, 0.10, 0.04}, 30 * kDeg);
  std::unique_ptr<ScriptedDetector> detector_;
  std::thread run_;
  RunResult result_;
  Eigen::Vector3d stopped_at_ = Eigen::Vector3d::Zero();
  double stopped_time_ = 0.0;  // PLC time of the interference, s
};

TEST_F(SequencerFailureTest, LinkCutMidMotionStopsSafelyAndIsReported) {
  StartRun();
  WaitUntilDescending();
  emulator_.CutLink();
  Join();

  EXPECT_EQ(result_.reason, EndReason::kMotionFailed) << result_.detail;
  EXPECT_THAT(result_.detail, HasSubstr("descend_pick"));
  ASSERT_TRUE(result_.safe_stop.has_value());
  EXPECT_EQ(result_.safe_stop->failure, MotionFailure::kLinkLost) << result_.safe_stop->reason;
  EXPECT_EQ(result_.safe_stop->segment, "descend_pick");
  EXPECT_FALSE(result_.safe_stop->raised);
  EXPECT_THAT(result_.safe_stop->raise_note, HasSubstr("link is still down"));
  ASSERT_EQ(result_.attempts.size(), 1u);
  EXPECT_FALSE(result_.attempts[0].completed);
  EXPECT_THAT(events_.phases(), ::testing::ElementsAre("detect", "approach", "failed"));

  // The PLC's watchdog closed the valves: the crane stands where the link went, nothing moved on.
  EXPECT_NE(emulator_.core().feedback().status & plc::status::kWatchdogTripped, 0);
  EXPECT_LT(MotionOver(500ms), 1e-3);
  const Eigen::Vector3d p_now = recorder_->samples().back().p_WG;
  EXPECT_LT((p_now - stopped_at_).head<2>().norm(), kOverPointTolerance);
  EXPECT_GT(p_now.z(), Commanded(grasp_).p_WG.z() + 0.03) << "it went on down to the pick";
}

TEST_F(SequencerFailureTest, AfterALinkCutItRaisesToTheSafeHeightOnceTheLinkIsBack) {
  StartRun();
  WaitUntilDescending();
  emulator_.CutLink();
  std::this_thread::sleep_for(300ms);
  emulator_.RestoreLink();
  Join();

  EXPECT_EQ(result_.reason, EndReason::kMotionFailed) << result_.detail;
  ASSERT_TRUE(result_.safe_stop.has_value());
  EXPECT_EQ(result_.safe_stop->failure, MotionFailure::kLinkLost) << result_.safe_stop->reason;
  EXPECT_TRUE(result_.safe_stop->raised) << result_.safe_stop->raise_note;
  // Straight up from where it stood, and held there.
  const std::vector<TrajectorySample> samples = recorder_->samples();
  const Eigen::Vector3d p_end = samples.back().p_WG;
  EXPECT_GT(p_end.z(), config_.cell.safe_height - 0.01);
  EXPECT_LT((p_end - stopped_at_).head<2>().norm(), kOverPointTolerance);
  for (const TrajectorySample& s : samples) {
    if (s.t >= stopped_time_) {
      EXPECT_LT((s.p_WG - stopped_at_).head<2>().norm(), kOverPointTolerance) << s.state;
    }
  }
  EXPECT_LT(MotionOver(300ms), 2e-3);
  EXPECT_EQ(emulator_.core().feedback().status & plc::status::kEnabled, 0) << "not held";
}

TEST_F(SequencerFailureTest, EmergencyStopIsAFaultAndTheCraneIsNotRaised) {
  StartRun();
  WaitUntilDescending();
  emulator_.core().SetEmergencyStop(true);
  Join();

  EXPECT_EQ(result_.reason, EndReason::kMotionFailed) << result_.detail;
  ASSERT_TRUE(result_.safe_stop.has_value());
  EXPECT_EQ(result_.safe_stop->failure, MotionFailure::kFault);
  EXPECT_THAT(result_.safe_stop->reason, HasSubstr("emergency stop"));
  EXPECT_FALSE(result_.safe_stop->raised);
  EXPECT_THAT(result_.safe_stop->raise_note, HasSubstr("emergency stop"));
  EXPECT_LT(MotionOver(300ms), 1e-3);
}

// recovery.resume_after_link_loss: the run goes on once the link is back and the crane held at
// the safe height (docs/reliability.md). Before the grapple closed, nothing is held: the crane
// parks, the pile is detected again, and the same grasp may be chosen again.
TEST_F(SequencerFailureTest, ResumingAfterALinkCutBeforeTheGripParksAndDetectsAgain) {
  config_.recovery.resume_after_link_loss = 1;
  StartRun(2);
  WaitUntilDescending();
  CutLinkFor(300ms);
  Join();

  EXPECT_EQ(result_.reason, EndReason::kNoGrasp) << result_.detail;
  EXPECT_FALSE(result_.safe_stop.has_value()) << result_.safe_stop->raise_note;
  ASSERT_EQ(result_.resumed_stops.size(), 1u);
  EXPECT_EQ(result_.resumed_stops[0].failure, MotionFailure::kLinkLost);
  EXPECT_EQ(result_.resumed_stops[0].segment, "descend_pick");
  EXPECT_TRUE(result_.resumed_stops[0].at_safe_height);
  ASSERT_EQ(result_.attempts.size(), 2u);
  EXPECT_TRUE(result_.attempts[0].abandoned);
  EXPECT_FALSE(result_.attempts[0].completed);
  EXPECT_EQ(result_.attempts[0].resumes, 1);
  EXPECT_TRUE(result_.attempts[1].completed) << "the same grasp, chosen again, was not picked";
  EXPECT_EQ(result_.attempts[1].candidate.grasp.p_WG, grasp_.grasp.p_WG);
  EXPECT_EQ(detector_->requests(), 3);
  EXPECT_THAT(events_.phases(),
              ::testing::ElementsAre("detect", "approach", "failed", "resume", "detect", "approach",
                                     "close", "lift", "release", "done", "detect"));
  const Eigen::Vector3d p_park = kinematics::ComputeGrapplePose(model_, config_.park).p_WG;
  EXPECT_LT((recorder_->samples().back().p_WG - p_park).norm(), kReached);
}

// With a log held, the pick goes on from the segment it stopped in, planned from where the crane
// stands: the log reaches the container, nothing is dropped on the way.
TEST_F(SequencerFailureTest, ResumingAfterALinkCutWhileCarryingDeliversTheLog) {
  config_.recovery.resume_after_link_loss = 1;
  StartRun();
  WaitUntilCarrying();
  CutLinkFor(300ms);
  Join();

  EXPECT_EQ(result_.reason, EndReason::kNoGrasp) << result_.detail;
  ASSERT_EQ(result_.resumed_stops.size(), 1u);
  EXPECT_EQ(result_.resumed_stops[0].segment, "above_container");
  ASSERT_EQ(result_.attempts.size(), 1u);
  EXPECT_TRUE(result_.attempts[0].completed);
  EXPECT_FALSE(result_.attempts[0].abandoned);
  EXPECT_EQ(result_.attempts[0].resumes, 1);
  EXPECT_THAT(events_.phases(),
              ::testing::ElementsAre("detect", "approach", "close", "lift", "failed", "resume",
                                     "release", "done", "detect"));
  // Closed from the grip until the release point over the container, never opened before it.
  const std::vector<TrajectorySample> samples = recorder_->samples();
  const Eigen::Vector3d p_release = Find(PlanFromPark(grasp_), "release").target.p_WG;
  EXPECT_LT(ClosestApproach(samples, p_release), kReached);
  bool released = false;
  for (const TrajectorySample& s : samples) {
    if (s.t < stopped_time_) continue;
    if ((s.p_WG - p_release).norm() < kReached) released = true;
    if (!released) {
      EXPECT_LT(s.opening, 0.01) << "opened in '" << s.state << "' at t=" << s.t;
    }
  }
  EXPECT_TRUE(released);
}

// Resuming is allowed but the link stays down: the run stops held, and says why it did not go on.
TEST_F(SequencerFailureTest, ResumingNeedsTheLinkBack) {
  config_.recovery.resume_after_link_loss = 1;
  StartRun();
  WaitUntilDescending();
  emulator_.CutLink();
  Join();

  EXPECT_EQ(result_.reason, EndReason::kMotionFailed) << result_.detail;
  ASSERT_TRUE(result_.safe_stop.has_value());
  EXPECT_TRUE(result_.resumed_stops.empty());
  EXPECT_THAT(result_.safe_stop->raise_note, HasSubstr("link is still down"));
  EXPECT_THAT(result_.safe_stop->raise_note,
              HasSubstr("not resumed: the crane is not held at the safe height"));
  EXPECT_LT(MotionOver(300ms), 1e-3);
}

// Two cuts with one resume allowed: the first is gone on from, the second stops the run held.
TEST_F(SequencerFailureTest, ResumesNoMoreOftenThanConfigured) {
  config_.recovery.resume_after_link_loss = 1;
  StartRun(2);
  WaitUntilDescending();
  CutLinkFor(300ms);
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return events_.phases().size() >= 5; },
                                          60s));  // detect, approach, failed, resume, detect
  WaitUntilDescending();
  CutLinkFor(300ms);
  Join();

  EXPECT_EQ(result_.reason, EndReason::kMotionFailed) << result_.detail;
  EXPECT_EQ(result_.resumed_stops.size(), 1u);
  ASSERT_TRUE(result_.safe_stop.has_value());
  EXPECT_TRUE(result_.safe_stop->raised) << result_.safe_stop->raise_note;
  EXPECT_THAT(result_.safe_stop->raise_note,
              HasSubstr("not resumed: 1 resumes used (recovery.resume_after_link_loss)"));
}

}  // namespace
}  // namespace cranepick::sequencer
