#pragma once

/// @file
/// The value types of the detection runtime: options, settings, candidates.
/// Conventions as DESIGN.md §3 (frames, units, images, grasp rectangle).

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "camera/grasp_rectangle.h"
#include "camera/intrinsics.h"
#include "camera/rgbd_frame.h"

namespace cranepick::detection {

// The camera frame and the grasp rectangle are the ground floor's (camera/).
using camera::CameraIntrinsics;
using camera::GraspRectangle;
using camera::RgbdFrame;

/// Per-request options.
struct DetectOptions {
  int max_candidates = 5;     ///< candidates that get masks, checks and 3-D (best first)
  cv::Rect roi;               ///< camera pixels; a grasp centre outside it is dropped; empty = all
  bool return_masks = false;  ///< fill Candidate::mask
  bool sanity_checks = true;  ///< false: report the checks' figures but pass every candidate
};

/// Whose convolution runs the graphs' Convolution layers.
enum class Convolution {
  kAuto,    ///< ours where the CPU has AVX-512F, else OpenCV's
  kOpenCV,  ///< always OpenCV's
  kFast,    ///< always ours; a CPU without AVX-512F is an error
};

/// The sanity-check parameters (graspd reads them from its YAML). Lengths in metres in the scene,
/// converted to pixels at the log's depth.
struct PipelineSettings {
  /// Refine the masks at camera resolution where the model ships a refiner (its manifest's
  /// `refiner` section; docs/model.md "Mask refinement"); false: the coarse masks.
  bool refine_masks = true;
  /// Sort the grasps by the manifest's re-ranking where it has one (its `rerank` section;
  /// docs/model.md "Grasp re-ranking"); false: the grasp head's order and scores.
  bool rerank_grasps = true;
  double safety_margin_m = 0.02;       ///< added on each side of the mask's extent (check 2)
  double landing_zone_depth_m = 0.04;  ///< each jaw's landing zone reaches this beyond the opening
  /// ...from this beyond the mask's edge (the jaw sweeps all of it while it closes)
  double landing_zone_gap_m = 0.01;
  /// ...and at least this many pixels beyond it: stereo depth smears a log's edge onto what lies
  /// beside it (StereoSGBM's block; depth-bench measures how far), which is the log, not a
  /// neighbour in the jaw's way.
  double edge_smear_px = 0.0;
  /// ...but only this many where the zone lies to the left of the mask's edge in the image (a zone
  /// facing −x fully; in between by the cosine): grade-bench found the matcher's smear shorter on
  /// that side, where the left-right check leaves holes instead (docs/benchmarks.md, "Tuning the
  /// checks on stereo depth"). Negative: edge_smear_px on every side.
  double edge_smear_left_px = -1.0;
  /// A landing-zone point above the limit blocks the zone only where the frame's foreground (the
  /// model's fg/bg segmentation, refined where the model has a foreground head) sees a log there:
  /// stereo depth carries a log's height onto the floor beside it, which the image shows as floor.
  bool blocked_needs_foreground = false;
  double landing_zone_width_m = 0.08;  ///< the zone's extent along the log axis (plate width)
  double height_tolerance_m = 0.01;    ///< a zone point this much above the log's top blocks it
  /// The zones' limit lies this many log diameters below the log's top: 0 is the top itself
  /// (nothing beside the log may stand higher), 0.5 the log's axis (the jaws then also avoid lower
  /// neighbours they would meet).
  double landing_limit_below_top_diameters = 0.0;
  /// ...and this much further down, m: the jaws' tips must close a share of the radius below the
  /// axis (a multiple of the diameter) and reach half their thickness beyond their tip (a
  /// constant).
  double landing_limit_below_top_m = 0.0;
  /// > 0: each jaw's path, from where its zone starts to jaw_path_beyond_tip_m beyond the open
  /// tip, must also be free down to this many diameters below the log's top (and
  /// jaw_path_below_top_m further): 0.5 is the log's axis, and the metres half the jaw's
  /// thickness, the reach at which it meets a log (the grapple is sent lower than its tips must
  /// close). A lower neighbour within the jaws' path holds the grapple up; one beyond the open
  /// tip does not. 0: off.
  double jaw_path_below_top_diameters = 0.0;
  double jaw_path_below_top_m = 0.0;
  double jaw_path_beyond_tip_m = 0.0;
  double max_blocked_fraction = 0.02;  ///< of a zone's valid pixels that may lie above the top
  /// > 0: check 4 then looks at the grapple's whole footprint, from one open jaw tip to the other
  /// and footprint_width_m along the log: more than max_blocked_fraction of its points more than
  /// this above the log's top fail it, whatever the foreground says (stereo smears a log's own
  /// height, never more, onto the floor beside it): a log lying over this one's end beside the
  /// grasp, or higher beside it, is what the grapple lands on first. 0: off.
  double footprint_tolerance_m = 0.0;
  /// The footprint's extent along the log, m; 0: landing_zone_width_m. Wider than the plates: the
  /// jaws meet a log whose body comes within their reach, and its top is seen beyond that.
  double footprint_width_m = 0.0;
  /// Checks 4 and 5 need depth: a landing zone or ring with valid depth on less than this share
  /// of its pixels fails, as unknown (a hole in stereo depth is never free space).
  double min_depth_fraction = 0.5;
  double grapple_max_opening_m = 0.30;  ///< an opening beyond this fails the candidate
  double max_centroid_offset_m = 0.0;  ///< > 0: a larger grasp-to-centroid distance fails (check 3)
  /// > 0: check 3 also fails a grasp whose centroid distance × log diameter² exceeds this (m³):
  /// the moment of the log's weight about the jaws grows with both, so a thin log may be held
  /// farther from its middle than a thick one.
  double max_centroid_moment_m3 = 0.0;
  double min_piece_fraction = 0.05;  ///< check 1 ignores pieces below this share of the largest
  /// Check 5 (nothing lies on the log): the ring this wide around the mask (m at the log's axis
  /// depth; 0 = off) may hold no more than `max_covered_fraction` of its valid points higher than
  /// the log's top + `covered_tolerance_m`: a higher object against the log likely lies on it.
  double covered_ring_m = 0.0;
  double covered_tolerance_m = 0.02;
  double max_covered_fraction = 0.02;
  /// ...counting only ring points at most this many log diameters from the mask's principal axis
  /// (0 = the whole ring): a log lying on this one crosses its axis, a higher neighbour beside it
  /// does not.
  double covered_band_diameters = 0.0;
  /// ...and not those within this of the grasp centre along the axis (m; 0 = none): a log lying
  /// on this one right beside the jaws gives its weight little lever about them.
  double covered_free_near_grasp_m = 0.0;
  /// Check 5 compares the ring with the log's top along its axis where the log was traced (the
  /// line fitted to the mask's top), not with the whole mask's top: a sloping log's high end
  /// hides what lies on its low part.
  bool covered_top_along_log = false;
  /// Check 5 by moment (covered_load_length_m > 0): the moment about the grasp centre of the
  /// log's own weight (its traced middle, length and diameter, `wood_density_kg_m3`) and of what
  /// lies on it, estimated from the ring's higher points as logs crossing it (each point's height
  /// above the top × its lever along the axis, summed into d² of a log this long resting on it).
  /// With max_load_moment_nm > 0, a ring above max_covered_fraction still passes where the summed
  /// moment stays within it: what lies there levers too little to tip the log out of the jaws.
  double covered_load_length_m = 0.0;
  double wood_density_kg_m3 = 800.0;
  double max_load_moment_nm = 0.0;
  /// > 0: the log is traced in the depth image beyond its mask's ends while its top stays within
  /// this of the line fitted to the mask's top; the traced log's middle then stands for the mask
  /// centroid (check 3 and the centroid in W) and check 5's ring goes around the traced log.
  double trace_tolerance_m = 0.0;
  /// ...and a trace longer than this (m; 0 = no limit) is not used: no log the crane takes is.
  double max_log_length_m = 0.0;
  /// ...and with this, a candidate whose log could not be traced (too few points on its top, or
  /// a trace refused by the guards above) is rejected: the log's middle, over which the
  /// sequencer releases it, is then the mask's centroid, which is far off where the mask spans
  /// more than one log (docs/benchmarks.md, "release_off").
  bool require_trace = false;
  /// ...and the log is followed through its mask from the grasp centre first: a gap showing the
  /// floor (a stretch lower than the log's top) ends it there, as when the mask takes in a far
  /// piece of another log in line with it (TraceLog's from_px).
  bool trace_from_grasp = false;
  /// Check 7: the closing direction may be this far off the normal of the mask's principal axis
  /// in the image (deg; 0 = off): farther, and the grasp was meant for another log.
  double max_axis_angle_deg = 0.0;
  int threads = 0;  ///< OpenCV threads; 0 leaves OpenCV's setting alone
  /// Whose convolution runs the graphs' Convolution layers (fast_convolution.h).
  Convolution convolution = Convolution::kAuto;
};

/// The sanity checks of one candidate (paper §5, supplement).
struct SanityChecks {
  bool single_piece = false;        ///< check 1: the mask is one connected piece (else occluded)
  bool landing_zones_free = false;  ///< both jaws land beside the log, nothing higher than its top
  double opening_px = 0.0;          ///< check 2: mask extent along the closing direction + margins
  double opening_m = 0.0;           ///< the same in metres
  cv::Point2d centroid_px;          ///< check 3: mask centroid, camera pixels
  double centroid_offset_px = 0.0;  ///< its distance from the grasp centre, px
  /// Check 5: share of the valid points in the ring around the mask that lie higher than the
  /// log's top (a log lying on it, or leaning against it).
  double covered_fraction = 0.0;
  /// Check 5 by moment (covered_load_length_m > 0): about the grasp centre, N·m, signed along the
  /// mask's axis: the log's own weight, and the estimate of what lies on it.
  double own_moment_nm = 0.0;
  double load_moment_nm = 0.0;
  /// Check 7: the closing direction's angle off the mask axis's normal, deg in [0, 90].
  double axis_angle_deg = 0.0;
  /// The log's middle: the traced log's (trace_tolerance_m > 0), else the mask centroid, px.
  cv::Point2d log_middle_px;
  double traced_length_px = 0.0;  ///< the traced log's length along the mask axis (0: not traced)
  double traced_length_m = 0.0;   ///< the same in metres at the log's axis depth
  double traced_beyond_mask_m = 0.0;  ///< how far the trace ran past the mask, at its farther end
  /// The trace stopped at one of its ends (or both) where something higher than the log lay on
  /// its line: the log may go on under it, so its real end (and middle) is not known there.
  bool traced_under_higher = false;
};

/// One grasp candidate.
struct Candidate {
  GraspRectangle rect;  ///< camera pixels
  double score = 0.0;
  int angle_bin = 0;  ///< orientation bin in [0, num_bins), theta = bin_deg * (bin + 0.5)
  SanityChecks checks;
  bool passed = false;                             ///< all checks ok
  std::string rejection;                           ///< why not, empty when passed
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();  ///< grasp centre on the log's surface in W, m
  double yaw_W = 0.0;       ///< closing direction's yaw about W z, rad, in [0, pi)
  double diameter_m = 0.0;  ///< log diameter from the mask width across its axis, m
  double opening_m = 0.0;   ///< opening width to command, m (checks.opening_m)
  Eigen::Vector3d p_W_centroid = Eigen::Vector3d::Zero();  ///< mask centroid in W, m
  cv::Mat mask;  ///< CV_8U 0/255 at camera resolution, only with DetectOptions::return_masks
};

/// Wall time of the stages of one Detect call, ms.
struct Timing {
  double preprocess_ms = 0.0;
  double trunk_ms = 0.0;
  double proposals_ms = 0.0;   ///< anchors, RPN decoding, NMS, RoIAlign
  double grasp_head_ms = 0.0;  ///< grasp head, box decoding, per-class NMS, re-ranking
  double instance_ms = 0.0;    ///< CoordConv maps, instance head, mask upsampling, refiner
  double checks_ms = 0.0;      ///< sanity checks and 3-D
  double total_ms = 0.0;
};

struct DetectionResult {
  std::vector<Candidate> candidates;  ///< sorted by score, best first
  double foreground_fraction = 0.0;   ///< of the camera pixels the network calls foreground
  Timing timing;
};

}  // namespace cranepick::detection
