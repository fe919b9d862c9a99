#pragma once

// Helpers for the sim tests: cameras and logs at known poses, scratch directories.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "sim/render/camera.h"
#include "sim/world/log_pile.h"
#include "sim/world/scene.h"
#include "tests/test_support.h"

namespace cranepick::sim::testing {

/// The shipped camera (deploy/config/camera.yaml).
inline CameraModel ShippedCamera() {
  return LoadCameraModel(cranepick::testing::RepoFile("deploy/config/camera.yaml"));
}

/// The shipped camera moved to `p_W` and turned by `rpy_deg` (R_WC = Rz·Ry·Rx).
inline CameraModel CameraAt(const Eigen::Vector3d& p_W, const Eigen::Vector3d& rpy_deg) {
  CameraModel camera = ShippedCamera();
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  camera.X_WC.linear() =
      RotationFromRpy(rpy_deg.x() * kDeg, rpy_deg.y() * kDeg, rpy_deg.z() * kDeg);
  camera.X_WC.translation() = p_W;
  return camera;
}

/// A log with its centre at `p_W`, its axis at `yaw` from W's x and tilted up by `pitch` (rad).
inline Log LogAt(int id, const Eigen::Vector3d& p_W, double yaw, double pitch, double radius,
                 double length) {
  Log log;
  log.id = id;
  const Eigen::Vector3d axis(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                             std::sin(pitch));
  Eigen::Vector3d y = Eigen::Vector3d::UnitZ().cross(axis).normalized();
  log.X_WL.linear().col(0) = axis;
  log.X_WL.linear().col(1) = y;
  log.X_WL.linear().col(2) = axis.cross(y);
  log.X_WL.translation() = p_W;
  log.radius = radius;
  log.length = length;
  return log;
}

/// A scene holding `logs`, the container far away, a light from straight above.
inline Scene SceneWith(const std::vector<Log>& logs, std::uint64_t seed = 7) {
  Scene scene;
  scene.seed = seed;
  scene.logs = logs;
  scene.container.X_WB.translation() = Eigen::Vector3d(0.15, 1.30, 0.0);
  return scene;
}

/// 255 where `depth` (CV_32F) has a value, 0 where it is NaN.
inline cv::Mat HasDepth(const cv::Mat& depth) {
  cv::Mat valid;
  cv::compare(depth, depth, valid, cv::CMP_EQ);  // NaN compares unequal to itself
  return valid;
}

/// A fresh directory removed with the object, with a way to fill it.
class ScratchDirectory : public cranepick::TempDir {
 public:
  ScratchDirectory() : cranepick::TempDir("cranepick-sim-test") {}

  /// Writes `contents` to `relative` below the directory (creating folders).
  std::filesystem::path Write(const std::string& relative, const std::string& contents) const {
    std::filesystem::path file = path() / relative;
    std::filesystem::create_directories(file.parent_path());
    std::ofstream(file, std::ios::binary) << contents;
    return file;
  }
};

}  // namespace cranepick::sim::testing
