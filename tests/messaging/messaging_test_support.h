#pragma once

// Helpers of the service tests: synthetic frames, the DDS domains the tests use.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/rgbd_frame.h"
#include "tests/build_paths.h"

namespace cranepick::messaging::testing {

/// Every DDS participant of these tests and of the processes they start must stay on loopback
/// (DESIGN.md §4). CTest sets CYCLONEDDS_URI; a test binary run by hand sets it here, before
/// main(), so that it can never talk on the machine's real interface.
inline const bool kLoopbackDds = [] {
  return setenv("CYCLONEDDS_URI", build_tree::LoopbackDdsUri().c_str(), 0) == 0;
}();

/// DDS domains of the service tests, one per test that talks DDS, so that tests running in
/// parallel (ctest -j) never see each other. The service tests own 200…229.
enum Domain : std::uint32_t {
  kDomainCameraRoundTrip = 200,
  kDomainWireLayout = 201,
  kDomainReplyRoundTrip = 202,
  kDomainMatchTimeout = 203,
  kDomainGraspctlFiles = 204,
  kDomainGraspctlInline = 205,
  kDomainConcurrent = 206,
  kDomainRestart = 207,
  kDomainBadRequests = 208,
  kDomainDdsSource = 209,
  kDomainSigterm = 210,
  kDomainNotify = 211,
  kDomainBadConfig = 212,
  kDomainQueueFull = 213,
  kDomainSigtermQueued = 214,
  kDomainStuck = 215,
  kDomainBadFrames = 216,
  kDomainLoadBench = 217,  // tests/service/CMakeLists.txt: load-bench --domain 217
  kDomainReplyMatches = 218,
};

/// A small frame with a gradient image, a tilted depth plane with a few invalid pixels, and a
/// camera looking down from 1.7 m (the shipped camera's pose).
inline camera::RgbdFrame MakeFrame(int width, int height, int seed) {
  camera::RgbdFrame frame;
  frame.bgr = cv::Mat(height, width, CV_8UC3);
  frame.depth = cv::Mat(height, width, CV_32FC1);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      frame.bgr.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<std::uint8_t>((c * 7 + seed) % 256),
                                                static_cast<std::uint8_t>((r * 5 + seed) % 256),
                                                static_cast<std::uint8_t>((r + c) % 256));
      frame.depth.at<float>(r, c) = (r * width + c + seed) % 17 == 0
                                        ? std::numeric_limits<float>::quiet_NaN()
                                        : 1.7f - 0.001f * static_cast<float>(r + c);
    }
  }
  frame.intrinsics = {530.0 * width / 640.0,
                      530.0 * width / 640.0,
                      (width - 1) / 2.0,
                      (height - 1) / 2.0,
                      width,
                      height};
  frame.X_WC = Eigen::Isometry3d::Identity();
  frame.X_WC.linear() = (Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                            .toRotationMatrix();
  frame.X_WC.translation() = Eigen::Vector3d(1.22, 0.0, 1.7);
  frame.stamp_s = 1000.0 + seed;
  frame.frame_id = "test-camera";
  return frame;
}

}  // namespace cranepick::messaging::testing
