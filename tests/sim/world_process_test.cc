// `crane-sim world` as a real process: driven over loopback Modbus/TCP by cranepick's PLC client
// (a pick and place of one log, moved with the crane's IK), observed over loopback DDS (world
// events, camera frames). DDS domains 150 and 151 are these tests' own.

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <memory>
#include <numbers>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/config.h"
#include "cranepick_idl/CraneState.h"
#include "cranepick_idl/WorldEvent.h"
#include "idl/topics.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"
#include "kinematics/ik_solver.h"
#include "kinematics/waypoints.h"
#include "messaging/camera_topic.h"
#include "messaging/dds.h"
#include "plc/client.h"
#include "sim/world/log_pile.h"
#include "sim/world/world.h"
#include "tests/test_support.h"

namespace cranepick::sim {
namespace {

using namespace std::chrono_literals;
using cranepick::testing::RepoFile;
using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;
constexpr int kPickDomain = 150;
constexpr int kCameraDomain = 151;

kinematics::CraneModel Model() {
  return kinematics::LoadCraneModel(RepoFile("deploy/config/crane.yaml"));
}

kinematics::CellLayout Cell() {
  return kinematics::ParseCellLayout(
      ConfigNode::LoadFile(RepoFile("deploy/config/sequencer.yaml")).Child("cell"));
}

/// `crane-sim world` started by the test and ended with SIGTERM.
class WorldProcess {
 public:
  /// `args` after `world --camera … --sequencer … --port 0` (and `--config` with the shipped
  /// crane unless `own_config`).
  WorldProcess(const std::string& name, const std::vector<std::string>& args,
               bool own_config = false)
      : log_(std::filesystem::temp_directory_path() /
             ("cranepick-" + name + "-" + std::to_string(getpid()) + ".log")) {
    std::vector<std::string> all = {"world",
                                    "--camera",
                                    RepoFile("deploy/config/camera.yaml").string(),
                                    "--sequencer",
                                    RepoFile("deploy/config/sequencer.yaml").string(),
                                    "--port",
                                    "0"};
    if (!own_config) {
      all.push_back("--config");
      all.push_back(RepoFile("deploy/config/crane.yaml").string());
    }
    all.insert(all.end(), args.begin(), args.end());
    child_ = std::make_unique<cranepick::testing::ChildProcess>(
        cranepick::testing::BinDir() / "crane-sim", all, log_);
  }
  ~WorldProcess() {
    child_.reset();
    std::error_code ignored;
    std::filesystem::remove(log_, ignored);
  }
  WorldProcess(const WorldProcess&) = delete;
  WorldProcess& operator=(const WorldProcess&) = delete;

  /// Waits for the ready line; returns the Modbus port (0 when it did not come).
  std::uint16_t WaitReady() {
    const std::regex ready("crane-sim world: ready port=([0-9]+) domain=[0-9]+ logs=[0-9]+");
    std::smatch match;
    std::string text;
    const bool ok = cranepick::testing::WaitFor(
        [&] {
          text = Output();
          return std::regex_search(text, match, ready) || !child_->Running();
        },
        30s);
    if (!ok || !std::regex_search(text, match, ready)) return 0;
    return static_cast<std::uint16_t>(std::stoi(match[1].str()));
  }

  std::string Output() const { return cranepick::testing::ReadFile(log_); }

  /// SIGTERM, then the exit status (−1 when it did not exit within 20 s).
  int Terminate() {
    child_->Signal(SIGTERM);
    const bool exited = cranepick::testing::WaitFor([&] { return !child_->Running(); }, 20s);
    if (!exited) return -1;
    const int status = child_->Wait();
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  std::filesystem::path log_;
  std::unique_ptr<cranepick::testing::ChildProcess> child_;
};

/// What the test reads from `sim/world_events`.
struct ReceivedEvent {
  std::string kind;
  std::uint32_t attempt = 0;
  int held_log_id = 0;
  std::string outcome;
  std::string ideal;
  bool in_container = false;
  std::uint32_t logs_left = 0;
};

/// Moves the crane through the PLC client: IK for each target from the measured configuration.
class Crane {
 public:
  Crane(const kinematics::CraneModel& model, std::uint16_t port)
      : model_(model), solver_(model), client_(Options(model, port)) {}

  std::string Start() {
    std::string why = client_.Configure(10s);
    if (!why.empty()) return why;
    return client_.Activate(10s);
  }
  void Shutdown() { client_.Shutdown(); }

  /// Sends G to `p_WG` at `yaw` with the grapple at `opening`; waits until in position (the
  /// grapple's tolerance is `grapple_tolerance`: wide when the jaws close on a log).
  std::string Go(const Eigen::Vector3d& p_WG, double yaw, double opening,
                 double grapple_tolerance = 0.005) {
    const auto sample = client_.LatestFeedback();
    if (!sample) return "no feedback";
    kinematics::JointVector seed;
    for (int i = 0; i < kinematics::kNumJoints; ++i) seed[i] = sample->feedback.joint[i];
    const kinematics::IkResult ik = solver_.Solve({p_WG, yaw}, seed, 500ms);
    if (ik.status != kinematics::IkStatus::kSolved) return "IK failed";
    plc::AxisValues target{};
    for (int i = 0; i < kinematics::kNumJoints; ++i) target[i] = ik.q[i];
    target[5] = opening;
    client_.SetTarget(target);
    const plc::AxisValues tolerance = {0.01, 0.01, 0.01, 0.005, 0.03, grapple_tolerance};
    const plc::WaitOutcome outcome = client_.WaitInPosition(tolerance, 100ms, 90s);
    return outcome.ok() ? "" : outcome.reason;
  }

  /// Only the grapple moves.
  void SetOpening(double opening) {
    plc::AxisValues target = client_.target();
    target[5] = opening;
    client_.SetTarget(target);
  }

  double MeasuredOpening() const { return client_.LatestFeedback()->feedback.joint[5]; }

 private:
  static plc::ClientOptions Options(const kinematics::CraneModel& model, std::uint16_t port) {
    plc::ClientOptions options;
    options.port = port;
    options.rate_hz = 200.0;
    options.transaction_timeout = 250ms;
    options.connect_timeout = 2s;
    for (int i = 0; i < kinematics::kNumJoints; ++i) {
      options.min[i] = model.limits[i].min;
      options.max[i] = model.limits[i].max;
    }
    options.min[5] = model.grapple.min_opening;
    options.max[5] = model.grapple.max_opening;
    return options;
  }

  const kinematics::CraneModel& model_;
  kinematics::IkSolver solver_;
  plc::Client client_;
};

TEST(WorldProcess, PicksALogIntoTheContainerDrivenOverModbus) {
  constexpr std::uint64_t kSeed = 5;
  WorldProcess world("world-pick", {"--seed", std::to_string(kSeed), "--logs", "1", "--speed", "2",
                                    "--domain", std::to_string(kPickDomain), "--frame-rate", "0"});
  const std::uint16_t port = world.WaitReady();
  ASSERT_NE(port, 0) << world.Output();

  // The world's pile, made here from the same seed.
  PileSpec spec;
  spec.min_logs = 1;
  spec.max_logs = 1;
  const kinematics::CellLayout cell = Cell();
  const Scene scene = GenerateScene(spec, ContainerInCell(cell), kSeed);
  ASSERT_EQ(scene.logs.size(), 1U);
  const Log& log = scene.logs[0];
  const double log_yaw = std::atan2(log.axis_W().y(), log.axis_W().x());
  const double yaw = log_yaw + 0.5 * kPi;  // closing across the log
  const double opening = log.diameter() + 0.03;

  // DDS: world events in, the commanded grasp out (as the sequencer would send it).
  const dds::Participant participant(kPickDomain);
  const dds::Topic events_topic(participant, cranepick_msg_WorldEvent_desc, idl::kWorldEventTopic);
  const dds::Reader<cranepick_msg_WorldEvent> events(participant, events_topic,
                                                     dds::ReliableQos(64));
  const dds::Topic pick_topic(participant, cranepick_msg_PickEvent_desc, idl::kPickEventTopic);
  const dds::Writer<cranepick_msg_PickEvent> picks(participant, pick_topic, dds::ReliableQos(64));
  ASSERT_TRUE(events.WaitForWriters(1, 20s));
  ASSERT_TRUE(picks.WaitForReaders(1, 20s));
  std::string run_id = "test";
  std::string phase = "approach";
  std::string none;
  cranepick_msg_PickEvent pick{};
  pick.run_id = run_id.data();
  pick.attempt = 1;
  pick.phase = phase.data();
  pick.p_WG = {log.p_W().x(), log.p_W().y(), log.p_W().z()};
  pick.yaw_W_rad = yaw;
  pick.opening_m = opening;
  pick.outcome = none.data();
  picks.Write(pick);

  std::vector<ReceivedEvent> received;
  const auto take = [&] {
    events.TakeEach([&](const cranepick_msg_WorldEvent& e, const dds_sample_info_t&) {
      received.push_back({e.kind, e.attempt, e.held_log_id, e.outcome_reason,
                          e.ideal_outcome_reason, e.released_in_container, e.logs_left});
    });
    return received;
  };

  const kinematics::CraneModel model = Model();
  Crane crane(model, port);
  ASSERT_EQ(crane.Start(), "");
  const Eigen::Vector3d above = log.p_W() + Eigen::Vector3d(0, 0, cell.safe_height - log.p_W().z());
  ASSERT_EQ(crane.Go(above, yaw, opening), "");
  ASSERT_EQ(crane.Go(log.p_W(), yaw, opening), "");  // G on the log's axis
  crane.SetOpening(model.grapple.min_opening);
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return !take().empty(); }, 30s)) << world.Output();
  ASSERT_EQ(received.size(), 1U);
  EXPECT_EQ(received[0].kind, "grasp");
  EXPECT_EQ(received[0].outcome, "held") << world.Output();
  EXPECT_EQ(received[0].ideal, "held");
  EXPECT_EQ(received[0].attempt, 1U);
  EXPECT_EQ(received[0].held_log_id, 1);
  EXPECT_EQ(received[0].logs_left, 1U);
  // The jaws stop on the log: the opening settles near its diameter, not at the setpoint 0.
  std::this_thread::sleep_for(500ms);
  EXPECT_NEAR(crane.MeasuredOpening(), log.diameter(), 0.004);

  const double closed = model.grapple.min_opening;
  ASSERT_EQ(crane.Go(above, yaw, closed, 1.0), "");
  const Eigen::Vector3d over_box = cell.p_W_container + Eigen::Vector3d(0, 0, cell.safe_height);
  const double place_yaw = cell.container_yaw + 0.5 * kPi;
  ASSERT_EQ(crane.Go(over_box, place_yaw, closed, 1.0), "");
  ASSERT_EQ(crane.Go(cell.p_W_container + Eigen::Vector3d(0, 0, cell.release_height), place_yaw,
                     closed, 1.0),
            "");
  crane.SetOpening(opening);
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return take().size() >= 2; }, 30s))
      << world.Output();
  EXPECT_EQ(received[1].kind, "release");
  EXPECT_EQ(received[1].held_log_id, 1);
  EXPECT_EQ(received[1].outcome, "container") << world.Output();
  EXPECT_TRUE(received[1].in_container);
  EXPECT_EQ(received[1].logs_left, 0U);
  crane.Shutdown();

  const std::string output = world.Output();
  EXPECT_THAT(output, HasSubstr("world-event kind=grasp"));
  EXPECT_THAT(output, ::testing::ContainsRegex("kind=release [^\n]* in_container=1 logs_left=0"));
  EXPECT_EQ(world.Terminate(), 0);
  EXPECT_THAT(world.Output(),
              ::testing::ContainsRegex("stopped \\(SIGTERM\\) t=[0-9.]+ frames=[0-9]+ "
                                       "frame_rate_hz=[0-9.]+ logs_left=0"));
}

TEST(WorldProcess, PublishesCameraFramesOfTheCell) {
  WorldProcess world("world-camera", {"--seed", "2", "--logs", "4", "--domain",
                                      std::to_string(kCameraDomain), "--frame-rate", "2"});
  ASSERT_NE(world.WaitReady(), 0) << world.Output();
  const dds::Participant participant(kCameraDomain);
  const messaging::CameraSubscriber camera(participant);
  const std::optional<detection::RgbdFrame> frame = camera.WaitForFrame(30s);
  ASSERT_TRUE(frame.has_value()) << world.Output();
  EXPECT_EQ(frame->bgr.cols, 640);
  EXPECT_EQ(frame->bgr.rows, 480);
  EXPECT_EQ(frame->frame_id, "zed-ceiling");
  EXPECT_NEAR(frame->X_WC.translation().z(), 1.70, 1e-9);
  EXPECT_NEAR(frame->intrinsics.fx, 530.0, 1e-9);
  // Stamped with the real time of the snapshot.
  const double now =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  EXPECT_NEAR(frame->stamp_s, now, 30.0);
  // The floor is 1.7 m away, the pile nearer; the crane is parked out of view.
  int floor = 0;
  int nearer = 0;
  for (int v = 0; v < frame->depth.rows; v += 4) {
    for (int u = 0; u < frame->depth.cols; u += 4) {
      const float z = frame->depth.at<float>(v, u);
      if (std::isnan(z)) continue;
      if (std::abs(z - 1.70F) < 0.02F) ++floor;
      if (z < 1.66F) ++nearer;
    }
  }
  EXPECT_GT(floor, 10000);
  EXPECT_GT(nearer, 50);
  // Nothing happens in the world (no grasp, no release): once the crane has come to rest after
  // the start, a frame is the frame before it, noise and all. The noise is drawn for the world's
  // state, not for the frame, so which frame a detection gets does not change what it sees.
  // Drawn per frame, no two frames would ever be the same.
  const auto same_bytes = [](const cv::Mat& a, const cv::Mat& b) {
    return a.size == b.size && a.type() == b.type() && a.isContinuous() && b.isContinuous() &&
           std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
  };
  std::optional<detection::RgbdFrame> before = frame;
  bool repeated = false;
  for (int i = 0; i < 24 && !repeated; ++i) {  // 12 s of frames at most
    std::optional<detection::RgbdFrame> next = camera.WaitForFrame(30s);
    ASSERT_TRUE(next.has_value()) << world.Output();
    if (next->stamp_s == before->stamp_s) continue;
    repeated = same_bytes(next->bgr, before->bgr) && same_bytes(next->depth, before->depth);
    before = std::move(next);
  }
  EXPECT_TRUE(repeated) << "every frame of the unchanged world differed from the one before";
  EXPECT_EQ(world.Terminate(), 0);
}

TEST(WorldProcess, RefusesABadConfig) {
  WorldProcess world("world-bad",
                     {"--config", RepoFile("deploy/config/camera.yaml").string(), "--domain",
                      std::to_string(kCameraDomain)},
                     true);
  EXPECT_EQ(world.WaitReady(), 0);
  EXPECT_THAT(world.Output(), HasSubstr("crane-sim: "));
  EXPECT_THAT(world.Output(), HasSubstr("camera.yaml"));
}

}  // namespace
}  // namespace cranepick::sim
