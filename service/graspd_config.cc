#include "service/graspd_config.h"

#include <cmath>
#include <stdexcept>
#include <string_view>

#include "messaging/dds_security_config.h"

namespace cranepick::service {

namespace {

std::chrono::milliseconds Milliseconds(const ConfigNode& node, std::string_view key, double lo_s,
                                       double hi_s) {
  return std::chrono::milliseconds(std::llround(node.NumberIn(key, lo_s, hi_s) * 1000.0));
}

std::filesystem::path PathAt(const ConfigNode& node, std::string_view key,
                             const std::filesystem::path& base_dir) {
  const std::filesystem::path path = node.String(key);
  if (path.empty()) node.Fail(key, "must not be empty");
  return std::filesystem::absolute(base_dir / path).lexically_normal();
}

}  // namespace

const char* ToString(FrameSourceKind kind) {
  switch (kind) {
    case FrameSourceKind::kDds:
      return "dds";
    case FrameSourceKind::kFiles:
      return "files";
    case FrameSourceKind::kInline:
      return "inline";
  }
  return "?";
}

FrameSourceKind ParseFrameSourceKind(const std::string& name) {
  if (name == "dds") return FrameSourceKind::kDds;
  if (name == "files") return FrameSourceKind::kFiles;
  if (name == "inline") return FrameSourceKind::kInline;
  throw std::invalid_argument("frame source '" + name + "' is not one of dds, files, inline");
}

detection::Convolution ParseConvolution(const std::string& name) {
  if (name == "auto") return detection::Convolution::kAuto;
  if (name == "opencv") return detection::Convolution::kOpenCV;
  if (name == "fast") return detection::Convolution::kFast;
  throw std::invalid_argument("convolution '" + name + "' is not one of auto, opencv, fast");
}

GraspdConfig ParseGraspdConfig(const ConfigNode& root, const std::filesystem::path& base_dir) {
  root.ExpectOnlyKeys({"dds", "model", "frames", "checks", "watchdog", "memory"});
  GraspdConfig config;

  const ConfigNode dds = root.Child("dds");
  dds.ExpectOnlyKeys({"domain", "queue_limit", "status_period_s", "reply_match_timeout_s",
                      "security", "allow_insecure"});
  config.domain = static_cast<std::uint32_t>(dds.Integer("domain", 0, 232));
  config.security_settings = dds::ParseSecuritySettings(dds, base_dir);
  config.queue_limit = dds.Integer("queue_limit", 1, 100000);
  config.status_period = Milliseconds(dds, "status_period_s", 0.01, 3600.0);
  config.reply_match_timeout = Milliseconds(dds, "reply_match_timeout_s", 0.0, 60.0);

  const ConfigNode model = root.Child("model");
  model.ExpectOnlyKeys({"dir", "threads", "convolution", "refine_masks", "rerank_grasps"});
  config.model_dir = PathAt(model, "dir", base_dir);
  config.pipeline.threads = model.Integer("threads", 0, 256);
  // optional: older configs follow the model (a refiner where it ships one)
  if (model.Has("refine_masks")) config.pipeline.refine_masks = model.Boolean("refine_masks");
  // optional too: older configs follow the model (its re-ranking where it ships one)
  if (model.Has("rerank_grasps")) config.pipeline.rerank_grasps = model.Boolean("rerank_grasps");
  if (model.Has("convolution")) {  // optional: older configs get auto
    const std::string convolution = model.String("convolution");
    try {
      config.pipeline.convolution = ParseConvolution(convolution);
    } catch (const std::invalid_argument&) {
      model.Fail("convolution", "'" + convolution + "' is not one of auto, opencv, fast");
    }
  }

  const ConfigNode frames = root.Child("frames");
  frames.ExpectOnlyKeys(
      {"source", "max_age_s", "wait_s", "frame_id", "max_stamp_skew_s", "directory", "camera"});
  try {
    config.source = ParseFrameSourceKind(frames.String("source"));
  } catch (const std::invalid_argument&) {
    frames.Fail("source",
                std::string("'") + frames.String("source") + "' is not one of dds, files, inline");
  }
  config.max_frame_age = Milliseconds(frames, "max_age_s", 0.001, 3600.0);
  config.frame_wait = Milliseconds(frames, "wait_s", 0.0, 3600.0);
  // Optional (older configs accept every camera and every stamp).
  if (frames.Has("frame_id")) config.frame_id = frames.String("frame_id");
  if (frames.Has("max_stamp_skew_s")) {
    config.max_stamp_skew = Milliseconds(frames, "max_stamp_skew_s", 0.0, 3600.0);
  }
  if (frames.Has("directory")) config.frames_dir = PathAt(frames, "directory", base_dir);
  config.camera_file = PathAt(frames, "camera", base_dir);
  if (config.source == FrameSourceKind::kFiles && config.frames_dir.empty()) {
    frames.Fail("directory", "is missing (the files source needs it)");
  }

  const ConfigNode checks = root.Child("checks");
  checks.ExpectOnlyKeys({"safety_margin_m",
                         "landing_zone_depth_m",
                         "landing_zone_width_m",
                         "height_tolerance_m",
                         "max_blocked_fraction",
                         "min_depth_fraction",
                         "edge_smear_px",
                         "edge_smear_left_px",
                         "grapple_max_opening_m",
                         "max_centroid_offset_m",
                         "landing_limit_below_top_diameters",
                         "covered_ring_m",
                         "covered_tolerance_m",
                         "max_covered_fraction",
                         "covered_band_diameters",
                         "max_centroid_moment_m3",
                         "trace_tolerance_m",
                         "covered_free_near_grasp_m",
                         "max_log_length_m",
                         "min_piece_fraction",
                         "landing_zone_gap_m",
                         "max_axis_angle_deg",
                         "require_trace",
                         "trace_from_grasp",
                         "blocked_needs_foreground",
                         "footprint_tolerance_m",
                         "footprint_width_m",
                         "landing_limit_below_top_m",
                         "jaw_path_below_top_diameters",
                         "jaw_path_below_top_m",
                         "jaw_path_beyond_tip_m",
                         "covered_load_length_m",
                         "wood_density_kg_m3",
                         "max_load_moment_nm",
                         "covered_top_along_log"});
  detection::PipelineSettings& p = config.pipeline;
  p.safety_margin_m = checks.NumberIn("safety_margin_m", 0.0, 0.5);
  p.landing_zone_depth_m = checks.NumberIn("landing_zone_depth_m", 0.0, 0.5);
  p.landing_zone_width_m = checks.NumberIn("landing_zone_width_m", 0.0, 1.0);
  p.height_tolerance_m = checks.NumberIn("height_tolerance_m", 0.0, 0.5);
  p.max_blocked_fraction = checks.NumberIn("max_blocked_fraction", 0.0, 1.0);
  p.grapple_max_opening_m = checks.Positive("grapple_max_opening_m");
  p.max_centroid_offset_m = checks.NumberIn("max_centroid_offset_m", 0.0, 10.0);
  // Optional keys (older configs keep the defaults of detection::PipelineSettings).
  const auto optional = [&checks](std::string_view key, double& value, double lo, double hi) {
    if (checks.Has(key)) value = checks.NumberIn(key, lo, hi);
  };
  optional("landing_limit_below_top_diameters", p.landing_limit_below_top_diameters, 0.0, 1.0);
  optional("min_depth_fraction", p.min_depth_fraction, 0.0, 1.0);
  optional("edge_smear_px", p.edge_smear_px, 0.0, 50.0);
  optional("edge_smear_left_px", p.edge_smear_left_px, -1.0, 50.0);
  optional("landing_zone_gap_m", p.landing_zone_gap_m, 0.0, 0.5);
  optional("min_piece_fraction", p.min_piece_fraction, 0.0, 1.0);
  optional("covered_ring_m", p.covered_ring_m, 0.0, 0.5);
  optional("covered_tolerance_m", p.covered_tolerance_m, 0.0, 0.5);
  optional("max_covered_fraction", p.max_covered_fraction, 0.0, 1.0);
  optional("covered_band_diameters", p.covered_band_diameters, 0.0, 10.0);
  optional("max_centroid_moment_m3", p.max_centroid_moment_m3, 0.0, 1.0);
  optional("trace_tolerance_m", p.trace_tolerance_m, 0.0, 0.5);
  optional("covered_free_near_grasp_m", p.covered_free_near_grasp_m, 0.0, 1.0);
  optional("max_log_length_m", p.max_log_length_m, 0.0, 20.0);
  optional("max_axis_angle_deg", p.max_axis_angle_deg, 0.0, 90.0);
  optional("footprint_tolerance_m", p.footprint_tolerance_m, 0.0, 0.5);
  optional("footprint_width_m", p.footprint_width_m, 0.0, 1.0);
  optional("landing_limit_below_top_m", p.landing_limit_below_top_m, 0.0, 0.5);
  optional("jaw_path_below_top_diameters", p.jaw_path_below_top_diameters, 0.0, 2.0);
  optional("jaw_path_below_top_m", p.jaw_path_below_top_m, 0.0, 0.5);
  optional("jaw_path_beyond_tip_m", p.jaw_path_beyond_tip_m, 0.0, 0.5);
  optional("covered_load_length_m", p.covered_load_length_m, 0.0, 20.0);
  optional("wood_density_kg_m3", p.wood_density_kg_m3, 100.0, 1500.0);
  optional("max_load_moment_nm", p.max_load_moment_nm, 0.0, 1.0e5);
  if (checks.Has("require_trace")) p.require_trace = checks.Boolean("require_trace");
  if (checks.Has("trace_from_grasp")) p.trace_from_grasp = checks.Boolean("trace_from_grasp");
  if (checks.Has("covered_top_along_log")) {
    p.covered_top_along_log = checks.Boolean("covered_top_along_log");
  }
  if (checks.Has("blocked_needs_foreground")) {
    p.blocked_needs_foreground = checks.Boolean("blocked_needs_foreground");
  }

  const ConfigNode watchdog = root.Child("watchdog");
  watchdog.ExpectOnlyKeys({"stuck_after_s"});
  config.stuck_after = Milliseconds(watchdog, "stuck_after_s", 1.0, 3600.0);
  if (config.stuck_after <= config.frame_wait) {
    watchdog.Fail("stuck_after_s", "must be longer than frames.wait_s (" +
                                       std::to_string(config.frame_wait.count()) +
                                       " ms): a request may wait that long for a frame");
  }

  // Optional, so that a graspd.yaml kept from before it (a changed conffile) still loads.
  if (root.Has("memory")) {
    const ConfigNode memory = root.Child("memory");
    memory.ExpectOnlyKeys({"trim_when_idle_s", "large_buffers_in_heap"});
    config.trim_when_idle = Milliseconds(memory, "trim_when_idle_s", 0.0, 3600.0);
    if (memory.Has("large_buffers_in_heap")) {
      config.large_buffers_in_heap = memory.Boolean("large_buffers_in_heap");
    }
  }
  return config;
}

GraspdConfig LoadGraspdConfig(const std::filesystem::path& file) {
  return ParseGraspdConfig(ConfigNode::LoadFile(file), file.parent_path());
}

}  // namespace cranepick::service
