#include "service/frame_source.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "camera/camera_config.h"

namespace cranepick::service {

namespace fs = std::filesystem;

double WallClockSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

namespace {

std::string FormatSeconds(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f s", s);
  return text;
}

}  // namespace

std::optional<FrameRefusal> CheckCameraFrame(const detection::RgbdFrame& frame,
                                             const std::string& frame_id,
                                             std::chrono::milliseconds max_skew, double now_s) {
  if (!frame_id.empty() && frame.frame_id != frame_id) {
    return FrameRefusal{"frames.frame_id", "frame from camera '" + frame.frame_id +
                                               "', not from '" + frame_id + "' (frames.frame_id)"};
  }
  if (max_skew.count() > 0) {
    const double skew_s = now_s - frame.stamp_s;
    const double limit_s = std::chrono::duration<double>(max_skew).count();
    if (!std::isfinite(frame.stamp_s) || std::abs(skew_s) > limit_s) {
      char text[160];
      std::snprintf(text, sizeof text,
                    "frame stamped %.3f s, %s graspd's clock by more than %.3f s "
                    "(frames.max_stamp_skew_s)",
                    frame.stamp_s, skew_s >= 0.0 ? "behind" : "ahead of", limit_s);
      return FrameRefusal{"frames.max_stamp_skew_s", text};
    }
  }
  return std::nullopt;
}

LatestFrameSource::LatestFrameSource(std::chrono::milliseconds max_age,
                                     std::chrono::milliseconds wait)
    : max_age_(max_age), wait_(wait) {}

void LatestFrameSource::Offer(detection::RgbdFrame frame) {
  {
    const std::lock_guard lock(mutex_);
    if (frame_) spare_ = std::move(*frame_);
    frame_ = std::move(frame);
    problem_.clear();
    arrival_ = Clock::now();
  }
  arrived_.notify_all();
}

detection::RgbdFrame LatestFrameSource::TakeSpare() {
  const std::lock_guard lock(mutex_);
  return std::exchange(spare_, detection::RgbdFrame{});
}

void LatestFrameSource::KeepSpare(detection::RgbdFrame frame) {
  const std::lock_guard lock(mutex_);
  spare_ = std::move(frame);
}

void LatestFrameSource::OfferError(std::string problem) {
  {
    const std::lock_guard lock(mutex_);
    problem_ = std::move(problem);
    arrival_ = Clock::now();
  }
  arrived_.notify_all();
}

void LatestFrameSource::Stop() {
  {
    const std::lock_guard lock(mutex_);
    stopped_ = true;
  }
  arrived_.notify_all();
}

detection::RgbdFrame LatestFrameSource::Next() {
  std::unique_lock lock(mutex_);
  const auto fresh = [&] {
    return stopped_ || ((frame_ || !problem_.empty()) && Clock::now() - arrival_ < max_age_);
  };
  // Wake at least every 50 ms: "fresh" depends on the clock as well as on Offer().
  const auto deadline = Clock::now() + wait_;
  while (!fresh() && Clock::now() < deadline) {
    arrived_.wait_until(lock, std::min(deadline, Clock::now() + std::chrono::milliseconds(50)));
  }
  if (stopped_) throw NoFrameError("graspd is stopping");
  if (!fresh()) {
    const double age_s = std::chrono::duration<double>(Clock::now() - arrival_).count();
    const std::string newest = (frame_ || !problem_.empty())
                                   ? "the newest arrived " + FormatSeconds(age_s) + " ago"
                                   : "none has arrived since graspd started";
    throw NoFrameError("no camera frame on camera/rgbd younger than " +
                       std::to_string(max_age_.count()) + " ms (waited " +
                       std::to_string(wait_.count()) + " ms; " + newest + ")");
  }
  if (!problem_.empty()) throw detection::FrameError(problem_);
  return *frame_;
}

std::optional<double> LatestFrameSource::NewestStamp() const {
  const std::lock_guard lock(mutex_);
  if (!frame_) return std::nullopt;
  return frame_->stamp_s;
}

namespace {

/// The camera of a scene record's `camera` key.
std::optional<detection::RgbdFrame> CameraFromScene(const fs::path& scene) {
  std::ifstream in(scene);
  if (!in) return std::nullopt;
  try {
    const nlohmann::json record = nlohmann::json::parse(in);
    const nlohmann::json& camera = record.at("camera");
    detection::RgbdFrame frame;
    frame.intrinsics = {camera.at("fx_px").get<double>(), camera.at("fy_px").get<double>(),
                        camera.at("cx_px").get<double>(), camera.at("cy_px").get<double>(),
                        camera.at("width_px").get<int>(), camera.at("height_px").get<int>()};
    const auto p = camera.at("p_WC_m").get<std::vector<double>>();
    const auto R = camera.at("R_WC").get<std::vector<std::vector<double>>>();
    if (p.size() != 3 || R.size() != 3) throw std::invalid_argument("p_WC_m or R_WC malformed");
    frame.X_WC = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 3; ++i) {
      const auto& row = R[static_cast<std::size_t>(i)];
      if (row.size() != 3) throw std::invalid_argument("R_WC row malformed");
      for (int j = 0; j < 3; ++j) frame.X_WC.linear()(i, j) = row[static_cast<std::size_t>(j)];
      frame.X_WC.translation()(i) = p[static_cast<std::size_t>(i)];
    }
    frame.frame_id = camera.value("name", std::string("camera"));
    return frame;
  } catch (const std::exception& e) {
    throw detection::FrameError(scene.string() + ": camera: " + e.what());
  }
}

detection::RgbdFrame CameraFromYaml(const fs::path& yaml) {
  try {
    const camera::CameraGeometry camera = camera::LoadCameraGeometry(yaml);
    detection::RgbdFrame frame;
    const camera::CameraIntrinsics& k = camera.intrinsics;
    frame.intrinsics = {k.fx, k.fy, k.cx, k.cy, k.width, k.height};
    frame.X_WC = camera.X_WC;
    frame.frame_id = camera.name;
    return frame;
  } catch (const ConfigError& e) {
    throw detection::FrameError(e.what());
  }
}

}  // namespace

detection::RgbdFrame ReadFramePair(const fs::path& rgb, const fs::path& depth,
                                   const fs::path& scene, const fs::path& camera_yaml) {
  std::optional<detection::RgbdFrame> camera;
  if (!scene.empty() && fs::exists(scene)) camera = CameraFromScene(scene);
  if (!camera) {
    if (camera_yaml.empty() || !fs::exists(camera_yaml)) {
      throw detection::FrameError(rgb.string() + ": no camera: neither " + scene.string() +
                                  " nor " + camera_yaml.string() + " exists");
    }
    camera = CameraFromYaml(camera_yaml);
  }
  detection::RgbdFrame frame = std::move(*camera);
  frame.bgr = cv::imread(rgb.string(), cv::IMREAD_COLOR);
  if (frame.bgr.empty()) {
    throw detection::FrameError(rgb.string() + ": missing or not an image OpenCV can read");
  }
  const cv::Mat millimetres = cv::imread(depth.string(), cv::IMREAD_UNCHANGED);
  if (millimetres.empty()) {
    throw detection::FrameError(depth.string() + ": missing or not an image OpenCV can read");
  }
  if (millimetres.type() != CV_16UC1) {
    throw detection::FrameError(depth.string() +
                                ": depth must be a 16-bit one-channel PNG in millimetres");
  }
  millimetres.convertTo(frame.depth, CV_32F, 1e-3);
  frame.depth.setTo(std::numeric_limits<float>::quiet_NaN(), millimetres == 0);
  frame.stamp_s = WallClockSeconds();
  return frame;
}

FileFrameSource::FileFrameSource(const fs::path& directory, const fs::path& camera_file) {
  if (fs::exists(directory / "rgb.png")) {
    pairs_.push_back({directory / "rgb.png", directory / "depth.png", directory / "scene.json"});
  } else if (fs::is_directory(directory / "rgb")) {
    for (const fs::directory_entry& entry : fs::directory_iterator(directory / "rgb")) {
      const fs::path name = entry.path().filename();
      if (entry.path().extension() != ".png" || !fs::exists(directory / "depth" / name)) continue;
      fs::path scene = directory / "scenes" / name;
      scene.replace_extension(".json");
      pairs_.push_back({entry.path(), directory / "depth" / name, scene});
    }
    std::sort(pairs_.begin(), pairs_.end(),
              [](const Pair& a, const Pair& b) { return a.rgb < b.rgb; });
  }
  if (pairs_.empty()) {
    throw std::runtime_error(directory.string() +
                             ": no RGB-D pair (rgb.png + depth.png, or rgb/<name>.png + "
                             "depth/<name>.png)");
  }
  camera_yaml_ = fs::exists(directory / "camera.yaml") ? directory / "camera.yaml" : camera_file;
}

detection::RgbdFrame FileFrameSource::Next() {
  const Pair& pair = pairs_[next_];
  next_ = (next_ + 1) % pairs_.size();
  detection::RgbdFrame frame = ReadFramePair(pair.rgb, pair.depth, pair.scene, camera_yaml_);
  const std::lock_guard lock(mutex_);
  newest_stamp_ = frame.stamp_s;
  return frame;
}

std::optional<double> FileFrameSource::NewestStamp() const {
  const std::lock_guard lock(mutex_);
  return newest_stamp_;
}

detection::RgbdFrame InlineOnlySource::Next() {
  throw NoFrameError(
      "graspd runs with frame source 'inline': the request must carry its frame "
      "(use_inline_frame)");
}

}  // namespace cranepick::service
