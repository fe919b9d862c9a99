#pragma once

/// @file
/// The world's DDS side: camera frames on `camera/rgbd` (messaging::CameraPublisher), world events
/// on `sim/world_events` (cranepick::msg::WorldEvent, reliable keep-last 64) and the sequencer's
/// pick events from `crane/pick_events` (reliable keep-last 64), read on a waitset thread of its
/// own.
///
/// On the wire a WorldEvent carries `kind` "grasp" or "release"; for a grasp, `outcome_reason`
/// and `ideal_outcome_reason` are GraspReasonName()s ("" for the ideal one when no commanded
/// grasp was known), `held_log_id` the log held or −1; for a release, `held_log_id` is the log
/// released, `outcome_reason` where it came to rest (ReleasePlaceName: "container", "rim",
/// "floor") and `released_in_container` whether that is the container. `stamp_s` is the Unix
/// time of the event; `logs_left` counts the logs not in the container.

#include <atomic>
#include <chrono>
#include <functional>
#include <thread>

#include "cranepick_idl/CraneState.h"
#include "cranepick_idl/WorldEvent.h"
#include "detection/types.h"
#include "messaging/camera_topic.h"
#include "messaging/dds.h"
#include "sim/cell/world_server.h"
#include "sim/render/camera.h"
#include "sim/world/world.h"

namespace cranepick::sim {

/// A frame of the world as the camera driver would publish it: the stereo depth, the camera's
/// intrinsics and pose, stamped with the real time of the snapshot.
detection::RgbdFrame ToRgbdFrame(const WorldFrame& frame, const CameraModel& camera);

/// The commanded grasp a PickEvent carries; nullopt when it carries none (attempt 0 or no
/// opening, as for the detect phase).
std::optional<CommandedGrasp> CommandedGraspOf(const cranepick_msg_PickEvent& event);

class WorldDds final {
 public:
  /// Joins DDS domain `domain`, with DDS Security when `security` is given (it must outlive
  /// the constructor only). Throws dds::DdsError when a DDS call fails.
  WorldDds(int domain, CameraModel camera, const dds::ParticipantSecurity* security = nullptr);
  ~WorldDds();
  WorldDds(const WorldDds&) = delete;
  WorldDds& operator=(const WorldDds&) = delete;

  /// Thread-safe (DDS writers are).
  void PublishFrame(const WorldFrame& frame) const;
  void PublishEvent(const WorldEvent& event) const;

  /// Starts the pick-event thread: `on_grasp` is called, on that thread, for every received
  /// PickEvent that carries a commanded grasp.
  void StartPickEvents(std::function<void(const CommandedGrasp&)> on_grasp);
  /// Stops the pick-event thread (idempotent).
  void Stop();

 private:
  CameraModel camera_;
  dds::Participant participant_;
  messaging::CameraPublisher camera_publisher_;
  dds::Topic event_topic_;
  dds::Writer<cranepick_msg_WorldEvent> event_writer_;
  dds::Topic pick_topic_;
  dds::Reader<cranepick_msg_PickEvent> pick_reader_;
  dds::ReadCondition pick_ready_;
  dds::GuardCondition wake_;
  dds::WaitSet waitset_;
  std::atomic<bool> running_{false};
  std::thread pick_thread_;
};

}  // namespace cranepick::sim
