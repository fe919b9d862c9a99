#pragma once

/// @file
/// The sequencer's configuration (`deploy/config/sequencer.yaml`): the cell, the park
/// configuration, how motion is streamed and checked, detection retries, the PLC link and DDS.
/// docs/sequencer.md explains every key.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include "common/config.h"
#include "kinematics/crane_model.h"
#include "kinematics/waypoints.h"
#include "messaging/dds_security.h"
#include "plc/client.h"
#include "plc/registers.h"

namespace cranepick::sequencer {

/// How a path is cut into points, timed and checked (section `motion`).
struct MotionSettings {
  /// Fraction of each joint's rate limit the planned motion uses, in (0, 1]: the PLC's ramp then
  /// always keeps up with the streamed setpoints, so the reference follows the planned path.
  double speed_fraction = 0.6;
  double path_step = 0.01;       ///< longest task-space step between path points, m
  double path_yaw_step = 0.035;  ///< largest yaw step between path points, rad
  double max_joint_step = 0.05;  ///< largest normalised joint step between points
  std::chrono::nanoseconds ik_budget{std::chrono::milliseconds(50)};  ///< per path point
  /// Joint-space in-position tolerances (rad, m) for slew..rotator and the grapple opening.
  plc::AxisValues tolerance{};
  double dwell = 0.15;               ///< in tolerance this long before a waypoint counts, PLC s
  double settle_timeout = 10.0;      ///< waypoint deadline after its planned motion, PLC s
  double grip_stall_window = 0.3;    ///< grapple stalled on a log: moved less than...
  double grip_stall_motion = 0.002;  ///< ...this (m) over the window (PLC s)
  /// No new PLC scan count for this long (real time) while the link is up is a PLC fault.
  std::chrono::milliseconds plc_clock_stall{1000};
};

/// Detection requests (section `detect`). Inference takes real time: these are not scaled.
struct DetectSettings {
  std::chrono::milliseconds timeout{5000};  ///< one request
  int retries = 2;                          ///< further requests after a timeout or an ERROR reply
  std::chrono::milliseconds retry_delay{500};
  double settle = 0.3;  ///< wait at park before detecting, PLC s (the boom stops swinging)
  int max_candidates = 5;
  bool sanity_checks = true;
  /// Detections in a row with candidates but none usable before the run ends.
  int max_unusable_detections = 2;
  /// A reply on a frame taken before the crane reached park (it may show the boom, or a log
  /// already picked) is refused and retried like an ERROR.
  bool frame_after_park = true;
  /// A candidate counts as the same grasp as an earlier attempt of the run when its detected
  /// centre lies within `same_grasp_radius` (m, in W, so a log lying below a picked one is another
  /// grasp) and its yaw within `same_grasp_yaw` (rad, modulo pi). A grasp tried this often is
  /// skipped: the world does not change when a grasp fails, and the detector would offer the same
  /// one for ever.
  int max_tries_per_grasp = 2;
  double same_grasp_radius = 0.03;
  double same_grasp_yaw = 0.26;
  /// Candidates on the log of an earlier attempt of the run (OnATriedLog) are considered after
  /// every other: a log that failed once (pinned, or a neighbour in the jaws' way) most often fails
  /// again wherever along it it is taken, and taking another first may free it.
  bool prefer_untried_logs = false;
  /// ...a candidate counting as on that log when it lies on the earlier grasp's log axis (within
  /// half its diameter and same_grasp_radius, across and in height), at most this far along it, m.
  double same_log_length = 1.0;
  /// > 0: a candidate on a log tried this often in a row (TriesOnLogInARow: no attempt on another
  /// log since, which may have freed it) is skipped: a log pinned under another fails wherever
  /// along it it is taken, and every try costs a pick's time and a disturbed pile. 0: no limit.
  int max_tries_per_log = 0;
};

/// Where G goes down to at the pick (section `grip`). Detection's p_WG lies on the log's visible
/// surface; G is where the log's axis sits when held (docs/crane.md).
struct GripSettings {
  /// G is commanded this many log diameters below detection's p_WG: the median visible surface
  /// of a cylinder seen from above lies 0.43 diameters above its axis.
  double surface_to_axis = 0.43;
  /// ...but never so low that the open jaw tips come closer to the floor (z = 0) than this, m.
  double floor_clearance = 0.005;
};

/// After a safe stop (section `recovery`).
struct RecoverySettings {
  bool raise_after_stop = true;  ///< raise to the safe height when the link and the PLC allow
  std::chrono::milliseconds reconnect_wait{2000};  ///< real time to wait for a lost link
  /// How many times a run may go on after a safe stop that a PLC link loss caused, once the link
  /// is back and the crane held at the safe height; 0 (the shipped default): the run stops held.
  int resume_after_link_loss = 0;
};

/// The PLC link (section `plc`).
struct PlcLinkSettings {
  std::string host = "127.0.0.1";
  std::uint16_t port = 5020;
  double rate_hz = 100.0;  ///< client cycle at speed 1; it scales with the speed, up to 1000 Hz
  std::chrono::milliseconds transaction_timeout{100};  ///< real time (a network round trip)
  std::chrono::milliseconds connect_timeout{2000};
  std::chrono::milliseconds activate_timeout{2000};
  int realtime_priority = 0;  ///< SCHED_FIFO priority of the PLC cycle thread, 0: ordinary
  bool lock_memory = false;   ///< mlockall the process (no page faults in the cycle)
  /// plc.tls: Modbus/TCP Security with the files of this cranepick-pki tls folder (relative to
  /// the config); absent or "": plain Modbus/TCP.
  plc::TlsSettings tls;
};

struct DdsSettings {
  std::uint32_t domain = 0;
  dds::SecuritySettings security;  ///< dds.security, dds.allow_insecure (docs/security.md)
  double state_rate_hz = 20.0;     ///< CraneState publication rate (real time)
};

/// Everything crane-sequencer reads from its YAML.
struct SequencerConfig {
  kinematics::CellLayout cell;
  kinematics::JointVector park = kinematics::JointVector::Zero();  ///< rad, m
  MotionSettings motion;
  DetectSettings detect;
  GripSettings grip;
  RecoverySettings recovery;
  PlcLinkSettings plc;
  DdsSettings dds;
  int max_attempts = 0;  ///< picks per run, 0 for no limit
  /// Simulated time per real time of the world behind the PLC (1 for the real crane): real-time
  /// deadlines of motion are divided by it.
  double speed = 1.0;
};

/// Reads the `park` section: slew_deg, boom_deg, jib_deg, telescope_m, rotator_deg (the layout
/// crane-plan reads too).
kinematics::JointVector ParseParkConfiguration(const ConfigNode& node);

/// Parses and validates a sequencer config against the crane: the park configuration inside the
/// joint limits with G at or above the safe height. Relative paths (dds.security) are taken from
/// `base_dir`. Throws ConfigError naming file, key, problem.
SequencerConfig ParseSequencerConfig(const ConfigNode& root, const kinematics::CraneModel& model,
                                     const std::filesystem::path& base_dir = {});
SequencerConfig LoadSequencerConfig(const std::filesystem::path& file,
                                    const kinematics::CraneModel& model);

/// The PLC's scan period (s) from a crane.yaml document (`hydraulics.scan_rate_hz`): the unit
/// of the PLC's own clock, on which the sequencer paces motion.
double ParsePlcScanPeriod(const ConfigNode& crane_root);

/// PLC client options for the link settings: the crane's joint limits and the grapple's opening
/// range as setpoint limits, the cycle rate scaled by the speed factor (at most 1000 Hz).
plc::ClientOptions MakeClientOptions(const SequencerConfig& config,
                                     const kinematics::CraneModel& model);

}  // namespace cranepick::sequencer
