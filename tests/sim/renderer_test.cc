#include "sim/renderer.h"

#include <cmath>
#include <cstring>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "sim/geometry.h"
#include "sim/log_pile.h"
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
    [](const ::testing::TestParamInfo<Pose>& info) { return std::string(info.param.name); });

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

TEST(StereoDepth, NoiseGrowsWithTheSquareOfTheDistance) {
  double spread[2] = {0.0, 0.0};
  for (int k = 0; k < 2; ++k) {
    const double height = k == 0 ? 1.0 : 2.0;
    const CameraModel camera = testing::CameraAt({1.22, 0.0, height}, {180, 0, -90});
    const Frame frame = Renderer(camera).Render(testing::SceneWith({}));
    cv::Mat error = frame.depth - frame.depth_exact;
    const cv::Mat valid = testing::HasDepth(error);
    cv::Scalar mean;
    cv::Scalar stddev;
    cv::meanStdDev(error, mean, stddev, valid);
    spread[k] = stddev[0];
    EXPECT_LT(std::abs(mean[0]), 0.2 * stddev[0] + 1e-4);
  }
  EXPECT_GT(spread[0], 5e-4);
  EXPECT_NEAR(spread[1] / spread[0], 4.0, 1.5);
}

TEST(StereoDepth, NoDepthAtEdgesAndWhereTheSecondCameraIsOccluded) {
  const CameraModel camera = testing::ShippedCamera();
  // A log held 0.5 m above the floor along W's x, which runs up the image. The second camera sits
  // 0.12 m to the right (+x_C), so it cannot see the floor just left of the log: at depths 1.2 m
  // and 1.7 m the disparities differ by fx·B·(1/1.2 − 1/1.7) ≈ 15.6 px.
  const Log log = testing::LogAt(1, {1.22, 0.0, 0.5}, 0.0, 0.0, 0.03, 0.6);
  const Frame frame = Renderer(camera).Render(testing::SceneWith({log}));
  const int centre_row = PixelOf(camera, log.p_W()).y;
  int hidden = 0;
  int seen = 0;
  int edges_without_depth = 0;
  int rows = 0;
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
    edges_without_depth += (std::isnan(frame.depth.at<float>(v, left)) ? 1 : 0) +
                           (std::isnan(frame.depth.at<float>(v, right)) ? 1 : 0);
    for (int du = 3; du <= 12; ++du) {
      hidden += std::isnan(frame.depth.at<float>(v, left - du)) ? 1 : 0;
      seen += std::isnan(frame.depth.at<float>(v, right + du)) ? 0 : 1;
    }
  }
  EXPECT_EQ(edges_without_depth, 2 * rows);
  EXPECT_GT(hidden, 0.98 * 10 * rows);
  EXPECT_GT(seen, 0.95 * 10 * rows);
}

TEST(StereoDepth, NothingOutsideTheWorkingRange) {
  const CameraModel camera = testing::CameraAt({1.22, 0.0, 0.25}, {180, 0, -90});
  const Frame frame = Renderer(camera).Render(testing::SceneWith({}));
  EXPECT_EQ(cv::countNonZero(testing::HasDepth(frame.depth)), 0);
  EXPECT_EQ(cv::countNonZero(testing::HasDepth(frame.depth_exact)), 640 * 480);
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
