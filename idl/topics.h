#pragma once

/// @file
/// The DDS topic names of cranepick (DESIGN.md §3), next to the types in `cranepick_idl/*.idl`.
/// The service topics follow ROS 2's rmw_cyclonedds naming ("rq/<service>Request",
/// "rr/<service>Reply"); the message topics are plain DDS topics.

namespace cranepick::idl {

/// DetectGrasps_Request_, client → graspd.
inline constexpr const char* kDetectRequestTopic = "rq/detect_graspsRequest";
/// DetectGrasps_Response_, graspd → client.
inline constexpr const char* kDetectReplyTopic = "rr/detect_graspsReply";
/// RgbdFrame, camera driver or simulated world → graspd.
inline constexpr const char* kCameraTopic = "camera/rgbd";
/// GraspdStatus, graspd → monitoring.
inline constexpr const char* kGraspdStatusTopic = "graspd/status";
/// CraneState, sequencer → monitoring.
inline constexpr const char* kCraneStateTopic = "crane/state";
/// PickEvent, sequencer → monitoring and the world.
inline constexpr const char* kPickEventTopic = "crane/pick_events";
/// WorldEvent, simulated world → monitoring and tests.
inline constexpr const char* kWorldEventTopic = "sim/world_events";

}  // namespace cranepick::idl
