#include "sim/cell/world_dds.h"

#include <cmath>
#include <optional>
#include <string>
#include <utility>

#include "idl/topics.h"

namespace cranepick::sim {

namespace {

constexpr dds_attach_t kPickReady = 1;
constexpr dds_attach_t kWake = 2;

double UnixSeconds(std::chrono::system_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

}  // namespace

detection::RgbdFrame ToRgbdFrame(const WorldFrame& frame, const CameraModel& camera) {
  detection::RgbdFrame out;
  out.bgr = frame.frame.bgr;
  out.depth = frame.frame.depth;
  const CameraIntrinsics& k = camera.intrinsics;
  out.intrinsics = detection::CameraIntrinsics{k.fx, k.fy, k.cx, k.cy, k.width, k.height};
  out.X_WC = camera.X_WC;
  out.stamp_s = UnixSeconds(frame.wall);
  out.frame_id = camera.name;
  return out;
}

std::optional<CommandedGrasp> CommandedGraspOf(const cranepick_msg_PickEvent& event) {
  if (event.attempt == 0 || !(event.opening_m > 0.0)) return std::nullopt;
  CommandedGrasp grasp;
  grasp.attempt = event.attempt;
  grasp.p_WG = Eigen::Vector3d(event.p_WG.x, event.p_WG.y, event.p_WG.z);
  grasp.yaw = event.yaw_W_rad;
  grasp.opening = event.opening_m;
  if (!grasp.p_WG.allFinite() || !std::isfinite(grasp.yaw) || !std::isfinite(grasp.opening)) {
    return std::nullopt;
  }
  return grasp;
}

WorldDds::WorldDds(int domain, CameraModel camera, const dds::ParticipantSecurity* security)
    : camera_(std::move(camera)),
      participant_(static_cast<dds_domainid_t>(domain), security),
      camera_publisher_(participant_),
      event_topic_(participant_, cranepick_msg_WorldEvent_desc, idl::kWorldEventTopic),
      event_writer_(participant_, event_topic_, dds::ReliableQos(64)),
      pick_topic_(participant_, cranepick_msg_PickEvent_desc, idl::kPickEventTopic),
      pick_reader_(participant_, pick_topic_, dds::ReliableQos(64)),
      pick_ready_(pick_reader_),
      wake_(participant_),
      waitset_(participant_) {
  waitset_.Attach(pick_ready_, kPickReady);
  waitset_.Attach(wake_, kWake);
}

WorldDds::~WorldDds() { Stop(); }

void WorldDds::PublishFrame(const WorldFrame& frame) const {
  camera_publisher_.Publish(ToRgbdFrame(frame, camera_));
}

void WorldDds::PublishEvent(const WorldEvent& event) const {
  const bool grasp = event.kind == WorldEventKind::kGrasp;
  std::string kind = grasp ? "grasp" : "release";
  std::string outcome(grasp ? GraspReasonName(event.reason) : ReleasePlaceName(event.place));
  std::string ideal(event.ideal_reason ? GraspReasonName(*event.ideal_reason) : "");
  cranepick_msg_WorldEvent sample{};
  sample.stamp_s = UnixSeconds(std::chrono::system_clock::now());
  sample.attempt = event.attempt;
  sample.kind = kind.data();
  sample.held_log_id = event.log_id;
  sample.outcome_reason = outcome.data();
  sample.ideal_outcome_reason = ideal.data();
  sample.released_in_container = event.in_container();
  sample.logs_left = static_cast<std::uint32_t>(event.logs_left);
  event_writer_.Write(sample);
}

void WorldDds::StartPickEvents(std::function<void(const CommandedGrasp&)> on_grasp) {
  if (running_.exchange(true)) return;
  pick_thread_ = std::thread([this, on_grasp = std::move(on_grasp)] {
    while (running_) {
      waitset_.Wait(std::chrono::milliseconds(500));
      if (!running_) break;
      pick_reader_.TakeEach(
          [&on_grasp](const cranepick_msg_PickEvent& event, const dds_sample_info_t& /*info*/) {
            if (const auto grasp = CommandedGraspOf(event)) on_grasp(*grasp);
          });
    }
  });
}

void WorldDds::Stop() {
  if (!running_.exchange(false)) return;
  wake_.Trigger();
  if (pick_thread_.joinable()) pick_thread_.join();
}

}  // namespace cranepick::sim
