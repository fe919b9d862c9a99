#include "view/replay.h"

#include <algorithm>
#include <fstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/angles.h"

namespace cranepick::view {
namespace {

using nlohmann::json;

Eigen::Vector3d Vector(const json& v) {
  return {v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>()};
}

messaging::DetectStatus Status(const std::string& text) {
  if (text == "OK") return messaging::DetectStatus::kOk;
  if (text == "NO_GRASP") return messaging::DetectStatus::kNoGrasp;
  if (text == "ERROR") return messaging::DetectStatus::kError;
  throw std::invalid_argument("status '" + text + "' is none of OK, NO_GRASP, ERROR");
}

}  // namespace

messaging::DetectReply ReadRecordedReply(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot be read");
  try {
    const json root = json::parse(in);
    messaging::DetectReply reply;
    reply.seq = root.at("seq").get<std::int64_t>();
    reply.status = Status(root.at("status").get<std::string>());
    reply.message = root.at("message").get<std::string>();
    reply.model_id = root.at("model_id").get<std::string>();
    reply.frame_id = root.at("frame_id").get<std::string>();
    reply.frame_stamp_s = root.at("frame_stamp_s").get<double>();
    reply.timing.pipeline.total_ms = root.at("timing_ms").at("pipeline").get<double>();
    for (const json& c : root.at("candidates")) {
      detection::Candidate out;
      const json& rect = c.at("rect");
      out.rect = {rect.at("x_px").get<double>(), rect.at("y_px").get<double>(),
                  rect.at("w_px").get<double>(), rect.at("h_px").get<double>(),
                  Radians(rect.at("theta_deg").get<double>())};
      out.score = c.at("score").get<float>();
      out.passed = c.at("passed").get<bool>();
      out.rejection = c.at("rejection").get<std::string>();
      out.p_WG = Vector(c.at("p_WG_m"));
      out.yaw_W = Radians(c.at("yaw_W_deg").get<double>());
      reply.candidates.push_back(std::move(out));
    }
    return reply;
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": not a graspd record: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

Replay::Replay(const std::filesystem::path& folder, ViewModel& model,
               std::chrono::milliseconds period)
    : model_(model), period_(period) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("request-", 0) == 0 && entry.path().extension() == ".json") {
      jsons_.push_back(entry.path());
    }
  }
  if (ec) throw std::runtime_error("replay: " + folder.string() + ": " + ec.message());
  if (jsons_.empty()) {
    throw std::runtime_error("replay: " + folder.string() +
                             " holds no graspd records (request-NNNNNN.json)");
  }
  std::sort(jsons_.begin(), jsons_.end());
  // Every record is read once here, so that a bad one is named at start, not mid-replay.
  for (const auto& file : jsons_) (void)ReadRecordedReply(file);
  thread_ = std::thread([this] { Loop(); });
}

Replay::~Replay() {
  {
    const std::lock_guard lock(mutex_);
    running_ = false;
  }
  wake_.notify_all();
  thread_.join();
}

void Replay::Loop() {
  for (std::size_t i = 0; running_; i = (i + 1) % jsons_.size()) {
    camera::RgbdFrame frame;
    messaging::DetectReply reply = ReadRecordedReply(jsons_[i]);
    std::filesystem::path png = jsons_[i];
    png.replace_extension(".png");
    frame.bgr = cv::imread(png.string(), cv::IMREAD_COLOR);
    frame.stamp_s = reply.frame_stamp_s;
    frame.frame_id = reply.frame_id + " (replay " + jsons_[i].filename().string() + ")";
    if (!frame.bgr.empty()) model_.OnFrame(frame, WallClockS());
    model_.OnReply(reply);
    ++played_;
    std::unique_lock lock(mutex_);
    wake_.wait_for(lock, period_, [this] { return !running_; });
  }
}

}  // namespace cranepick::view
