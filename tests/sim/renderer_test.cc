#include "sim/render/renderer.h"

#include <cmath>
#include <cstring>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "sim/world/geometry.h"
#include "sim/world/log_pile.h"
#include "tests/sim/sim_test_support.h"

namespace cranepick::sim {
namespace {

constexpr double kPi = std::numbers::pi;

RenderOptions Ideal() {
  RenderOptions options;
  options.sensor_effects = false;
  return options;
}

/// The area in pixels of a log's silhouette, computed without the ray caster: a cylinder is the
/// convex hull of its end discs, and a perspective projection maps it to the convex hull of the
/// projected rims.
double AnalyticMaskArea(const CameraModel& camera, const Log& log) {
  std::vector<cv::Point2f> rim;
  for (const double end : {-0.5, 0.5}) {
    for (int k = 0; k < 4000; ++k) {
      const double a = 2.0 * kPi * k / 4000;
      const Eigen::Vector3d p_L(end * log.length, log.radius * std::cos(a),
                                log.radius * std::sin(a));
      const auto uv = camera.ProjectW(log.X_WL * p_L);
      rim.emplace_back(static_cast<float>(uv->x()), static_cast<float>(uv->y()));
    }
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(rim, hull);
  return cv::contourArea(hull);
}

cv::Point PixelOf(const CameraModel& camera, const Eigen::Vector3d& p_W) {
  const auto uv = camera.ProjectW(p_W);
  return {static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y()))};
}

struct Pose {
  const char* name;  // the test's name suffix
  Eigen::Vector3d camera_rpy_deg;
  double yaw;
  double pitch;
};

void PrintTo(const Pose& pose, std::ostream* out) { *out << pose.name; }

class KnownPose : public ::testing::TestWithParam<Pose> {};

TEST_P(KnownPose, DepthOnTheTopLineIsTheAnalyticDepthWithinOneMillimetre) {
  const Pose& pose = GetParam();
  const CameraModel camera = testing::CameraAt({1.22, 0.0, 1.7}, pose.camera_rpy_deg);
  const Log log = testing::LogAt(1, {1.25, 0.05, 0.15}, pose.yaw, pose.pitch, 0.035, 0.7);
  const Frame frame = Renderer(camera).Render(testing::SceneWith({log}), Ideal());
  // The top line: the highest point of each cross-section.
  const Eigen::Vector3d axis = log.axis_W();
  const Eigen::Vector3d up = (Eigen::Vector3d::UnitZ() - axis.z() * axis).normalized();
  int checked = 0;
  for (int k = -30; k <= 30; ++k) {
    const double s = 0.01 * k;
    const Eigen::Vector3d top = log.p_W() + s * axis + log.radius * up;
    const cv::Point px = PixelOf(camera, top);
    ASSERT_EQ(frame.instances.at<std::int32_t>(px), 1) << pose.name << " s=" << s;
    EXPECT_NEAR(frame.depth_exact.at<float>(px), camera.DepthOf(top), 1e-3)
        << pose.name << " s=" << s;
    ++checked;
  }
  EXPECT_GE(checked, 60);
}

TEST_P(KnownPose, MaskAreaIsTheAnalyticSilhouetteWithinTwoPercent) {
  const Pose& pose = GetParam();
  const CameraModel camera = testing::CameraAt({1.22, 0.0, 1.7}, pose.camera_rpy_deg);
  const Log log = testing::LogAt(1, {1.25, 0.05, 0.15}, pose.yaw, pose.pitch, 0.035, 0.7);
  const Frame frame = Renderer(camera).Render(testing::SceneWith({log}), Ideal());
  const double pixels = cv::countNonZero(frame.instances == 1);
  const double analytic = AnalyticMaskArea(camera, log);
  EXPECT_GT(analytic, 3000.0);
  EXPECT_NEAR(pixels / analytic, 1.0, 0.02) << pose.name;
}

INSTANTIATE_TEST_SUITE_P(
    Renderer, KnownPose,
    ::testing::Values(Pose{"LevelLogCameraStraightDown", {180, 0, -90}, 0.4, 0.0},
                      Pose{"TiltedLogCameraStraightDown", {180, 0, -90}, -1.1, 0.35},
                      Pose{"TiltedLogTiltedCamera", {172, 6, -75}, 2.2, -0.25}),
    [](const ::testing::TestParamInfo<Pose>& pose) { return std::string(pose.param.name); });

TEST(Renderer, TheUpperOfTwoCrossingLogsOccludesTheLowerWhateverTheOrder) {
  const CameraModel camera = testing::ShippedCamera();
  const Log lower = testing::LogAt(1, {1.22, 0.0, 0.03}, 0.0, 0.0, 0.03, 0.8);
  const auto X_WL = DropLog({lower}, {1.22, 0.02}, 0.5 * kPi, 0.025, 0.6, PileSpec{});
  ASSERT_TRUE(X_WL.has_value());
  Log upper;
  upper.id = 2;
  upper.X_WL = *X_WL;
  upper.radius = 0.025;
  upper.length = 0.6;
  ASSERT_NEAR(CapsuleGap(lower, upper), 0.0, 1e-6);  // resting on it
  // Where the axes cross in plan view.
  const auto flat = [](const Eigen::Vector3d& p) { return Eigen::Vector3d(p.x(), p.y(), 0.0); };
  const SegmentClosest crossing = ClosestBetweenSegments(flat(upper.End(-1)), flat(upper.End(1)),
                                                         flat(lower.End(-1)), flat(lower.End(1)));
  ASSERT_LT(crossing.distance, 1e-9);
  const Eigen::Vector3d upper_axis = upper.End(-1) + crossing.s * (upper.End(1) - upper.End(-1));
  const Eigen::Vector3d lower_axis = lower.End(-1) + crossing.u * (lower.End(1) - lower.End(-1));
  const Eigen::Vector3d upper_top = upper_axis + Eigen::Vector3d(0, 0, upper.radius);
  const Eigen::Vector3d lower_top = lower_axis + Eigen::Vector3d(0, 0, lower.radius);
  for (const bool lower_first : {true, false}) {
    const Scene scene = testing::SceneWith(lower_first ? std::vector<Log>{lower, upper}
                                                       : std::vector<Log>{upper, lower});
    const Frame frame = Renderer(camera).Render(scene, Ideal());
    // At the crossing the upper log is seen, at its own depth, and the lower one is hidden.
    EXPECT_EQ(frame.instances.at<std::int32_t>(PixelOf(camera, upper_top)), 2);
    EXPECT_EQ(frame.instances.at<std::int32_t>(PixelOf(camera, lower_top)), 2);
    EXPECT_NEAR(frame.depth_exact.at<float>(PixelOf(camera, upper_top)), camera.DepthOf(upper_top),
                1e-3);
    EXPECT_LT(frame.depth_exact.at<float>(PixelOf(camera, lower_top)),
              camera.DepthOf(lower_top) - 0.03);
    // Away from the crossing each log is itself.
    const Eigen::Vector3d lower_away =
        lower.p_W() + 0.3 * lower.axis_W() + Eigen::Vector3d(0, 0, 0.03);
    EXPECT_EQ(frame.instances.at<std::int32_t>(PixelOf(camera, lower_away)), 1);
    EXPECT_NEAR(frame.depth_exact.at<float>(PixelOf(camera, lower_away)),
                camera.DepthOf(lower_away), 1e-3);
  }
}

TEST(Renderer, TheSameSceneRendersToTheSameBytes) {
  const CameraModel camera = testing::ShippedCamera();
  PileSpec spec;
  spec.min_logs = 10;
  const Scene scene = GenerateScene(spec, Container{}, 5);
  const Renderer renderer(camera);
  const Frame a = renderer.Render(scene);
  const Frame b = renderer.Render(scene);
  ASSERT_EQ(a.bgr.total(), b.bgr.total());
  EXPECT_EQ(std::memcmp(a.bgr.data, b.bgr.data, a.bgr.total() * a.bgr.elemSize()), 0);
  EXPECT_EQ(std::memcmp(a.depth.data, b.depth.data, a.depth.total() * a.depth.elemSize()), 0);
  EXPECT_EQ(std::memcmp(a.instances.data, b.instances.data, a.instances.total() * 4), 0);
  // Another seed gives another frame (and another exposure).
  const Frame c = renderer.Render(GenerateScene(spec, Container{}, 6));
  EXPECT_NE(std::memcmp(a.bgr.data, c.bgr.data, a.bgr.total() * a.bgr.elemSize()), 0);
  EXPECT_NE(a.exposure, c.exposure);
  EXPECT_GE(a.exposure, camera.colour.min_exposure);
  EXPECT_LE(a.exposure, camera.colour.max_exposure);
}

TEST(Renderer, FramesHaveTheDesignedTypesAndEveryLogInTheMask) {
  const CameraModel camera = testing::ShippedCamera();
  PileSpec spec;
  spec.min_logs = 8;
  const Scene scene = GenerateScene(spec, Container{}, 21);
  const Frame frame = Renderer(camera).Render(scene);
  EXPECT_EQ(frame.bgr.type(), CV_8UC3);
  EXPECT_EQ(frame.depth.type(), CV_32FC1);
  EXPECT_EQ(frame.instances.type(), CV_32SC1);
  EXPECT_EQ(frame.bgr.size(), cv::Size(640, 480));
  double max_id = 0.0;
  cv::minMaxLoc(frame.instances, nullptr, &max_id);
  EXPECT_EQ(static_cast<int>(max_id), static_cast<int>(scene.logs.size()));
  for (const Log& log : scene.logs) {
    EXPECT_GT(cv::countNonZero(frame.instances == log.id), 0) << "log " << log.id;
  }
}

/// RMS depth error on the bare floor over five camera heights around `height` (the matcher's
/// sub-pixel error depends on the disparity's fraction, so one height alone says little).
double FloorRmsAround(double height) {
  double sum = 0.0;
  int n = 0;
  for (int k = -2; k <= 2; ++k) {
    const CameraModel camera = testing::CameraAt({1.22, 0.0, height + 0.013 * k}, {180, 0, -90});
    const Frame frame = Renderer(camera).Render(testing::SceneWith({}));
    const cv::Mat error = frame.depth - frame.depth_exact;
    const cv::Mat valid = testing::HasDepth(error);
    const int count = cv::countNonZero(valid);
    EXPECT_GT(count, 0.8 * 640 * 480) << "height " << height;
    sum += cv::norm(error, cv::NORM_L2SQR, valid);
    n += count;
  }
  return std::sqrt(sum / n);
}

TEST(StereoDepth, FloorErrorIsAFractionOfAPixelAndGrowsWithTheSquareOfTheDistance) {
  const double near = FloorRmsAround(1.0);
  const double far = FloorRmsAround(2.0);
  // z = fx·B/d: a disparity error e gives a depth error e·z²/(fx·B).
  const double fb = 530.0 * 0.12;
  EXPECT_GT(near * fb / (1.0 * 1.0), 0.03) << "sub-pixel error in px, suspiciously exact";
  EXPECT_LT(near * fb / (1.0 * 1.0), 0.4) << "sub-pixel error in px";
  EXPECT_LT(far, 0.01 * 2.0) << "within a ZED's 1 % of the depth";
  EXPECT_GT(far / near, 2.0);
  EXPECT_LT(far / near, 8.0);
}

TEST(StereoDepth, EdgesAreSmearedNotBlankAndTheOcclusionShadowHasNoFloorDepth) {
  const CameraModel camera = testing::ShippedCamera();
  // A log held 0.5 m above the floor along W's x, which runs up the image. The second camera sits
  // 0.12 m to the right (+x_C), so it cannot see the floor just left of the log: at depths 1.2 m
  // and 1.7 m the disparities differ by fx·B·(1/1.2 − 1/1.7) ≈ 15.6 px.
  const Log log = testing::LogAt(1, {1.22, 0.0, 0.5}, 0.0, 0.0, 0.03, 0.6);
  const Frame frame = Renderer(camera).Render(testing::SceneWith({log}));
  const int centre_row = PixelOf(camera, log.p_W()).y;
  int left_edges_with_depth = 0;
  int right_edges_with_depth = 0;
  int floor_in_shadow = 0;
  int floor_seen_right = 0;
  int rows = 0;
  const auto on_floor = [&](int v, int u) {
    const float z = frame.depth.at<float>(v, u);
    return !std::isnan(z) && std::abs(z - frame.depth_exact.at<float>(v, u)) < 0.02;
  };
  for (int v = centre_row - 50; v <= centre_row + 50; ++v) {
    int left = -1;
    int right = -1;
    for (int u = 0; u < frame.instances.cols; ++u) {
      if (frame.instances.at<std::int32_t>(v, u) != 1) continue;
      if (left < 0) left = u;
      right = u;
    }
    ASSERT_GT(left, 30) << "row " << v;
    ASSERT_LT(right, frame.instances.cols - 30) << "row " << v;
    ++rows;
    left_edges_with_depth += std::isnan(frame.depth.at<float>(v, left)) ? 0 : 1;
    right_edges_with_depth += std::isnan(frame.depth.at<float>(v, right)) ? 0 : 1;
    for (int du = 4; du <= 12; ++du) {
      floor_in_shadow += on_floor(v, left - du) ? 1 : 0;
      floor_seen_right += on_floor(v, right + du) ? 1 : 0;
    }
  }
  // The block smears the log over the shadow beside it, so its left edge keeps depth; at the
  // right edge the 15.6 px disparity step makes the matcher drop some pixels. Most edges carry
  // depth (an ideal camera's edge-blanking gave none).
  EXPECT_GT(left_edges_with_depth, 0.9 * rows);
  EXPECT_GT(left_edges_with_depth + right_edges_with_depth, 0.7 * 2 * rows);
  EXPECT_LT(floor_in_shadow, 0.05 * 9 * rows);
  EXPECT_GT(floor_seen_right, 0.8 * 9 * rows);
}

TEST(StereoDepth, NoDepthOutsideTheWorkingRange) {
  // 0.25 m above the floor, far nearer than the matcher searches (0.8 m): mostly holes, and
  // whatever it matches by mistake still lies inside its range, never at the true 0.25 m.
  const CameraModel camera = testing::CameraAt({1.22, 0.0, 0.25}, {180, 0, -90});
  const Frame frame = Renderer(camera).Render(testing::SceneWith({}));
  const cv::Mat valid = testing::HasDepth(frame.depth);
  EXPECT_LT(cv::countNonZero(valid), 0.5 * 640 * 480);
  double lo = 0.0;
  double hi = 0.0;
  cv::minMaxLoc(frame.depth, &lo, &hi, nullptr, nullptr, valid);
  EXPECT_GE(lo, camera.depth.min_depth);
  EXPECT_LE(hi, camera.depth.max_depth);
  EXPECT_EQ(cv::countNonZero(testing::HasDepth(frame.depth_exact)), 640 * 480);
}

TEST(StereoDepth, TheIdealModelGivesTheExactDepth) {
  CameraModel camera = testing::ShippedCamera();
  camera.depth.model = DepthModelKind::kIdeal;
  const Log log = testing::LogAt(1, {1.22, 0.0, 0.5}, 0.0, 0.0, 0.03, 0.6);
  const Frame frame = Renderer(camera).Render(testing::SceneWith({log}));
  EXPECT_EQ(cv::norm(frame.depth, frame.depth_exact, cv::NORM_INF), 0.0);
  EXPECT_TRUE(frame.bgr_right.empty());
}

TEST(Renderer, ALogShadowsTheFloorAwayFromTheLight) {
  const CameraModel camera = testing::ShippedCamera();
  // A log along W's x, 0.2 m up; light from +y, 63° up: its shadow falls around y = −0.1 m, where
  // the camera above the log's axis sees the floor past the log.
  const Log log = testing::LogAt(1, {1.22, 0.0, 0.2}, 0.0, 0.0, 0.04, 0.8);
  Scene scene = testing::SceneWith({log});
  scene.lighting.towards_light_W = Eigen::Vector3d(0.0, 0.5, 1.0).normalized();
  scene.lighting.penumbra = 0.01;
  const Frame frame = Renderer(camera).Render(scene, Ideal());
  cv::Mat grey;
  cv::cvtColor(frame.bgr, grey, cv::COLOR_BGR2GRAY);
  double shadow = 0.0;
  double lit = 0.0;
  int n = 0;
  for (int k = -15; k <= 15; ++k) {
    const double s = 0.02 * k;
    const cv::Point in_shadow = PixelOf(camera, Eigen::Vector3d(1.22 + s, -0.1, 0.0));
    ASSERT_EQ(frame.instances.at<std::int32_t>(in_shadow), 0);
    shadow += grey.at<std::uint8_t>(in_shadow);
    lit += grey.at<std::uint8_t>(PixelOf(camera, Eigen::Vector3d(1.22 + s, -0.3, 0.0)));
    ++n;
  }
  EXPECT_LT(shadow / n, 0.7 * lit / n);
}

}  // namespace
}  // namespace cranepick::sim
