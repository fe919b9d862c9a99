// The world's state: grasps and releases read from the grapple's opening, the held log following
// the grapple, releases into the container or onto the floor, the crane in the camera's view.

#include "sim/world/world.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <numbers>
#include <optional>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/config.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"
#include "kinematics/ik_solver.h"
#include "kinematics/waypoints.h"
#include "plc/emulator/hydraulic_axis.h"
#include "sim/render/renderer.h"
#include "tests/sim/sim_test_support.h"

namespace cranepick::sim {
namespace {

using kinematics::JointVector;
using testing::LogAt;

constexpr double kPi = std::numbers::pi;

const kinematics::CraneModel& Model() {
  static const kinematics::CraneModel model =
      kinematics::LoadCraneModel(cranepick::testing::RepoFile("deploy/config/crane.yaml"));
  return model;
}

Container ShippedContainer() {
  const auto sequencer =
      ConfigNode::LoadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"));
  return ContainerInCell(kinematics::ParseCellLayout(sequencer.Child("cell")));
}

/// Log 1 on the floor along W y (G over it at (1.2, -0.1, 0.02) takes it), log 2 lying level
/// across it; the shipped container.
Scene ALogAcrossAnother() {
  const Log taken = LogAt(1, {1.2, 0.0, 0.02}, 0.5 * kPi, 0.0, 0.02, 0.6);
  const Log across = LogAt(2, {1.2, 0.2, 0.06}, 0.0, 0.0, 0.02, 0.5);
  Scene scene = testing::SceneWith({taken, across});
  scene.container = ShippedContainer();
  return scene;
}

/// Drives a World the way the emulated crane would: joints from the IK, the grapple opening
/// moving at a fixed rate and stopping on the world's obstacle.
class WorldDriver {
 public:
  explicit WorldDriver(World& world) : world_(world), solver_(Model()) {
    q_ << -0.3, 0.5, -1.2, 0.1, 0.0;
  }

  /// Moves G to `p_WG` at `yaw` (one step: the world only sees where the crane is).
  void MoveTo(const Eigen::Vector3d& p_WG, double yaw) {
    const kinematics::IkResult ik = solver_.Solve({p_WG, yaw}, q_, std::chrono::milliseconds(200));
    ASSERT_EQ(ik.status, kinematics::IkStatus::kSolved) << p_WG.transpose();
    q_ = ik.q;
    Tick();
  }

  /// Moves the opening towards `target` at 0.1 m/s in 10 ms ticks until it gets there or stops
  /// on the obstacle, and a little longer (the stall window).
  void OpenTo(double target) {
    for (int i = 0; i < 400; ++i) {
      double next = target > opening_ ? std::min(target, opening_ + 0.001)
                                      : std::max(target, opening_ - 0.001);
      if (const std::optional<double> stop = world_.jaw_obstacle(); stop && next < opening_) {
        next = std::max(next, std::min(*stop, opening_));
      }
      opening_ = next;
      Tick();
    }
  }

  Eigen::Vector3d p_WG() const { return kinematics::ComputeGrapplePose(Model(), q_).p_WG; }
  double opening() const { return opening_; }
  const std::vector<WorldEvent>& events() const { return events_; }

 private:
  void Tick() {
    time_ += 0.01;
    for (WorldEvent& event : world_.Update(time_, q_, opening_)) events_.push_back(event);
  }

  World& world_;
  kinematics::IkSolver solver_;
  JointVector q_;
  double opening_ = 0.07;
  double time_ = 0.0;
  std::vector<WorldEvent> events_;
};

/// One 40 mm log, 0.6 m long, on the floor along W y at x = 1.2 m, and the shipped container.
Scene OneLog() {
  Scene scene = testing::SceneWith({LogAt(1, {1.2, 0.0, 0.02}, 0.5 * kPi, 0.0, 0.02, 0.6)});
  scene.container = ShippedContainer();
  return scene;
}

TEST(World, ClosingOverAnIsolatedLogHoldsItAndCarriesItIntoTheContainer) {
  World world(Model(), OneLog());
  WorldDriver crane(world);
  crane.MoveTo({1.2, 0.0, 0.30}, 0.0);
  crane.MoveTo({1.2, 0.0, 0.02}, 0.0);
  EXPECT_TRUE(crane.events().empty());
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 1U);
  const WorldEvent& grasp = crane.events()[0];
  EXPECT_EQ(grasp.kind, WorldEventKind::kGrasp);
  EXPECT_EQ(grasp.reason, GraspReason::kHeld) << grasp.detail;
  EXPECT_EQ(grasp.log_id, 1);
  EXPECT_EQ(grasp.logs_left, 1);
  EXPECT_FALSE(grasp.ideal_reason.has_value());  // no commanded grasp was told
  EXPECT_EQ(world.held_log_id(), 1);
  EXPECT_EQ(world.place(0), LogPlace::kHeld);
  // The jaws stop on the log: the obstacle is its width.
  ASSERT_TRUE(world.jaw_obstacle().has_value());
  EXPECT_NEAR(*world.jaw_obstacle(), 0.04, 1e-9);
  EXPECT_NEAR(crane.opening(), 0.04, 0.0015);

  // The held log follows the grapple.
  const Eigen::Vector3d offset = world.logs()[0].p_W() - crane.p_WG();
  crane.MoveTo({1.2, 0.0, 0.30}, 0.0);
  EXPECT_NEAR((world.logs()[0].p_W() - crane.p_WG() - offset).norm(), 0.0, 1e-9);
  EXPECT_NEAR(world.logs()[0].p_W().z(), 0.02 + (crane.p_WG().z() - 0.02), 1e-3);
  // Over the container, turned so that the log lies along the container's long axis (W x).
  const Container box = ShippedContainer();
  crane.MoveTo(box.X_WB.translation() + Eigen::Vector3d(0.0, 0.0, 0.55), 0.5 * kPi);
  crane.MoveTo(box.X_WB.translation() + Eigen::Vector3d(0.0, 0.0, 0.12), 0.5 * kPi);
  EXPECT_NEAR(std::abs(world.logs()[0].axis_W().x()), 1.0, 1e-6);
  EXPECT_TRUE(crane.events().size() == 1U);
  crane.OpenTo(0.07);
  ASSERT_EQ(crane.events().size(), 2U);
  const WorldEvent& release = crane.events()[1];
  EXPECT_EQ(release.kind, WorldEventKind::kRelease);
  EXPECT_EQ(release.log_id, 1);
  EXPECT_EQ(release.place, ReleasePlace::kContainer);
  EXPECT_TRUE(release.in_container());
  EXPECT_EQ(release.logs_left, 0);
  EXPECT_EQ(world.logs_left(), 0);
  EXPECT_EQ(world.held_log_id(), -1);
  EXPECT_EQ(world.place(0), LogPlace::kContainer);
  EXPECT_FALSE(world.jaw_obstacle().has_value());
  EXPECT_NEAR(world.logs()[0].p_W().z(), box.wall + 0.02, 1e-9);
  EXPECT_THAT(FormatWorldEvent(release),
              ::testing::MatchesRegex("world-event kind=release t=[0-9.]+ attempt=0 log=1 "
                                      "outcome=held ideal=- place=container in_container=1 "
                                      "logs_left=0 detail=.*"));
}

TEST(World, ReleasedOutsideTheContainerTheLogLiesOnTheFloor) {
  World world(Model(), OneLog());
  WorldDriver crane(world);
  crane.MoveTo({1.2, 0.0, 0.02}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(world.held_log_id(), 1);
  crane.MoveTo({1.0, 0.4, 0.30}, 0.3);
  crane.OpenTo(0.07);
  ASSERT_EQ(crane.events().size(), 2U);
  EXPECT_EQ(crane.events()[1].place, ReleasePlace::kFloor);
  EXPECT_FALSE(crane.events()[1].in_container());
  EXPECT_EQ(crane.events()[1].logs_left, 1);
  EXPECT_EQ(world.place(0), LogPlace::kFloor);
  const Log& log = world.logs()[0];
  EXPECT_NEAR(log.p_W().z(), 0.02, 1e-9);
  EXPECT_NEAR(log.p_W().x(), crane.p_WG().x(), 0.01);
  EXPECT_NEAR(log.p_W().y(), crane.p_WG().y(), 0.01);
}

TEST(World, NarrowingTheOpeningInTheAirIsNoGraspButClosingInTheAirIs) {
  World world(Model(), OneLog());
  WorldDriver crane(world);
  crane.MoveTo({1.2, 0.0, 0.40}, 0.0);
  crane.OpenTo(0.05);
  EXPECT_TRUE(crane.events().empty());
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 1U);
  EXPECT_EQ(crane.events()[0].reason, GraspReason::kTooHigh) << crane.events()[0].detail;
  EXPECT_EQ(crane.events()[0].log_id, -1);
  EXPECT_EQ(world.held_log_id(), -1);
  // Away from the pile there is nothing between the jaws.
  crane.OpenTo(0.07);
  crane.MoveTo({0.9, 0.6, 0.40}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 2U);
  EXPECT_EQ(crane.events()[1].reason, GraspReason::kNothingBetweenJaws);
}

TEST(World, JudgesTheCommandedGraspWithPerfectPositioning) {
  World world(Model(), OneLog());
  world.SetCommandedGrasp(CommandedGrasp{7, {1.2, 0.0, 0.02}, 0.0, 0.07});
  WorldDriver crane(world);
  // The crane ends 25 mm across the log: a jaw lands on it.
  crane.MoveTo({1.225, 0.0, 0.02}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 1U);
  const WorldEvent& grasp = crane.events()[0];
  EXPECT_EQ(grasp.attempt, 7U);
  EXPECT_EQ(grasp.reason, GraspReason::kOffAxis) << grasp.detail;
  ASSERT_TRUE(grasp.ideal_reason.has_value());
  EXPECT_EQ(*grasp.ideal_reason, GraspReason::kHeld) << grasp.ideal_detail;
  EXPECT_EQ(world.held_log_id(), -1);
}

TEST(World, ASlippingLogIsClampedThenLostOnTheLift) {
  // 80 mm thick, 0.9 m long (3.6 kg), taken 0.25 m off its centre: 8.9 N·m, the jaws hold 6.
  Scene scene = testing::SceneWith({LogAt(1, {1.2, 0.0, 0.04}, 0.5 * kPi, 0.0, 0.04, 0.9)});
  scene.container = ShippedContainer();
  World world(Model(), scene);
  WorldDriver crane(world);
  crane.OpenTo(0.11);
  crane.MoveTo({1.2, 0.25, 0.04}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 1U);
  EXPECT_EQ(crane.events()[0].reason, GraspReason::kSlip) << crane.events()[0].detail;
  EXPECT_EQ(crane.events()[0].log_id, -1);
  EXPECT_TRUE(world.jaw_obstacle().has_value());  // clamped until the jaws open
  EXPECT_NEAR(crane.opening(), 0.08, 0.0015);
  const Eigen::Vector3d before = world.logs()[0].p_W();
  crane.MoveTo({1.2, 0.25, 0.12}, 0.0);
  EXPECT_FALSE(world.jaw_obstacle().has_value());
  EXPECT_EQ(world.place(0), LogPlace::kPile);
  EXPECT_NEAR((world.logs()[0].p_W() - before).norm(), 0.0, 1e-12);
}

TEST(World, ALogLyingOnTheTakenLogDropsOntoTheFloor) {
  const Scene scene = ALogAcrossAnother();
  const Log& across = scene.logs[1];
  World world(Model(), scene);
  WorldDriver crane(world);
  crane.MoveTo({1.2, -0.1, 0.02}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(crane.events().size(), 1U);
  ASSERT_EQ(crane.events()[0].reason, GraspReason::kHeld) << crane.events()[0].detail;
  const Log& dropped = world.logs()[1];
  EXPECT_NEAR(dropped.p_W().z(), 0.02, 1e-6);
  EXPECT_NEAR(dropped.axis_W().z(), 0.0, 1e-9);
  EXPECT_NEAR((dropped.p_W() - across.p_W()).head<2>().norm(), 0.0, 1e-9);
  EXPECT_EQ(world.place(1), LogPlace::kPile);
}

TEST(World, PickIdealTakesTheLogIntoTheContainerAndTheLogOnItResettles) {
  const Scene scene = ALogAcrossAnother();
  const Log& across = scene.logs[1];
  World world(Model(), scene);
  const CommandedGrasp grasp{1, {1.2, -0.1, 0.02}, 0.0, 0.07};
  const GraspOutcome judged = world.JudgeIdeal(grasp);
  EXPECT_EQ(judged.reason, GraspReason::kHeld) << judged.detail;
  EXPECT_EQ(world.place(0), LogPlace::kPile);  // judging changes nothing

  const GraspOutcome picked = world.PickIdeal(grasp);
  ASSERT_EQ(picked.reason, GraspReason::kHeld) << picked.detail;
  EXPECT_EQ(picked.log_id, 1);
  EXPECT_EQ(world.place(0), LogPlace::kContainer);
  EXPECT_EQ(world.logs_left(), 1);
  EXPECT_EQ(world.held_log_id(), -1);
  const Container box = ShippedContainer();
  const Log& boxed = world.logs()[0];
  EXPECT_NEAR((boxed.p_W() - box.X_WB.translation()).head<2>().norm(), 0.0, 1e-9);
  EXPECT_NEAR(boxed.p_W().z(), box.X_WB.translation().z() + box.wall + 0.02, 1e-9);
  EXPECT_NEAR(std::abs(boxed.axis_W().dot(box.X_WB.linear().col(0))), 1.0, 1e-9);
  // The log that lay across it dropped onto the floor where it was.
  const Log& dropped = world.logs()[1];
  EXPECT_EQ(world.place(1), LogPlace::kPile);
  EXPECT_NEAR(dropped.p_W().z(), 0.02, 1e-6);
  EXPECT_NEAR((dropped.p_W() - across.p_W()).head<2>().norm(), 0.0, 1e-9);
  // The camera sees the taken log in the container, not on the pile.
  EXPECT_NEAR((world.SceneNow().logs[0].p_W() - boxed.p_W()).norm(), 0.0, 1e-12);
}

TEST(World, PickIdealThatHoldsNothingLeavesTheWorldUnchanged) {
  World world(Model(), OneLog());
  const Eigen::Vector3d before = world.logs()[0].p_W();
  // 25 mm across the log: a jaw lands on it.
  const GraspOutcome outcome = world.PickIdeal(CommandedGrasp{1, {1.225, 0.0, 0.02}, 0.0, 0.07});
  EXPECT_EQ(outcome.reason, GraspReason::kOffAxis) << outcome.detail;
  EXPECT_EQ(world.place(0), LogPlace::kPile);
  EXPECT_EQ(world.logs_left(), 1);
  EXPECT_NEAR((world.logs()[0].p_W() - before).norm(), 0.0, 1e-12);
}

TEST(World, RefusesLogsNotNumberedInOrder) {
  Scene scene = OneLog();
  scene.logs[0].id = 4;
  EXPECT_THAT([&] { World world(Model(), scene); },
              ::testing::ThrowsMessage<std::invalid_argument>(::testing::HasSubstr("has id 4")));
  WorldSettings settings;
  settings.stall_motion = 0.01;
  EXPECT_THAT(
      [&] { World world(Model(), OneLog(), {}, settings); },
      ::testing::ThrowsMessage<std::invalid_argument>(::testing::HasSubstr("stall_motion")));
}

TEST(World, CranePartsEndAtTheJawTips) {
  JointVector q;
  q << 0.2, 0.5, -1.3, 0.1, 0.4;
  const std::vector<CranePart> parts = CraneParts(Model(), q, 0.12);
  ASSERT_EQ(parts.size(), 9U);
  const kinematics::JawTips tips = kinematics::ComputeJawTips(Model(), q, 0.12);
  for (const Eigen::Vector3d& tip : {tips.p_W_first, tips.p_W_second}) {
    double nearest = 1.0;
    for (const CranePart& jaw : {parts[7], parts[8]}) {
      const Eigen::Vector3d end = jaw.X_WP * Eigen::Vector3d(jaw.half_extents.x(), 0.0, 0.0);
      nearest = std::min(nearest, (end - tip).norm());
    }
    EXPECT_LT(nearest, 1e-9);
  }
}

TEST(World, TheCameraSeesTheGrappleAndTheHeldLog) {
  World world(Model(), OneLog());
  WorldDriver crane(world);
  crane.MoveTo({1.2, 0.0, 0.02}, 0.0);
  crane.OpenTo(0.0);
  ASSERT_EQ(world.held_log_id(), 1);
  crane.MoveTo({1.3, 0.1, 0.40}, 0.0);
  const CameraModel camera = testing::ShippedCamera();
  const Renderer renderer(camera);
  RenderOptions ideal;
  ideal.sensor_effects = false;
  const Frame frame = renderer.Render(world.SceneNow(), ideal);
  // Straight above G: something of the crane (the link, the jib), nearer than the grapple body.
  const auto uv = camera.ProjectW(crane.p_WG());
  ASSERT_TRUE(uv.has_value());
  const int u = static_cast<int>(std::lround(uv->x()));
  const int v = static_cast<int>(std::lround(uv->y()));
  EXPECT_EQ(frame.instances.at<std::int32_t>(v, u), 0);
  EXPECT_LT(frame.depth_exact.at<float>(v, u),
            camera.DepthOf(crane.p_WG() + Eigen::Vector3d(0, 0, Model().grapple.pivot_height)));
  // The held log, 0.2 m from G along its axis, carried 0.38 m up.
  const Log& log = world.logs()[0];
  const Eigen::Vector3d p_top = log.p_W() + 0.2 * log.axis_W() + Eigen::Vector3d(0, 0, 0.02);
  const auto log_uv = camera.ProjectW(p_top);
  ASSERT_TRUE(log_uv.has_value());
  const int lu = static_cast<int>(std::lround(log_uv->x()));
  const int lv = static_cast<int>(std::lround(log_uv->y()));
  EXPECT_EQ(frame.instances.at<std::int32_t>(lv, lu), 1);
  EXPECT_NEAR(frame.depth_exact.at<float>(lv, lu), camera.DepthOf(p_top), 0.003);
  // Nothing of the log is left where it lay.
  const auto old_uv = camera.ProjectW({1.2, 0.2, 0.04});
  ASSERT_TRUE(old_uv.has_value());
  EXPECT_NE(frame.instances.at<std::int32_t>(static_cast<int>(std::lround(old_uv->y())),
                                             static_cast<int>(std::lround(old_uv->x()))),
            1);
}

TEST(WorldObstacle, TheGrappleAxisStopsOnTheLogAndNeverJumps) {
  plc::HydraulicAxisParams params;
  params.extend_speed = 0.2;
  params.retract_speed = 0.25;
  params.end_stop_min = 0.0;
  params.end_stop_max = 0.3;
  plc::HydraulicAxis axis(params, {}, 0.1, 1);
  axis.SetObstacle(0.04);
  for (int i = 0; i < 2000; ++i) axis.Step(-1.0, 1e-3);
  EXPECT_NEAR(axis.joint(), 0.04, 1e-12);
  axis.SetObstacle(std::nullopt);
  for (int i = 0; i < 100; ++i) axis.Step(-1.0, 1e-3);
  EXPECT_LT(axis.joint(), 0.04 - 0.01);
  // Set while the axis is already below it: it stays where it is, it is not pushed open.
  const double below = axis.joint();
  axis.SetObstacle(0.04);
  axis.Step(0.0, 1e-3);
  EXPECT_LE(axis.joint(), below + 1e-12);
}

TEST(World, TakingALogUnderAStackLetsTheStackDownAndNeverHangs) {
  // `across` lies on `taken`, `on_top` lies on `across` only. Taking `taken` used to drop
  // `across` from above onto `on_top` (up, not down), then `on_top` onto `across`, the two
  // leapfrogging upwards for ever in World::Update with the world's lock held, so the world
  // process stopped ticking and its camera stopped publishing.
  const Log taken = LogAt(1, {1.2, 0.0, 0.02}, 0.5 * kPi, 0.0, 0.02, 0.6);
  const Log across = LogAt(2, {1.2, 0.0, 0.06}, 0.0, 0.0, 0.02, 0.5);
  const Log on_top = LogAt(3, {1.35, 0.0, 0.10}, 0.5 * kPi, 0.0, 0.02, 0.5);
  Scene scene = testing::SceneWith({taken, across, on_top});
  scene.container = ShippedContainer();
  World world(Model(), scene);
  // A hang is the failure: the grasp runs on a thread of its own under a generous deadline.
  auto grasp = std::async(std::launch::async, [&world] {
    WorldDriver crane(world);
    crane.MoveTo({1.2, -0.2, 0.02}, 0.0);
    crane.OpenTo(0.0);
    return crane.events();
  });
  if (grasp.wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
    std::fprintf(stderr, "World::Update did not return in 30 s after taking the lowest log\n");
    std::fflush(stderr);
    std::_Exit(1);  // the thread spins on inside World: nothing to join
  }
  const std::vector<WorldEvent> events = grasp.get();
  ASSERT_EQ(events.size(), 1U);
  ASSERT_EQ(events[0].reason, GraspReason::kHeld) << events[0].detail;
  ASSERT_EQ(events[0].log_id, 1);
  // `across` drops onto the floor (what rested on it is no ground for it), `on_top` comes down
  // onto it, and nothing rises.
  const Log& across_now = world.logs()[1];
  const Log& on_top_now = world.logs()[2];
  EXPECT_NEAR(across_now.p_W().z(), 0.02, 1e-6);
  EXPECT_NEAR((across_now.p_W() - across.p_W()).head<2>().norm(), 0.0, 1e-9);
  EXPECT_LT(on_top_now.p_W().z(), on_top.p_W().z() - 0.01);
  EXPECT_GT(CapsuleGap(across_now, on_top_now), -1e-6);
  EXPECT_EQ(world.place(1), LogPlace::kPile);
  EXPECT_EQ(world.place(2), LogPlace::kPile);
}

}  // namespace
}  // namespace cranepick::sim
