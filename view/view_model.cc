#include "view/view_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <regex>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/angles.h"
#include "kinematics/forward_kinematics.h"
#include "plc/registers.h"

namespace cranepick::view {
namespace {

using nlohmann::json;

double NowS() { return WallClockS(); }

json Point(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

json Joints(const kinematics::JointVector& q) {
  json out = json::array();
  for (int i = 0; i < kinematics::kNumJoints; ++i) out.push_back(q[i]);
  return out;
}

std::string DataUrl(const cv::Mat& image, int quality) {
  std::vector<std::uint8_t> jpeg;
  if (!cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    throw std::runtime_error("cannot encode a JPEG of " + std::to_string(image.cols) + "x" +
                             std::to_string(image.rows));
  }
  return "data:image/jpeg;base64," + Base64(jpeg);
}

/// Depth in metres (NaN: hole) as a colour map over [lo, hi]; holes black.
cv::Mat DepthColours(const cv::Mat& depth, double lo, double hi) {
  cv::Mat scaled;
  depth.convertTo(scaled, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  cv::Mat colours;
  cv::applyColorMap(scaled, colours, cv::COLORMAP_TURBO);
  cv::Mat holes;
  cv::compare(depth, depth, holes, cv::CMP_NE);  // NaN: the only value unequal to itself
  colours.setTo(cv::Scalar::all(0), holes);
  return colours;
}

/// The crane drawn as points in W: slew axis foot, column top, boom pivot, jib pivot, boom tip,
/// grapple centre, jaw tips (the page draws top and side views from them).
json CranePoints(const kinematics::CraneModel& model, const kinematics::JointVector& q) {
  const kinematics::CraneGeometry& g = model.geometry;
  const double slew = q[0];
  const Eigen::Vector3d radial(std::cos(slew), std::sin(slew), 0.0);
  const Eigen::Vector3d pivot =
      radial * g.boom_pivot_offset + Eigen::Vector3d(0, 0, g.column_height);
  const Eigen::Vector3d jib = pivot + radial * (g.boom_length * std::cos(q[1])) +
                              Eigen::Vector3d(0, 0, g.boom_length * std::sin(q[1]));
  const Eigen::Vector3d tip = kinematics::BoomTipPose(model, q).translation();
  const kinematics::GrapplePose grapple = kinematics::ComputeGrapplePose(model, q);
  json out = {{"foot", Point(Eigen::Vector3d::Zero())},
              {"column", Point(Eigen::Vector3d(0, 0, g.column_height))},
              {"boom_pivot", Point(pivot)},
              {"jib_pivot", Point(jib)},
              {"tip", Point(tip)},
              {"grapple", Point(grapple.p_WG)},
              {"yaw", grapple.yaw}};
  const double opening = std::clamp(q[5], model.grapple.min_opening, model.grapple.max_opening);
  const kinematics::JawTips jaws = kinematics::ComputeJawTips(model, q, opening);
  out["jaws"] = {Point(jaws.p_W_first), Point(jaws.p_W_second)};
  return out;
}

json StatusBits(std::uint16_t status) {
  json bits = json::array();
  const std::pair<std::uint16_t, const char*> names[] = {
      {plc::status::kEnabled, "enabled"},
      {plc::status::kWatchdogTripped, "watchdog_tripped"},
      {plc::status::kLimitFault, "limit_fault"},
      {plc::status::kEmergencyStop, "emergency_stop"},
      {plc::status::kStopped, "stopped"},
      {plc::status::kAllInPosition, "in_position"}};
  for (const auto& [bit, name] : names) {
    if ((status & bit) != 0) bits.push_back(name);
  }
  return bits;
}

}  // namespace

double WallClockS() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string Base64(const std::vector<std::uint8_t>& data) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((data.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < data.size(); i += 3) {
    const std::uint32_t v = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i + 1 == data.size()) {
    const std::uint32_t v = data[i] << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == data.size()) {
    const std::uint32_t v = (data[i] << 16) | (data[i + 1] << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

std::optional<int> ChosenCandidate(const std::string& outcome) {
  static const std::regex chose(R"(\bchose (\d+)\b)");
  std::smatch match;
  if (!std::regex_search(outcome, match, chose)) return std::nullopt;
  return std::stoi(match[1]);
}

ViewModel::ViewModel(ViewSettings settings) : settings_(std::move(settings)) {
  if (!(settings_.depth_max_m > settings_.depth_min_m)) {
    throw std::invalid_argument("depth view: the range's top must lie above its bottom");
  }
}

void ViewModel::Changed(bool urgent) {
  ++version_;
  if (urgent) ++urgent_version_;
  state_json_.reset();
  if (on_change_) on_change_();
}

void ViewModel::SetOnChange(std::function<void()> on_change) {
  const std::lock_guard lock(mutex_);
  on_change_ = std::move(on_change);
}

void ViewModel::OnFrame(const camera::RgbdFrame& frame, double received_s) {
  // Encoded outside the lock: the web side keeps sending the previous frame meanwhile.
  json out = {{"type", "frame"},
              {"stamp_s", frame.stamp_s},
              {"received_s", received_s},
              {"frame_id", frame.frame_id},
              {"width", frame.bgr.cols},
              {"height", frame.bgr.rows},
              {"rgb", DataUrl(frame.bgr, settings_.jpeg_quality)},
              {"depth", nullptr}};
  if (!frame.depth.empty()) {  // a replayed record has no depth
    // At half size: the page shows depth at 320x240, and a quarter of the pixels is a quarter of
    // the colour mapping and encoding (nearest, so that holes stay holes).
    cv::Mat half;
    cv::resize(frame.depth, half, cv::Size(), 0.5, 0.5, cv::INTER_NEAREST);
    out["depth"] = DataUrl(DepthColours(half, settings_.depth_min_m, settings_.depth_max_m),
                           settings_.jpeg_quality);
  }
  auto text = std::make_shared<const std::string>(out.dump());
  const std::lock_guard lock(mutex_);
  frame_json_ = std::move(text);
  ++frame_version_;
  Changed(true);
}

void ViewModel::OnReply(const messaging::DetectReply& reply) {
  const std::lock_guard lock(mutex_);
  reply_ = reply;
  reply_received_s_ = NowS();
  Changed(true);
}

void ViewModel::OnCraneState(const CraneStateView& state) {
  const std::lock_guard lock(mutex_);
  // The cycle rate comes from two states a second or more apart (crane/state runs at ~10 Hz).
  if (!crane_before_ || (crane_ && state.stamp_s - crane_before_->stamp_s > 2.0)) {
    crane_before_ = crane_;
  }
  crane_ = state;
  Changed();
}

void ViewModel::OnPickEvent(const PickEventView& event) {
  const std::lock_guard lock(mutex_);
  if (event.phase == "detect" && reply_) {
    chosen_ = ChosenCandidate(event.outcome);
    chosen_for_seq_ = reply_->seq;
  }
  if (event.phase == "approach") approach_ = event;  // drawn until the next approach
  events_.push_back(event);
  while (static_cast<int>(events_.size()) > settings_.event_history) events_.pop_front();
  Changed(event.phase == "detect");
}

void ViewModel::OnWorldEvent(const WorldEventView& event) {
  const std::lock_guard lock(mutex_);
  table_.logs_left = event.logs_left;
  if (event.grasp) {
    // A grasp that did not hold is decided at once; one that held waits for its release.
    if (!last_counted_) {
      ++(last_ideal_ == "held" ? table_.physical_failure : table_.inaccurate_detection);
    }
    ++table_.attempts;
    last_held_ = event.outcome == "held";
    last_ideal_ = event.ideal_outcome;
    last_counted_ = false;
    if (!last_held_) {
      ++(last_ideal_ == "held" ? table_.physical_failure : table_.inaccurate_detection);
      last_counted_ = true;
    }
  } else if (!last_counted_ && last_held_) {
    if (event.in_container) {
      ++table_.successes;
    } else {
      ++(last_ideal_ == "held" ? table_.physical_failure : table_.inaccurate_detection);
    }
    last_counted_ = true;
  }
  Changed();
}

void ViewModel::OnGraspdStatus(const GraspdStatusView& status) {
  const std::lock_guard lock(mutex_);
  if (!graspd_ || status.requests != graspd_->requests) {
    pipeline_ms_.push_back(status.last_pipeline_ms);
    while (static_cast<int>(pipeline_ms_.size()) > settings_.latency_history) {
      pipeline_ms_.pop_front();
    }
  }
  graspd_ = status;
  Changed();
}

std::uint64_t ViewModel::version() const {
  const std::lock_guard lock(mutex_);
  return version_;
}

std::uint64_t ViewModel::frame_version() const {
  const std::lock_guard lock(mutex_);
  return frame_version_;
}

std::uint64_t ViewModel::urgent_version() const {
  const std::lock_guard lock(mutex_);
  return urgent_version_;
}

std::shared_ptr<const std::string> ViewModel::FrameJson() const {
  const std::lock_guard lock(mutex_);
  return frame_json_;
}

TableCounts ViewModel::table() const {
  const std::lock_guard lock(mutex_);
  return table_;
}

std::shared_ptr<const std::string> ViewModel::StateJson() const {
  const std::lock_guard lock(mutex_);
  if (state_json_) return state_json_;
  json out = {{"type", "state"}, {"version", version_}, {"now_s", NowS()}};

  if (reply_) {
    json candidates = json::array();
    for (const detection::Candidate& c : reply_->candidates) {
      json one = {{"x", c.rect.x},
                  {"y", c.rect.y},
                  {"w", c.rect.w},
                  {"h", c.rect.h},
                  {"theta_deg", Degrees(c.rect.theta)},
                  {"score", c.score},
                  {"passed", c.passed},
                  {"rejection", c.rejection},
                  {"p_WG", Point(c.p_WG)}};
      if (!c.mask.empty()) {
        const std::vector<std::uint32_t> runs = messaging::EncodeRle(c.mask);
        one["mask"] = {{"width", c.mask.cols}, {"height", c.mask.rows}, {"rle", runs}};
      }
      candidates.push_back(std::move(one));
    }
    json chosen = nullptr;
    if (chosen_ && chosen_for_seq_ == reply_->seq) chosen = *chosen_;
    char guid[32];
    std::snprintf(guid, sizeof guid, "%016llx", static_cast<unsigned long long>(reply_->guid));
    out["detection"] = {{"guid", guid},
                        {"seq", reply_->seq},
                        {"status", messaging::ToString(reply_->status)},
                        {"message", reply_->message},
                        {"frame_stamp_s", reply_->frame_stamp_s},
                        {"received_s", reply_received_s_},
                        {"model_id", reply_->model_id},
                        {"pipeline_ms", reply_->timing.pipeline.total_ms},
                        {"candidates", std::move(candidates)},
                        {"chosen", chosen}};
  } else {
    out["detection"] = nullptr;
  }

  if (crane_) {
    json plc = {{"link", crane_->plc_link},
                {"status", crane_->plc_status},
                {"status_bits", StatusBits(crane_->plc_status)},
                {"cycles", crane_->plc_cycles},
                {"missed", crane_->plc_missed},
                {"timeouts", crane_->plc_timeouts},
                {"reconnects", crane_->plc_reconnects},
                {"cycle_hz", nullptr}};
    if (crane_before_ && crane_->stamp_s > crane_before_->stamp_s &&
        crane_->plc_cycles >= crane_before_->plc_cycles) {
      plc["cycle_hz"] = static_cast<double>(crane_->plc_cycles - crane_before_->plc_cycles) /
                        (crane_->stamp_s - crane_before_->stamp_s);
    }
    json waypoints = json::array();
    if (approach_) {
      kinematics::GraspInW grasp;
      grasp.p_WG = approach_->p_WG;
      grasp.yaw = approach_->yaw_W;
      grasp.opening = approach_->opening;
      grasp.p_W_centroid = approach_->p_WG;
      try {
        const Eigen::Vector3d p_now =
            kinematics::ComputeGrapplePose(settings_.crane, crane_->measured).p_WG;
        for (const kinematics::Waypoint& w :
             kinematics::PlanPickAndPlace(settings_.crane, settings_.cell, grasp, p_now)) {
          waypoints.push_back({{"name", w.name}, {"p", Point(w.target.p_WG)}});
        }
      } catch (const std::invalid_argument&) {
        // A grasp the plan refuses draws no waypoints; the sequencer refused it too.
      }
    }
    out["crane"] = {{"stamp_s", crane_->stamp_s},
                    {"state", crane_->sequencer_state},
                    {"measured", Joints(crane_->measured)},
                    {"setpoint", Joints(crane_->setpoint)},
                    {"points", CranePoints(settings_.crane, crane_->measured)},
                    {"waypoints", std::move(waypoints)},
                    {"plc", std::move(plc)}};
  } else {
    out["crane"] = nullptr;
  }
  out["cell"] = {{"container", Point(settings_.cell.p_W_container)},
                 {"container_yaw", settings_.cell.container_yaw},
                 {"container_size", Point(settings_.cell.container_size)},
                 {"safe_height", settings_.cell.safe_height}};

  if (graspd_) {
    out["graspd"] = {{"stamp_s", graspd_->stamp_s},
                     {"state", graspd_->state},
                     {"model_id", graspd_->model_id},
                     {"requests", graspd_->requests},
                     {"errors", graspd_->errors},
                     {"queued", graspd_->queued},
                     {"last_pipeline_ms", graspd_->last_pipeline_ms},
                     {"pipeline_ms_history", pipeline_ms_}};
  } else {
    out["graspd"] = nullptr;
  }

  json events = json::array();
  for (const PickEventView& e : events_) {
    events.push_back({{"stamp_s", e.stamp_s},
                      {"run_id", e.run_id},
                      {"attempt", e.attempt},
                      {"phase", e.phase},
                      {"outcome", e.outcome}});
  }
  out["events"] = std::move(events);
  out["table"] = {{"attempts", table_.attempts},
                  {"successes", table_.successes},
                  {"inaccurate_detection", table_.inaccurate_detection},
                  {"physical_failure", table_.physical_failure},
                  {"logs_left", table_.logs_left < 0 ? json(nullptr) : json(table_.logs_left)}};
  state_json_ = std::make_shared<const std::string>(out.dump());
  return state_json_;
}

}  // namespace cranepick::view
