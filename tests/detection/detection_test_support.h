#pragma once

// Helpers of the detection tests: fixture frames and the reference's test vectors.

#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "detection/manifest.h"
#include "detection/types.h"
#include "tests/test_support.h"

namespace cranepick::detection::testing {

using cranepick::testing::RepoFile;

inline nlohmann::json ReadJson(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  return nlohmann::json::parse(in);
}

/// Depth in metres from a 16-bit PNG in millimetres, 0 invalid, as infer.read_depth computes it
/// (float32 raw · float32 scale).
inline cv::Mat DepthFromMillimetres(const cv::Mat& raw) {
  cv::Mat depth(raw.size(), CV_32F);
  for (int r = 0; r < raw.rows; ++r) {
    for (int c = 0; c < raw.cols; ++c) {
      const unsigned short v = raw.at<unsigned short>(r, c);
      depth.at<float>(r, c) = v == 0 ? std::nanf("") : static_cast<float>(v) * 0.001f;
    }
  }
  return depth;
}

/// The camera of a fixture's frame.json (intrinsics, R_WC, p_WC_m).
inline void ReadCamera(const nlohmann::json& j, RgbdFrame& frame) {
  const nlohmann::json& k = j.at("intrinsics");
  frame.intrinsics = {k.at("fx_px").get<double>(), k.at("fy_px").get<double>(),
                      k.at("cx_px").get<double>(), k.at("cy_px").get<double>(),
                      k.at("width_px").get<int>(), k.at("height_px").get<int>()};
  Eigen::Matrix3d R_WC;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R_WC(r, c) = j.at("R_WC").at(r).at(c).get<double>();
  }
  frame.X_WC = Eigen::Isometry3d::Identity();
  frame.X_WC.linear() = R_WC;
  for (int i = 0; i < 3; ++i) frame.X_WC.translation()[i] = j.at("p_WC_m").at(i).get<double>();
}

/// A fixture scene of tests/data/detection: rgb.jpg, depth.png (mm), frame.json.
inline RgbdFrame LoadFixtureFrame(const std::filesystem::path& dir) {
  RgbdFrame frame;
  frame.bgr = cv::imread((dir / "rgb.jpg").string(), cv::IMREAD_COLOR);
  const cv::Mat raw = cv::imread((dir / "depth.png").string(), cv::IMREAD_UNCHANGED);
  if (frame.bgr.empty() || raw.empty() || raw.type() != CV_16UC1) {
    throw std::runtime_error(dir.string() + ": fixture images missing or of the wrong type");
  }
  frame.depth = DepthFromMillimetres(raw);
  ReadCamera(ReadJson(dir / "frame.json"), frame);
  frame.frame_id = dir.filename().string();
  return frame;
}

inline std::vector<float> Floats(const nlohmann::json& j) { return j.get<std::vector<float>>(); }

inline std::vector<Box> Boxes(const nlohmann::json& j) {
  const std::vector<float> v = Floats(j);
  std::vector<Box> boxes;
  for (std::size_t i = 0; i + 3 < v.size(); i += 4)
    boxes.push_back({v[i], v[i + 1], v[i + 2], v[i + 3]});
  return boxes;
}

/// The shipped model's directory.
inline std::filesystem::path DefaultModel() { return RepoFile("model/weights/default"); }

/// The ModelError message of parsing the shipped manifest edited by `edit` (as
/// weights/x/manifest.json); "(accepted)" when it parses.
inline std::string ManifestError(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json manifest = ReadJson(DefaultModel() / "manifest.json");
  edit(manifest);
  try {
    ParseManifest(manifest.dump(), "weights/x/manifest.json");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "(accepted)";
}

}  // namespace cranepick::detection::testing
