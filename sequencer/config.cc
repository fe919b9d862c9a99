#include "sequencer/config.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/angles.h"
#include "kinematics/forward_kinematics.h"
#include "messaging/dds_security_config.h"

namespace cranepick::sequencer {

namespace {

std::chrono::milliseconds Milliseconds(const ConfigNode& node, std::string_view key, double lo,
                                       double hi) {
  return std::chrono::milliseconds(std::lround(node.NumberIn(key, lo, hi)));
}

bool Boolean(const ConfigNode& node, std::string_view key) {
  const std::string text = node.String(key);
  if (text == "true") return true;
  if (text == "false") return false;
  node.Fail(key, "must be true or false (got '" + text + "')");
}

MotionSettings ParseMotion(const ConfigNode& node) {
  node.ExpectOnlyKeys({"speed_fraction", "path_step_m", "path_yaw_step_deg", "max_joint_step",
                       "ik_budget_ms", "dwell_ms", "settle_timeout_s", "grip_stall_window_ms",
                       "grip_stall_motion_m", "plc_clock_stall_ms", "tolerance"});
  MotionSettings m;
  m.speed_fraction = node.NumberIn("speed_fraction", 0.01, 1.0);
  m.path_step = node.NumberIn("path_step_m", 1e-4, 0.2);
  m.path_yaw_step = Radians(node.NumberIn("path_yaw_step_deg", 0.01, 30.0));
  m.max_joint_step = node.NumberIn("max_joint_step", 1e-3, 1.0);
  m.ik_budget = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::duration<double, std::milli>(node.NumberIn("ik_budget_ms", 0.1, 10000.0)));
  m.dwell = node.NumberIn("dwell_ms", 0.0, 10000.0) / 1000.0;
  m.settle_timeout = node.NumberIn("settle_timeout_s", 0.1, 600.0);
  m.grip_stall_window = node.NumberIn("grip_stall_window_ms", 10.0, 10000.0) / 1000.0;
  m.grip_stall_motion = node.NumberIn("grip_stall_motion_m", 1e-5, 0.05);
  m.plc_clock_stall = Milliseconds(node, "plc_clock_stall_ms", 10.0, 60000.0);
  const ConfigNode tolerance = node.Child("tolerance");
  tolerance.ExpectOnlyKeys(
      {"slew_deg", "boom_deg", "jib_deg", "telescope_m", "rotator_deg", "grapple_m"});
  m.tolerance = {Radians(tolerance.NumberIn("slew_deg", 1e-3, 10.0)),
                 Radians(tolerance.NumberIn("boom_deg", 1e-3, 10.0)),
                 Radians(tolerance.NumberIn("jib_deg", 1e-3, 10.0)),
                 tolerance.NumberIn("telescope_m", 1e-5, 0.1),
                 Radians(tolerance.NumberIn("rotator_deg", 1e-3, 30.0)),
                 tolerance.NumberIn("grapple_m", 1e-5, 0.1)};
  return m;
}

DetectSettings ParseDetect(const ConfigNode& node) {
  node.ExpectOnlyKeys({"timeout_ms", "retries", "retry_delay_ms", "settle_ms", "max_candidates",
                       "sanity_checks", "max_unusable_detections", "frame_after_park",
                       "max_tries_per_grasp", "same_grasp_radius_m", "same_grasp_yaw_deg",
                       "prefer_untried_logs", "same_log_length_m", "max_tries_per_log"});
  DetectSettings d;
  d.timeout = Milliseconds(node, "timeout_ms", 1.0, 600000.0);
  d.retries = node.Integer("retries", 0, 100);
  d.retry_delay = Milliseconds(node, "retry_delay_ms", 0.0, 60000.0);
  d.settle = node.NumberIn("settle_ms", 0.0, 60000.0) / 1000.0;
  d.max_candidates = node.Integer("max_candidates", 1, 100);
  d.sanity_checks = Boolean(node, "sanity_checks");
  d.max_unusable_detections = node.Integer("max_unusable_detections", 1, 100);
  d.frame_after_park = Boolean(node, "frame_after_park");
  // Optional (older configs lack them): the defaults of DetectSettings.
  if (node.Has("max_tries_per_grasp"))
    d.max_tries_per_grasp = node.Integer("max_tries_per_grasp", 1, 100);
  if (node.Has("same_grasp_radius_m"))
    d.same_grasp_radius = node.NumberIn("same_grasp_radius_m", 0.0, 1.0);
  if (node.Has("same_grasp_yaw_deg"))
    d.same_grasp_yaw = Radians(node.NumberIn("same_grasp_yaw_deg", 0.0, 90.0));
  if (node.Has("prefer_untried_logs")) d.prefer_untried_logs = node.Boolean("prefer_untried_logs");
  if (node.Has("max_tries_per_log"))
    d.max_tries_per_log = node.Integer("max_tries_per_log", 0, 100);
  if (node.Has("same_log_length_m"))
    d.same_log_length = node.NumberIn("same_log_length_m", 0.0, 20.0);
  return d;
}

GripSettings ParseGrip(const ConfigNode& node) {
  node.ExpectOnlyKeys({"surface_to_axis_diameters", "floor_clearance_m"});
  GripSettings g;
  g.surface_to_axis = node.NumberIn("surface_to_axis_diameters", 0.0, 1.0);
  g.floor_clearance = node.NumberIn("floor_clearance_m", 0.0, 0.2);
  return g;
}

RecoverySettings ParseRecovery(const ConfigNode& node) {
  node.ExpectOnlyKeys({"raise_after_stop", "reconnect_wait_ms", "resume_after_link_loss"});
  RecoverySettings r;
  r.raise_after_stop = Boolean(node, "raise_after_stop");
  r.reconnect_wait = Milliseconds(node, "reconnect_wait_ms", 0.0, 600000.0);
  if (node.Has("resume_after_link_loss")) {
    r.resume_after_link_loss = node.Integer("resume_after_link_loss", 0, 100);
    if (r.resume_after_link_loss > 0 && !r.raise_after_stop) {
      node.Fail("resume_after_link_loss",
                "resuming needs raise_after_stop: true (a run goes on only from the safe height)");
    }
  }
  return r;
}

PlcLinkSettings ParsePlc(const ConfigNode& node, const std::filesystem::path& base_dir) {
  node.ExpectOnlyKeys({"host", "port", "rate_hz", "transaction_timeout_ms", "connect_timeout_ms",
                       "activate_timeout_ms", "realtime_priority", "lock_memory", "tls"});
  PlcLinkSettings p;
  if (node.Has("tls") && !node.String("tls").empty()) {
    p.tls =
        plc::TlsFolder(std::filesystem::absolute(base_dir / node.String("tls")).lexically_normal());
  }
  p.host = node.String("host");
  p.port = static_cast<std::uint16_t>(node.Integer("port", 1, 65535));
  p.rate_hz = node.NumberIn("rate_hz", 1.0, 1000.0);
  p.transaction_timeout = Milliseconds(node, "transaction_timeout_ms", 1.0, 60000.0);
  p.connect_timeout = Milliseconds(node, "connect_timeout_ms", 1.0, 600000.0);
  p.activate_timeout = Milliseconds(node, "activate_timeout_ms", 1.0, 600000.0);
  // Optional: a config without them runs the cycle thread with ordinary scheduling.
  if (node.Has("realtime_priority")) {
    p.realtime_priority = node.Integer("realtime_priority", 0, kMaxRealtimePriority);
  }
  if (node.Has("lock_memory")) p.lock_memory = node.Boolean("lock_memory");
  return p;
}

DdsSettings ParseDds(const ConfigNode& node, const std::filesystem::path& base_dir) {
  node.ExpectOnlyKeys({"domain", "state_rate_hz", "security", "allow_insecure"});
  DdsSettings d;
  d.security = dds::ParseSecuritySettings(node, base_dir);
  d.domain = static_cast<std::uint32_t>(node.Integer("domain", 0, 232));
  d.state_rate_hz = node.NumberIn("state_rate_hz", 0.1, 1000.0);
  return d;
}

}  // namespace

kinematics::JointVector ParseParkConfiguration(const ConfigNode& node) {
  node.ExpectOnlyKeys({"slew_deg", "boom_deg", "jib_deg", "telescope_m", "rotator_deg"});
  // Each value read before any is stored: a ConfigError thrown from inside Eigen's comma
  // initializer aborts in its destructor (found by tests/fuzz/config_fuzz.cc).
  const double slew = node.Degrees("slew_deg");
  const double boom = node.Degrees("boom_deg");
  const double jib = node.Degrees("jib_deg");
  const double telescope = node.Number("telescope_m");
  const double rotator = node.Degrees("rotator_deg");
  kinematics::JointVector q;
  q << slew, boom, jib, telescope, rotator;
  return q;
}

SequencerConfig ParseSequencerConfig(const ConfigNode& root, const kinematics::CraneModel& model,
                                     const std::filesystem::path& base_dir) {
  root.ExpectOnlyKeys(
      {"cell", "park", "motion", "detect", "grip", "recovery", "plc", "dds", "run"});
  SequencerConfig config;
  config.cell = kinematics::ParseCellLayout(root.Child("cell"));
  const ConfigNode park = root.Child("park");
  config.park = ParseParkConfiguration(park);
  for (int i = 0; i < kinematics::kNumJoints; ++i) {
    if (!model.limits[i].Contains(config.park[i])) {
      std::ostringstream problem;
      problem << "is outside the crane's limits [" << model.limits[i].min << ", "
              << model.limits[i].max << "] (joint units)";
      const std::string joint(kinematics::JointName(i));
      park.Fail(joint + (i == 3 ? "_m" : "_deg"), problem.str());
    }
  }
  const double park_z = kinematics::ComputeGrapplePose(model, config.park).p_WG.z();
  if (park_z < config.cell.safe_height) {
    std::ostringstream problem;
    problem << "puts the grapple at z = " << park_z << " m, below cell.safe_height_m "
            << config.cell.safe_height << " m";
    park.Fail("(configuration)", problem.str());
  }
  config.motion = ParseMotion(root.Child("motion"));
  config.detect = ParseDetect(root.Child("detect"));
  config.grip = ParseGrip(root.Child("grip"));
  config.recovery = ParseRecovery(root.Child("recovery"));
  config.plc = ParsePlc(root.Child("plc"), base_dir);
  config.dds = ParseDds(root.Child("dds"), base_dir);
  const ConfigNode run = root.Child("run");
  run.ExpectOnlyKeys({"max_attempts", "speed"});
  config.max_attempts = run.Integer("max_attempts", 0, std::numeric_limits<int>::max());
  config.speed = run.NumberIn("speed", 0.01, 1000.0);
  return config;
}

SequencerConfig LoadSequencerConfig(const std::filesystem::path& file,
                                    const kinematics::CraneModel& model) {
  return ParseSequencerConfig(ConfigNode::LoadFile(file), model,
                              std::filesystem::absolute(file).parent_path());
}

double ParsePlcScanPeriod(const ConfigNode& crane_root) {
  return 1.0 / crane_root.Child("hydraulics").NumberIn("scan_rate_hz", 1.0, 100000.0);
}

plc::ClientOptions MakeClientOptions(const SequencerConfig& config,
                                     const kinematics::CraneModel& model) {
  plc::ClientOptions options;
  options.host = config.plc.host;
  options.port = config.plc.port;
  options.tls = config.plc.tls;
  options.rate_hz = std::min(1000.0, config.plc.rate_hz * config.speed);
  options.connect_timeout = config.plc.connect_timeout;
  options.transaction_timeout = config.plc.transaction_timeout;
  options.realtime_priority = config.plc.realtime_priority;
  for (int i = 0; i < kinematics::kNumJoints; ++i) {
    options.min[i] = model.limits[i].min;
    options.max[i] = model.limits[i].max;
  }
  constexpr int kGrapple = static_cast<int>(plc::Axis::kGrapple);
  options.min[kGrapple] = model.grapple.min_opening;
  options.max[kGrapple] = model.grapple.max_opening;
  return options;
}

}  // namespace cranepick::sequencer
