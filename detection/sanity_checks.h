#pragma once

/// @file
/// The segmentation sanity checks of the paper (§5) on one candidate's instance mask, the
/// landing-zone check it left for future work, and the candidate's 3-D geometry in W:
///
/// 1. The mask must be one connected piece (8-connectivity; pieces smaller than
///    `min_piece_fraction` of the largest are noise); otherwise the log is likely occluded.
/// 2. The opening: the mask's extent along the closing direction through the grasp centre,
///    2·max(edge distance) so that the symmetric grapple clears both edges, plus the safety
///    margin on each side; in metres at the depth of the log's axis (its top plus a radius).
/// 3. The mask centroid and its distance from the grasp centre, limited by `max_centroid_offset_m`
///    and, as distance × diameter² (the moment of the log's weight about the jaws per unit length
///    and density), by `max_centroid_moment_m3`. With `trace_tolerance_m` > 0 the log is traced in
///    the depth image beyond its mask's ends (TraceLog) and the traced log's middle stands for the
///    centroid (here and in p_W_centroid) and check 5's ring goes around the traced log.
/// 4. Both jaws' landing zones, each from `landing_zone_gap_m` (at least `edge_smear_px`) beyond
///    the mask's edge to `landing_zone_depth_m` beyond the open jaw tip along the closing
///    direction (what the jaw sweeps while it closes) and `landing_zone_width_m` wide along the
///    log, hold no valid depth point more than `height_tolerance_m` above the log's top (heights
///    in W; or above a limit `landing_limit_below_top_diameters` diameters lower), apart from
///    `max_blocked_fraction` of noise, and lie inside the image. A zone with valid depth on less
///    than `min_depth_fraction` of its pixels fails as unseen: a hole is never free space. With
///    `jaw_path_below_top_diameters` > 0 the part of each zone the jaw passes through (to
///    `jaw_path_beyond_tip_m` beyond the open tip) must also be free down to that many diameters
///    (and `jaw_path_below_top_m`) below the log's top; with `footprint_tolerance_m` > 0 the
///    grapple's footprint, tip to tip, nothing that much above the top.
/// 5. Nothing lies on the log (`covered_ring_m` > 0): of the valid points in a ring that wide
///    around the mask, at most `max_covered_fraction` lie more than `covered_tolerance_m` above the
///    log's top. A log lying across this one, or over its end, rises above it right at the mask's
///    edge; its weight would lever this one out of the jaws on the lift (the world's `pinned`).
///    The highest log of a pile always passes, so the pile is taken from the top down. With
///    `covered_band_diameters` > 0 only ring points at most that many log diameters from the
///    mask's principal axis count: a log lying on this one crosses its axis (beyond an end or in a
///    gap of the mask), while a higher neighbour beside it only rises beyond its long edges. With
///    `covered_free_near_grasp_m` > 0 the ring points within that of the grasp centre along the
///    axis do not count. A ring with valid depth on less than `min_depth_fraction` of its pixels
///    fails as unseen. With `covered_top_along_log` the ring is compared with the traced log's top
///    where each point lies (the line fitted to the mask's top) instead of the whole mask's top.
///    With `covered_load_length_m` > 0 the moments about the grasp are estimated (the log's own
///    weight at its traced middle; the higher points of the band's strip, its gap included, read
///    as logs crossing this one, LoadMoments), and with `max_load_moment_nm` > 0 a ring above
///    `max_covered_fraction` passes where their sum stays within that: what lies there levers
///    too little to tip the log out of the jaws.
/// 7. The grasp crosses its mask's log (`max_axis_angle_deg` > 0): the closing direction lies at
///    most that far off the normal of the mask's principal axis in the image.
///
/// 3-D: the grasp-centre depth is the median of the valid depth under the mask near the grasp
/// centre (within 0.05 m; the whole mask when fewer than 20 points lie there, or when depth covers
/// less than half of the mask's pixels there), back-projected through the grasp centre pixel and
/// moved to W with X_WC; the yaw is the closing direction cut with the horizontal plane of W
/// through that point; the diameter is the mask's median width across its principal axis near the
/// centre, in metres at the axis depth; the centroid in W is the mean of the mask's back-projected
/// valid points.

#include <cmath>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "detection/types.h"

namespace cranepick::detection {

/// Pieces of a CV_8U mask (non-zero = in) that hold at least `min_piece_fraction` of the
/// largest piece's area; 0 for an empty mask.
int CountPieces(const cv::Mat& mask, double min_piece_fraction);

/// Distances (px) from `centre` to the mask's edges along −dir and +dir.
struct MaskChord {
  double minus_px = 0.0;
  double plus_px = 0.0;
  double Length() const { return minus_px + plus_px; }
};

/// Walks from `centre` along ±`dir` in quarter-pixel steps until the first sample off the mask
/// (pixel centres at integer coordinates) and puts each edge half a step beyond the last sample
/// on it; nullopt when the centre itself is off the mask.
std::optional<MaskChord> ChordThrough(const cv::Mat& mask, cv::Point2d centre, cv::Point2d dir);

/// The mask's centroid in pixels; nullopt for an empty mask.
std::optional<cv::Point2d> MaskCentroid(const cv::Mat& mask);

/// The unit direction of the mask's principal axis (the log axis), from its second moments.
cv::Point2d MaskAxis(const cv::Mat& mask);

/// A landing zone's figures.
struct LandingZone {
  bool inside_image = false;
  int zone_px = 0;     ///< zone pixels inside the image
  int valid_px = 0;    ///< of those, with valid depth
  int blocked_px = 0;  ///< of those, more than the tolerance above the log's top
  /// Enough of the zone has depth to judge it: a hole is unknown, never free.
  bool Seen(double min_depth_fraction) const {
    return zone_px > 0 && valid_px >= min_depth_fraction * zone_px;
  }
  bool Free(double max_blocked_fraction, double min_depth_fraction) const {
    return inside_image && Seen(min_depth_fraction) &&
           blocked_px <= max_blocked_fraction * valid_px;
  }
};

/// The zone centred on `centre` (px), `length_px` along the unit `dir`, `width_px` across it:
/// which of its pixels hold a point higher in W than `limit_height_W_m + tolerance_m` (with a
/// non-empty `foreground`, CV_8U at camera size, only those it marks non-zero count as blocked).
LandingZone CheckLandingZone(const RgbdFrame& frame, cv::Point2d centre, cv::Point2d dir,
                             double length_px, double width_px, double limit_height_W_m,
                             double tolerance_m, const cv::Mat& foreground = cv::Mat());

/// How far stereo depth smears a mask's edge onto a landing zone lying in image direction `outward`
/// (unit) from it, px: edge_smear_px, falling to edge_smear_left_px for a zone straight to the
/// left (−x), by the cosine in between; edge_smear_px everywhere when edge_smear_left_px < 0.
double EdgeSmearPx(const PipelineSettings& settings, cv::Point2d outward);

/// Check 5's figures: the ring `ring_px` wide around the mask.
struct CoveredRing {
  int ring_px = 0;    ///< ring pixels inside the image (and the band)
  int valid_px = 0;   ///< of those, with valid depth
  int higher_px = 0;  ///< of those, higher in W than `limit_height_W_m + tolerance_m`
  /// Over the higher points in the band's strip (its gap included: the lever says how much a
  /// point there weighs), the sum of height above `limit_height_W_m` × signed distance along the
  /// Lever × the area of a pixel, m⁴; 0 without a Lever.
  double excess_lever_m4 = 0.0;
  double Fraction() const { return valid_px > 0 ? double(higher_px) / valid_px : 0.0; }
};

/// A line in the image and a band around it: the points at most `half_width_px` from it, less
/// those within `gap_half_px` along it of `gap_centre`.
struct Band {
  cv::Point2d point;           ///< on the line
  cv::Point2d dir{1.0, 0.0};   ///< unit
  double half_width_px = 0.0;  ///< <= 0: no limit (every point is in the band)
  cv::Point2d gap_centre;
  double gap_half_px = 0.0;  ///< <= 0: no gap
  /// Within half_width_px of the line (everywhere without a limit).
  bool InStrip(cv::Point2d p) const {
    return half_width_px <= 0.0 || std::abs((p - point).cross(dir)) <= half_width_px;
  }
  /// Within gap_half_px of gap_centre along the line.
  bool InGap(cv::Point2d p) const {
    return gap_half_px > 0.0 && std::abs((p - gap_centre).dot(dir)) < gap_half_px;
  }
  bool Contains(cv::Point2d p) const { return InStrip(p) && !InGap(p); }
};

/// Where check 5's load is measured from: the grasp centre, along the log's axis (unit, in the
/// image), with the metres per pixel along it and the area of a pixel, both at the axis depth.
struct Lever {
  cv::Point2d origin;
  cv::Point2d dir{1.0, 0.0};
  double along_m_per_px = 0.0;
  double pixel_area_m2 = 0.0;  ///< 0: no lever
};

/// How the limit of check 5's ring changes along the log: by `m_per_px` per pixel along the unit
/// `dir` from `point` (where it is the limit given); 0: level.
struct Slope {
  cv::Point2d point;
  cv::Point2d dir{1.0, 0.0};
  double m_per_px = 0.0;
  double At(cv::Point2d p) const { return m_per_px * (p - point).dot(dir); }
};

/// Which points of the ring around `mask` (its dilation by `ring_px`, the mask itself left out)
/// that lie in `band` lie higher in W than `limit_height_W_m + tolerance_m` (the limit rising by
/// `slope` along the log); with a `lever`, their excess_lever_m4 over the band's strip.
CoveredRing CheckCoveredRing(const RgbdFrame& frame, const cv::Mat& mask, double ring_px,
                             double limit_height_W_m, double tolerance_m, const Band& band = {},
                             const Lever& lever = {}, const Slope& slope = {});

/// The log traced along its axis in the depth image, beyond the ends of its mask: an instance
/// mask often stops short of the log's end (or at a log lying over it), while the depth image
/// still shows the log's top surface there. Positions are along the mask's principal axis,
/// pixels from its centroid.
struct LogTrace {
  double mask_lo_px = 0.0;  ///< the mask's own extent (near its axis)
  double mask_hi_px = 0.0;
  double lo_px = 0.0;  ///< the traced extent; inside the mask's only where the log ended inside it
  double hi_px = 0.0;
  bool lo_under_higher = false;  ///< the trace stopped at something higher than the log (that end)
  bool hi_under_higher = false;
  cv::Point2d middle_px;            ///< the traced extent's middle, on the axis
  double middle_height_W_m = 0.0;   ///< the log's top there (the line fitted to the mask's top)
  double top_slope_m_per_px = 0.0;  ///< that line's rise per pixel along the axis (lo to hi)
};

/// Fits a line to the heights in W of the mask's valid points near its axis (within a quarter
/// of `width_px` of it, at least a pixel; fitted again without the points more than `tolerance_m`
/// off it), then walks on from each end of the mask along the axis, one pixel at a time, while
/// the median height across that band stays within `tolerance_m` of the line and the log drops
/// off beside it (three quarters of `width_px` off the axis, one side or the other lies more than
/// `tolerance_m` below the line or has no depth). Two samples in a row that fail this (or have no
/// depth) are passed over, a third ends the walk, as does the image's edge; at most
/// `max_extension_px` each way. Nullopt when fewer than 10 such mask points have depth. With
/// `from_px` (the grasp centre) the log is first followed through the mask from there: where a
/// stretch lower than the line by more than `gap_depth_m` (and `tolerance_m`), at least half the
/// width (and 4 pixels) long, lies between, the log ends before the mask does (the traced extent
/// then lies inside the mask's on that side, and is not walked on beyond it).
std::optional<LogTrace> TraceLog(const RgbdFrame& frame, const cv::Mat& mask,
                                 cv::Point2d centroid_px, cv::Point2d axis, double width_px,
                                 double tolerance_m, double max_extension_px,
                                 const std::optional<cv::Point2d>& from_px = std::nullopt,
                                 double gap_depth_m = 0.0);

/// Everything the checks and the 3-D step find for one candidate.
struct GraspAnalysis {
  SanityChecks checks;
  bool passed = false;
  std::string rejection;  ///< the first failed check, empty when passed
  Eigen::Vector3d p_WG = Eigen::Vector3d::Constant(std::nan(""));
  double yaw_W = 0.0;
  double diameter_m = 0.0;
  double opening_m = 0.0;
  Eigen::Vector3d p_W_centroid = Eigen::Vector3d::Constant(std::nan(""));
};

/// The checks and the 3-D geometry of grasp `rect` (camera pixels) with its instance `mask`
/// (CV_8U at camera resolution) in `frame`. With `enforce` false every candidate with a 3-D
/// position passes (the figures are still computed); a mask without valid depth never passes.
GraspAnalysis AnalyseGrasp(const RgbdFrame& frame, const GraspRectangle& rect, const cv::Mat& mask,
                           const PipelineSettings& settings, bool enforce);

/// The same with the frame's `foreground` (CV_8U at camera resolution, non-zero where the
/// model's fg/bg segmentation sees a log; empty: none), which
/// PipelineSettings::blocked_needs_foreground lets check 4 consult.
GraspAnalysis AnalyseGrasp(const RgbdFrame& frame, const cv::Mat& foreground,
                           const GraspRectangle& rect, const cv::Mat& mask,
                           const PipelineSettings& settings, bool enforce);

}  // namespace cranepick::detection
