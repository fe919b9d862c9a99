#include "detection/sanity_checks.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "camera/pinhole.h"
#include "common/angles.h"

namespace cranepick::detection {

using camera::BackProject;
using camera::ImageDirectionYawInW;
using camera::MetresPerPixel;
using camera::RayOnHorizontalPlane;

namespace {

constexpr double kChordStepPx = 0.25;
/// Following a log through its mask (trace_from_grasp), a gap ends it where the surface lies
/// this many diameters below its top: the floor or a log beneath showing between two objects.
constexpr double kTraceGapDiameters = 0.75;
/// ...along the principal axis of the mask's points within this of the grasp centre (m): what
/// else the mask took in farther off cannot tilt it.
constexpr double kTraceAxisRadiusM = 0.15;
/// Chords across the log axis for the diameter: at these many offsets each side of the centre,
/// kDiameterChordSpacingPx apart along the axis, and the median of those that hit the mask.
constexpr int kDiameterChordsPerSide = 4;
constexpr double kDiameterChordSpacingPx = 2.0;
/// The log's top: this quantile of the mask's heights in W (robust to stray pixels).
constexpr double kTopHeightQuantile = 0.9;
/// Its top depth (for the axis depth): this quantile of the mask's depths.
constexpr double kTopDepthQuantile = 0.1;
/// The grasp's depth and the log's top there come from the mask within this of the grasp centre
/// (m, about the jaw plates' reach along the log), when at least kMinLocalPoints lie there.
constexpr double kLocalRadiusM = 0.05;
constexpr int kMinLocalPoints = 20;
/// ...and when depth covers at least this share of the mask's pixels there.
constexpr double kMinLocalDepthFraction = 0.5;
/// The trace of a log beyond its mask goes at most this far each way (m at the axis depth; longer
/// than any log the crane takes).
constexpr double kMaxTraceM = 1.0;
/// A trace fits its line to at least this many points of the mask's top.
constexpr std::size_t kMinTraceSamples = 10;
/// Walking on beyond the mask, the trace stops at this many samples in a row off the log.
constexpr int kMaxTraceMisses = 3;

bool OnMask(const cv::Mat& mask, cv::Point2d p) {
  const auto col = static_cast<int>(std::lround(p.x));
  const auto row = static_cast<int>(std::lround(p.y));
  return col >= 0 && row >= 0 && col < mask.cols && row < mask.rows &&
         mask.at<unsigned char>(row, col) != 0;
}

bool ValidDepth(float z) { return std::isfinite(z) && z > 0.0f; }

double Quantile(std::vector<double> values, double q) {
  const auto k =
      static_cast<std::size_t>(std::clamp(std::lround(q * static_cast<double>(values.size() - 1)),
                                          0L, static_cast<long>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

double Median(std::vector<double> values) {
  const std::size_t n = values.size();
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(n / 2),
                   values.end());
  const double upper = values[n / 2];
  if (n % 2 == 1) return upper;
  const double lower =
      *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(n / 2));
  return 0.5 * (lower + upper);
}

/// The principal axis (unit, image frame) of the shape with these moments.
cv::Point2d AxisOf(const cv::Moments& m) {
  const double angle = 0.5 * std::atan2(2.0 * m.mu11, m.mu20 - m.mu02);
  return {std::cos(angle), std::sin(angle)};
}

/// The centroid and principal axis of the mask's points within `radius_px` of `p` (on the
/// circle's bounding box only); nullopt when fewer than 10 points lie there.
std::optional<std::pair<cv::Point2d, cv::Point2d>> AxisNear(const cv::Mat& mask, cv::Point2d p,
                                                            double radius_px) {
  const int r = static_cast<int>(std::lround(radius_px));
  const cv::Point c(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  const cv::Rect box =
      cv::Rect(c.x - r, c.y - r, 2 * r + 1, 2 * r + 1) & cv::Rect(0, 0, mask.cols, mask.rows);
  if (box.empty()) return std::nullopt;
  cv::Mat near = cv::Mat::zeros(box.size(), CV_8U);
  cv::circle(near, c - box.tl(), r, 255, cv::FILLED);
  near &= mask(box);
  const cv::Moments m = cv::moments(near, true);
  if (m.m00 < 10.0) return std::nullopt;
  return std::make_pair(cv::Point2d(box.x + m.m10 / m.m00, box.y + m.m01 / m.m00), AxisOf(m));
}

std::string Metres(double m) {
  std::ostringstream os;
  os.precision(3);
  os << m << " m";
  return os.str();
}

/// The height in W (m) of the point a pixel sees at a depth: BackProject and X_WC folded into one
/// linear function of depth per pixel, for the checks' loops over every point of a mask.
class HeightInW {
 public:
  explicit HeightInW(const RgbdFrame& frame)
      : k_(frame.intrinsics),
        r_(frame.X_WC.linear().row(2)),
        z_WCo_(frame.X_WC.translation().z()) {}
  double operator()(int col, int row, double depth_m) const {
    return depth_m * (r_.x() * (col - k_.cx) / k_.fx + r_.y() * (row - k_.cy) / k_.fy + r_.z()) +
           z_WCo_;
  }

 private:
  CameraIntrinsics k_;
  Eigen::RowVector3d r_;  ///< the last row of R_WC
  double z_WCo_;
};

/// The height in W (m) of the point the frame's depth image shows at a pixel; nullopt off the
/// image or without valid depth there.
class HeightAtPixel {
 public:
  explicit HeightAtPixel(const RgbdFrame& frame) : frame_(frame), height_W_(frame) {}
  std::optional<double> operator()(int col, int row) const {
    if (col < 0 || row < 0 || col >= frame_.depth.cols || row >= frame_.depth.rows) {
      return std::nullopt;
    }
    const float z = frame_.depth.at<float>(row, col);
    if (!ValidDepth(z)) return std::nullopt;
    return height_W_(col, row, z);
  }
  /// ...at the pixel nearest `p` (px).
  std::optional<double> Nearest(cv::Point2d p) const {
    return (*this)(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  }
  /// `p` (px) lies beyond the outermost pixel centres of the image.
  bool OffImage(cv::Point2d p) const {
    return p.x < 0.0 || p.y < 0.0 || p.x > frame_.depth.cols - 1.0 || p.y > frame_.depth.rows - 1.0;
  }

 private:
  const RgbdFrame& frame_;
  HeightInW height_W_;
};

/// What every step of a trace looks with, in the image frame of the log's axis: a position s is
/// pixels along the unit axis `a` from `origin_px`, an offset across it pixels along its unit
/// normal `n`.
struct TraceAxis {
  /// `axis` need not be unit; `width_px` is the log's width across it.
  TraceAxis(const RgbdFrame& frame, cv::Point2d origin, cv::Point2d axis, double width_px,
            double tolerance)
      : height_at(frame),
        origin_px(origin),
        a(axis * (1.0 / std::hypot(axis.x, axis.y))),
        n(-a.y, a.x),
        band_px(std::max(1.0, 0.25 * width_px)),
        side_px(0.75 * width_px),
        tolerance_m(tolerance) {}
  cv::Point2d OnAxis(double s_px) const { return origin_px + a * s_px; }

  HeightAtPixel height_at;
  cv::Point2d origin_px;
  cv::Point2d a;
  cv::Point2d n;
  double band_px;  ///< half width of the band around the axis whose heights count
  /// How far off the axis SideLower looks: a quarter diameter beyond the silhouette's edge.
  double side_px;
  double tolerance_m;  ///< how far a height may lie off the top's line and be the log's
};

/// The mask's top along its axis: its valid points in the band around the axis as (s px, height
/// in W m), and the extent along the axis (px) of all its points in the band.
struct MaskTop {
  std::vector<cv::Point2d> samples;
  double lo_px = 0.0;
  double hi_px = 0.0;
};

/// Collects the mask's top over its bounding box.
MaskTop MaskTopAlongAxis(const cv::Mat& mask, const TraceAxis& ax) {
  MaskTop top;
  const cv::Rect on = cv::boundingRect(mask);
  bool any = false;
  for (int row = on.y; row < on.y + on.height; ++row) {
    const auto* m = mask.ptr<unsigned char>(row);
    for (int col = on.x; col < on.x + on.width; ++col) {
      if (m[col] == 0) continue;
      const cv::Point2d d = cv::Point2d(col, row) - ax.origin_px;
      if (std::abs(d.dot(ax.n)) > ax.band_px) continue;
      const double s_px = d.dot(ax.a);
      top.lo_px = any ? std::min(top.lo_px, s_px) : s_px;
      top.hi_px = any ? std::max(top.hi_px, s_px) : s_px;
      any = true;
      if (const auto h = ax.height_at(col, row)) top.samples.emplace_back(s_px, *h);
    }
  }
  return top;
}

/// The line h = alpha + beta·s through the log's top: height in W (m) against position along the
/// axis (px).
struct TopLine {
  double alpha = 0.0;
  double beta = 0.0;
  double At(double s_px) const { return alpha + beta * s_px; }
};

/// Least squares through the (s, h) samples, twice: the second time without the points farther
/// than `tolerance_m` off the first line. A pass with fewer than 2 points keeps the line before.
TopLine FitTopLine(const std::vector<cv::Point2d>& samples, double tolerance_m) {
  TopLine line;
  for (int pass = 0; pass < 2; ++pass) {
    double n_used = 0.0, ss = 0.0, sh = 0.0, sss = 0.0, ssh = 0.0;
    for (const cv::Point2d& p : samples) {
      if (pass == 1 && std::abs(p.y - line.At(p.x)) > tolerance_m) continue;
      n_used += 1.0;
      ss += p.x;
      sh += p.y;
      sss += p.x * p.x;
      ssh += p.x * p.y;
    }
    if (n_used < 2.0) break;
    const double det = n_used * sss - ss * ss;
    line.beta = std::abs(det) > 1e-9 ? (n_used * ssh - ss * sh) / det : 0.0;
    line.alpha = (sh - line.beta * ss) / n_used;
  }
  return line;
}

/// The median height in W of the band across the axis at `s_px`, less the line's there (m);
/// nullopt where none of the band's pixels has depth.
std::optional<double> BandOffset(const TraceAxis& ax, const TopLine& line, double s_px) {
  const cv::Point2d on_axis = ax.OnAxis(s_px);
  std::vector<double> heights;
  const int half = static_cast<int>(std::floor(ax.band_px));
  for (int t = -half; t <= half; ++t) {
    if (const auto h = ax.height_at.Nearest(on_axis + ax.n * static_cast<double>(t))) {
      heights.push_back(*h);
    }
  }
  if (heights.empty()) return std::nullopt;
  return Median(heights) - line.At(s_px);
}

/// Follows the log through its mask from `s0_px` towards the mask's end `end_px` (sign: the
/// direction along the axis), one pixel at a time: a stretch of `gap_px` samples lower than the
/// line by more than `gap_depth_m` (and the tolerance) ends the log there (the mask took in
/// something else beyond a gap, the floor showing through it); a higher stretch (a log lying
/// across this one) does not. The last sample on the line before the gap (px along the axis;
/// `s0_px` where none was); nullopt where the log reaches the mask's end.
std::optional<double> GapInsideMask(const TraceAxis& ax, const TopLine& line, double s0_px,
                                    double sign, double end_px, int gap_px, double gap_depth_m) {
  double last = s0_px;
  int lower = 0;
  const int steps = static_cast<int>(std::floor(std::abs(end_px - s0_px)));
  for (int k = 1; k <= steps; ++k) {
    const double s_px = s0_px + sign * k;
    const auto off = BandOffset(ax, line, s_px);
    if (!off) continue;  // no depth: neither on the log nor off it
    if (*off < -std::max(ax.tolerance_m, gap_depth_m)) {
      if (++lower >= gap_px) return last;
      continue;
    }
    lower = 0;
    if (*off <= ax.tolerance_m) last = s_px;
  }
  return std::nullopt;
}

/// A log seen from above drops off beside its silhouette: just beyond its edge at least one side
/// lies lower than its top (or has no depth, as log edges often do). Whether the side `sign_n`
/// of the axis point `on_axis` (px) does, against the line's height `line_m` there.
bool SideLower(const TraceAxis& ax, cv::Point2d on_axis, double line_m, double sign_n) {
  const auto h = ax.height_at.Nearest(on_axis + ax.n * (sign_n * ax.side_px));
  return !h || *h < line_m - ax.tolerance_m;
}

/// Where a walk beyond the mask stopped: the last sample on the log (px along the axis), and
/// whether the samples after it lay higher than the line.
struct WalkEnd {
  double s_px = 0.0;
  bool under_higher = false;
};

/// Walks on from the mask's end `edge_px` along `sign`, one pixel at a time up to
/// `max_extension_px`, while the band's median height stays on the line and a side drops off
/// (where neither side does, the trace has run onto something as high as the log across its
/// path: a log crossing it); stops at kMaxTraceMisses samples in a row off the log or without
/// depth, and at the image's edge.
WalkEnd WalkBeyondMask(const TraceAxis& ax, const TopLine& line, double edge_px, double sign,
                       double max_extension_px) {
  WalkEnd end{edge_px, false};
  int misses = 0;
  for (int k = 1; k <= static_cast<int>(max_extension_px) && misses < kMaxTraceMisses; ++k) {
    const double s_px = edge_px + sign * k;
    const cv::Point2d on_axis = ax.OnAxis(s_px);
    if (ax.height_at.OffImage(on_axis)) break;
    const auto band_offset = BandOffset(ax, line, s_px);
    if (!band_offset) {
      ++misses;
      continue;
    }
    const double line_m = line.At(s_px);
    const double off = *band_offset;
    if (std::abs(off) <= ax.tolerance_m &&
        (SideLower(ax, on_axis, line_m, -1.0) || SideLower(ax, on_axis, line_m, 1.0))) {
      end.s_px = s_px;
      misses = 0;
      end.under_higher = false;
    } else {
      ++misses;
      end.under_higher = off > 0.0;
    }
  }
  return end;
}

/// The mask's points with valid depth (over its bounding box): depths z_C (m), heights z_W (m),
/// pixels, and the sum of their positions in C (m).
struct MaskPoints {
  std::vector<double> depths;
  std::vector<double> heights;
  std::vector<cv::Point> pixels;
  Eigen::Vector3d sum_C = Eigen::Vector3d::Zero();
};

/// Collects the points of `mask` within its bounding box `on` (`on_mask` is the mask there).
MaskPoints CollectMaskPoints(const RgbdFrame& frame, const cv::Mat& mask, const cv::Rect& on,
                             const cv::Mat& on_mask) {
  MaskPoints points;
  const auto capacity = static_cast<std::size_t>(cv::countNonZero(on_mask));
  points.depths.reserve(capacity);
  points.heights.reserve(capacity);
  points.pixels.reserve(capacity);
  const HeightInW height_W(frame);
  const CameraIntrinsics& camera = frame.intrinsics;
  for (int row = on.y; row < on.y + on.height; ++row) {
    const auto* m = mask.ptr<unsigned char>(row);
    const auto* z = frame.depth.ptr<float>(row);
    const double y_per_depth = (row - camera.cy) / camera.fy;
    for (int col = on.x; col < on.x + on.width; ++col) {
      if (m[col] == 0 || !ValidDepth(z[col])) continue;
      points.depths.push_back(z[col]);
      points.heights.push_back(height_W(col, row, z[col]));
      points.pixels.emplace_back(col, row);
      points.sum_C +=
          Eigen::Vector3d((col - camera.cx) / camera.fx * z[col], y_per_depth * z[col], z[col]);
    }
  }
  return points;
}

/// How many pixels of `mask` within its bounding box `on` lie within `radius_px` of `centre`.
int CountMaskPixelsWithin(const cv::Mat& mask, const cv::Rect& on, cv::Point2d centre,
                          double radius_px) {
  int count = 0;
  for (int row = on.y; row < on.y + on.height; ++row) {
    const auto* m = mask.ptr<unsigned char>(row);
    for (int col = on.x; col < on.x + on.width; ++col) {
      if (m[col] != 0 && std::hypot(col - centre.x, row - centre.y) <= radius_px) ++count;
    }
  }
  return count;
}

/// The log near the grasp, from the mask's points within kLocalRadiusM of the grasp centre (a log
/// lying askew on another rises along its length; the whole mask's median would put G above or
/// below the log where the jaws close): z_C of the grasp centre, z_C and z_W of the log's top
/// there, and z_W of the whole mask's top (m).
struct GraspDepth {
  double depth_G_m = 0.0;
  double top_depth_m = 0.0;
  double top_height_W_m = 0.0;
  double whole_top_height_W_m = 0.0;
};

/// The local points decide, unless there are too few, or holes have thinned them to the log's
/// flanks (they lie lower than its top and would lower every limit measured from it): then the
/// whole mask's do.
GraspDepth DepthNearGrasp(const RgbdFrame& frame, const cv::Mat& mask, const cv::Rect& on,
                          const MaskPoints& points, cv::Point2d centre) {
  const double whole_median = Median(points.depths);
  const double local_px =
      kLocalRadiusM / MetresPerPixel(frame.intrinsics, {1.0, 0.0}, whole_median);
  std::vector<double> local_depths;
  std::vector<double> local_heights;
  for (std::size_t i = 0; i < points.depths.size(); ++i) {
    if (std::hypot(points.pixels[i].x - centre.x, points.pixels[i].y - centre.y) <= local_px) {
      local_depths.push_back(points.depths[i]);
      local_heights.push_back(points.heights[i]);
    }
  }
  const int local_mask_px = CountMaskPixelsWithin(mask, on, centre, local_px);
  if (static_cast<int>(local_depths.size()) < kMinLocalPoints ||
      static_cast<double>(local_depths.size()) < kMinLocalDepthFraction * local_mask_px) {
    local_depths = points.depths;
    local_heights = points.heights;
  }
  return GraspDepth{Median(local_depths), Quantile(local_depths, kTopDepthQuantile),
                    Quantile(local_heights, kTopHeightQuantile),
                    Quantile(points.heights, kTopHeightQuantile)};
}

/// The log's cross-section in the image: the mask's principal axis and its normal (unit, image
/// frame), the mask's width across the axis near the grasp (px), and what follows in metres.
struct LogGeometry {
  cv::Point2d axis;
  cv::Point2d across;
  bool has_width = false;       ///< some chord across the axis near the grasp hit the mask
  double width_px = 0.0;        ///< the median of those chords; 0 without any
  double diameter_m = 0.0;      ///< 0 where the width is too wide for a log at that depth
  double axis_depth_m = 0.0;    ///< z_C of the log's axis: its top plus a radius
  double along_m_per_px = 0.0;  ///< along the axis at the axis depth
};

/// The diameter across the log axis: the silhouette's edges lie at the axis depth, a radius below
/// the top at `top_depth_m`: d = c·(z_top + d/2) with c the width in metres per metre of depth.
LogGeometry MeasureLog(const RgbdFrame& frame, const cv::Mat& mask, const cv::Mat& on_mask,
                       cv::Point2d centre, double top_depth_m) {
  LogGeometry geometry;
  geometry.axis = MaskAxis(on_mask);  // central moments: the same for the box
  geometry.across = cv::Point2d(-geometry.axis.y, geometry.axis.x);
  std::vector<double> widths;
  for (int k = -kDiameterChordsPerSide; k <= kDiameterChordsPerSide; ++k) {
    if (const auto chord = ChordThrough(
            mask, centre + geometry.axis * (k * kDiameterChordSpacingPx), geometry.across)) {
      widths.push_back(chord->Length());
    }
  }
  geometry.has_width = !widths.empty();
  geometry.width_px = widths.empty() ? 0.0 : Median(widths);
  const double c_across =
      geometry.width_px * MetresPerPixel(frame.intrinsics, geometry.across, 1.0);
  geometry.diameter_m = c_across < 1.0 ? c_across * top_depth_m / (1.0 - c_across / 2.0) : 0.0;
  geometry.axis_depth_m = top_depth_m + geometry.diameter_m / 2.0;
  geometry.along_m_per_px = MetresPerPixel(frame.intrinsics, geometry.axis, geometry.axis_depth_m);
  return geometry;
}

/// A trace of the log beyond its mask: where it ran from and along (px, unit image direction),
/// what it found, and its length (m at the axis depth; 0 without a trace).
struct TraceRun {
  cv::Point2d origin_px;
  cv::Point2d axis;
  std::optional<LogTrace> trace;
  double length_m = 0.0;
};

/// Traces the log from the mask centroid along the mask's axis, or with trace_from_grasp from the
/// grasp centre on, along the axis of the mask near it.
TraceRun RunTrace(const RgbdFrame& frame, const cv::Mat& mask, const PipelineSettings& settings,
                  cv::Point2d centre, cv::Point2d centroid_px, const LogGeometry& geometry) {
  const double max_extension_px = kMaxTraceM / geometry.along_m_per_px;
  TraceRun run{centroid_px, geometry.axis, std::nullopt, 0.0};
  if (settings.trace_from_grasp) {
    if (const auto near = AxisNear(mask, centre, kTraceAxisRadiusM / geometry.along_m_per_px)) {
      std::tie(run.origin_px, run.axis) = *near;
    }
  }
  run.trace =
      TraceLog(frame, mask, run.origin_px, run.axis, geometry.width_px, settings.trace_tolerance_m,
               max_extension_px,
               settings.trace_from_grasp ? std::optional<cv::Point2d>(centre) : std::nullopt,
               kTraceGapDiameters * geometry.diameter_m);
  run.length_m = run.trace ? (run.trace->hi_px - run.trace->lo_px) * geometry.along_m_per_px : 0.0;
  return run;
}

/// Why the trace is not used; empty where it is. A trace whose line puts the log's middle more
/// than a diameter above or below anything the mask saw (`heights`, z_W m) has followed something
/// else (an extrapolated slope across a pile); nor is one longer than any log the crane takes (it
/// ran on along the floor or another log).
std::string TraceRefusal(const TraceRun& run, const std::vector<double>& heights, double diameter_m,
                         const PipelineSettings& settings) {
  const auto [lowest, highest] = std::minmax_element(heights.begin(), heights.end());
  if (!run.trace) return "too few points on the mask's top";
  if (run.trace->middle_height_W_m > *highest + diameter_m ||
      run.trace->middle_height_W_m < *lowest - diameter_m) {
    return "the traced line's middle lies more than a diameter off the mask's heights";
  }
  if (settings.max_log_length_m > 0.0 && run.length_m > settings.max_log_length_m) {
    return "traced " + Metres(run.length_m) + ", longer than any log (" +
           Metres(settings.max_log_length_m) + ")";
  }
  return {};
}

/// The used trace's figures in `a`: its length (px, m), how far it ran past the mask (m), whether
/// it stopped under something higher, and the centroid in W moved to the traced log's middle.
void RecordTrace(const RgbdFrame& frame, const TraceRun& run, const LogGeometry& geometry,
                 GraspAnalysis& a) {
  const LogTrace& trace = *run.trace;
  a.checks.traced_length_px = trace.hi_px - trace.lo_px;
  a.checks.traced_under_higher = trace.lo_under_higher || trace.hi_under_higher;
  a.checks.traced_length_m = run.length_m;
  a.checks.traced_beyond_mask_m =
      std::max({0.0, trace.mask_lo_px - trace.lo_px, trace.hi_px - trace.mask_hi_px}) *
      geometry.along_m_per_px;
  if (const auto p = RayOnHorizontalPlane(frame.intrinsics, frame.X_WC, trace.middle_px,
                                          trace.middle_height_W_m)) {
    a.p_W_centroid = *p;
  }
}

/// The mask with the traced log beyond its ends drawn in, as wide as the log (px).
cv::Mat TracedMask(const cv::Mat& mask, const TraceRun& run, double width_px) {
  cv::Mat traced_mask = mask.clone();
  const int thickness = std::max(1, static_cast<int>(std::lround(width_px)));
  const cv::Point2d c = run.origin_px;
  const cv::Point2d t = run.axis;
  const LogTrace& trace = *run.trace;
  cv::line(traced_mask, c + t * trace.mask_hi_px, c + t * trace.hi_px, 255, thickness);
  cv::line(traced_mask, c + t * trace.mask_lo_px, c + t * trace.lo_px, 255, thickness);
  return traced_mask;
}

/// The log as checks 3 and 5 see it: its mask (with the traced log drawn in), its middle (px).
struct TracedLog {
  cv::Mat mask;
  cv::Point2d middle_px;
  std::string untraced;  ///< why the trace is not used; empty where it is
  /// Where it is used: the log's top along its axis (the line fitted to the mask's top), its
  /// height at the traced middle and its slope from there.
  struct Top {
    double middle_height_W_m = 0.0;
    Slope slope;
  };
  std::optional<Top> top;
};

/// The log beyond its mask's ends (trace_tolerance_m > 0): its middle stands for the centroid
/// (check 3, the release offset) and check 5's ring goes around the traced log. Without a used
/// trace, the mask and its centroid stand as they are.
TracedLog TraceBeyondMask(const RgbdFrame& frame, const cv::Mat& mask,
                          const PipelineSettings& settings, cv::Point2d centre,
                          const LogGeometry& geometry, const std::vector<double>& heights,
                          GraspAnalysis& a) {
  TracedLog traced{mask, a.checks.centroid_px, "no width across the mask's axis", std::nullopt};
  if (settings.trace_tolerance_m > 0.0 && geometry.has_width) {
    const TraceRun run = RunTrace(frame, mask, settings, centre, a.checks.centroid_px, geometry);
    traced.untraced = TraceRefusal(run, heights, geometry.diameter_m, settings);
    if (traced.untraced.empty()) {
      traced.middle_px = run.trace->middle_px;
      // run.axis is unit (MaskAxis, AxisNear), as the trace's positions along it.
      traced.top =
          TracedLog::Top{run.trace->middle_height_W_m,
                         Slope{run.trace->middle_px, run.axis, run.trace->top_slope_m_per_px}};
      RecordTrace(frame, run, geometry, a);
      traced.mask = TracedMask(mask, run, geometry.width_px);
    }
  }
  return traced;
}

/// Check 2's opening along the closing direction, px and m at the log's axis depth.
struct Opening {
  double px = 0.0;
  double m = 0.0;
};

/// The opening that clears both edges of the chord through the grasp centre (the grapple is
/// symmetric), plus the safety margin each side; `m_per_px` along the closing direction.
Opening OpeningOverChord(const MaskChord& chord, double m_per_px,
                         const PipelineSettings& settings) {
  const double half_px = std::max(chord.minus_px, chord.plus_px);
  const double margin_px = settings.safety_margin_m / m_per_px;
  return {2.0 * half_px + 2.0 * margin_px,
          2.0 * half_px * m_per_px + 2.0 * settings.safety_margin_m};
}

/// Without a chord through the centre: the rectangle's own width `rect_w_px` stands for the
/// extent.
Opening OpeningOverRect(double rect_w_px, double m_per_px, const PipelineSettings& settings) {
  const double margin_px = settings.safety_margin_m / m_per_px;
  return {rect_w_px + 2.0 * margin_px, rect_w_px * m_per_px + 2.0 * settings.safety_margin_m};
}

/// Why a landing zone that is not free fails, for the jaw on `side` (−1 behind the grasp centre
/// along the closing direction, +1 ahead of it).
std::string LandingZoneFailure(double side, const LandingZone& zone,
                               const PipelineSettings& settings) {
  std::ostringstream os;
  os << "landing zone " << (side < 0 ? "behind" : "ahead of") << " the grasp centre ";
  if (!zone.inside_image) {
    os << "leaves the image";
  } else if (!zone.Seen(settings.min_depth_fraction)) {
    os << "unseen (depth on " << zone.valid_px << " of " << zone.zone_px
       << " pixels; a hole is not free space)";
  } else {
    os << "blocked (" << zone.blocked_px << " of " << zone.valid_px << " points too high)";
  }
  return os.str();
}

/// The grasp as checks 4 and 5 see it: its centre (px), the unit closing direction `u` (image
/// frame), the chord through the centre along it, and metres per pixel along it at the log's
/// axis depth.
struct Closing {
  cv::Point2d centre;
  cv::Point2d u;
  MaskChord chord;
  double m_per_px = 0.0;
};

/// Check 4: each jaw's landing zone: all the jaw sweeps on that side while it closes, from
/// landing_zone_gap_m (at least edge_smear_px) beyond the mask's edge to landing_zone_depth_m
/// beyond the open tip (on the side nearer the grasp centre the jaw opens wider than the log's
/// edge by more than the margin, and a neighbour there is in its way as much as one beyond the
/// tip); no point higher than `limit_height_W_m` (m) + the tolerance. With footprint_tolerance_m,
/// then the grapple's footprint, from one open tip to the other and footprint_width_m along the
/// log: no point more than that above the log's top `top_height_W_m` (m), whatever the
/// foreground says. Why the first that is not free fails; empty when all are.
std::string CheckLandingZones(const RgbdFrame& frame, const cv::Mat& foreground,
                              const PipelineSettings& settings, const Closing& g, double opening_px,
                              double axis_depth_m, double limit_height_W_m,
                              double path_limit_height_W_m, double top_height_W_m) {
  const double outer_px = opening_px / 2.0 + settings.landing_zone_depth_m / g.m_per_px;
  const double along_m_per_px = MetresPerPixel(frame.intrinsics, {-g.u.y, g.u.x}, axis_depth_m);
  const double zone_width_px = settings.landing_zone_width_m / along_m_per_px;
  for (const double side : {-1.0, 1.0}) {
    const double gap_px =
        std::max(settings.landing_zone_gap_m / g.m_per_px, EdgeSmearPx(settings, side * g.u));
    const double inner_px =
        std::min((side < 0 ? g.chord.minus_px : g.chord.plus_px) + gap_px, outer_px);
    const double zone_len_px = outer_px - inner_px;
    const cv::Point2d zone_centre = g.centre + g.u * (side * (inner_px + outer_px) / 2.0);
    const LandingZone zone = CheckLandingZone(
        frame, zone_centre, g.u, zone_len_px, zone_width_px, limit_height_W_m,
        settings.height_tolerance_m, settings.blocked_needs_foreground ? foreground : cv::Mat());
    if (!zone.Free(settings.max_blocked_fraction, settings.min_depth_fraction)) {
      return LandingZoneFailure(side, zone, settings);
    }
    if (settings.jaw_path_below_top_diameters <= 0.0) continue;
    const double path_outer_px =
        std::max(inner_px, opening_px / 2.0 + settings.jaw_path_beyond_tip_m / g.m_per_px);
    const LandingZone path =
        CheckLandingZone(frame, g.centre + g.u * (side * (inner_px + path_outer_px) / 2.0), g.u,
                         path_outer_px - inner_px, zone_width_px, path_limit_height_W_m, 0.0,
                         settings.blocked_needs_foreground ? foreground : cv::Mat());
    if (path.blocked_px > settings.max_blocked_fraction * path.valid_px) {
      return "the jaw " + std::string(side < 0 ? "behind" : "ahead of") +
             " the grasp centre meets something lower beside the log before its tips reach the "
             "axis (" +
             std::to_string(path.blocked_px) + " of " + std::to_string(path.valid_px) +
             " points of its path too high)";
    }
  }
  if (settings.footprint_tolerance_m <= 0.0) return {};
  const double width_m =
      settings.footprint_width_m > 0.0 ? settings.footprint_width_m : settings.landing_zone_width_m;
  const LandingZone footprint =
      CheckLandingZone(frame, g.centre, g.u, 2.0 * outer_px, width_m / along_m_per_px,
                       top_height_W_m, settings.footprint_tolerance_m);
  if (footprint.blocked_px <= settings.max_blocked_fraction * footprint.valid_px) return {};
  return "something higher than the log where the grapple comes down (" +
         std::to_string(footprint.blocked_px) + " of " + std::to_string(footprint.valid_px) +
         " points above its top): the grapple lands on that first";
}

/// Check 5's band: with covered_band_diameters, the ring points near the mask's axis through its
/// centroid `centroid_px`; with covered_free_near_grasp_m, less those near the grasp centre along
/// the axis (m at the axis depth).
Band CoveredBand(const PipelineSettings& settings, cv::Point2d centroid_px, cv::Point2d centre,
                 const LogGeometry& geometry) {
  Band band;
  if (settings.covered_band_diameters > 0.0) {
    band.point = centroid_px;
    band.dir = geometry.axis;
    band.half_width_px = settings.covered_band_diameters * geometry.width_px;
  }
  if (settings.covered_free_near_grasp_m > 0.0) {
    band.dir = geometry.axis;
    band.gap_centre = centre;
    band.gap_half_px = settings.covered_free_near_grasp_m / geometry.along_m_per_px;
  }
  return band;
}

/// Check 5's outcome: the share of the ring's valid points above the log's top, the moments about
/// the grasp (covered_load_length_m > 0), and why the check fails (empty when it passes).
struct CoveredCheck {
  double fraction = 0.0;
  double own_moment_nm = 0.0;
  double load_moment_nm = 0.0;
  std::string failure;
};

/// The log whose weight check 5's moment takes about the grasp: where it lies (its middle, px),
/// how long and thick it is (m; length 0 where it was not traced).
struct LogWeight {
  cv::Point2d middle_px;
  double length_m = 0.0;
  double diameter_m = 0.0;
};

/// The weight of a log `length_m` long and `diameter_m` thick of `density_kg_m3`, N.
double LogWeightN(double density_kg_m3, double length_m, double diameter_m) {
  constexpr double kGravity = 9.81;
  return density_kg_m3 * kGravity * (std::numbers::pi / 4.0) * diameter_m * diameter_m * length_m;
}

/// The moments of check 5 (N·m about the grasp, signed along `lever.dir`): the log's own weight
/// at its middle, and the ring's higher points read as logs crossing this one. A log of diameter
/// D across the ring rises above the top by D/2 + its half-section, D·(1 + π/4)/2 on average,
/// over D of the ring's width on each side: its points sum to ring·D²·(1 + π/4) of height ×
/// area, so the sum over lever gives D² × lever.
void LoadMoments(const PipelineSettings& settings, const CoveredRing& ring, const Lever& lever,
                 const LogWeight& log, CoveredCheck& result) {
  const double own_lever_m = (log.middle_px - lever.origin).dot(lever.dir) * lever.along_m_per_px;
  result.own_moment_nm =
      LogWeightN(settings.wood_density_kg_m3, log.length_m, log.diameter_m) * own_lever_m;
  const double d2_lever_m3 =
      ring.excess_lever_m4 / (settings.covered_ring_m * (1.0 + std::numbers::pi / 4.0));
  result.load_moment_nm =
      LogWeightN(settings.wood_density_kg_m3, settings.covered_load_length_m, 1.0) * d2_lever_m3;
}

/// Check 5 (with covered_ring_m > 0): nothing higher than the log's top `top_height_W_m` (m, the
/// whole mask's, or the traced top at `slope`'s point, changing by `slope` along the log) right
/// around the log's `traced_mask`; the ring is covered_ring_m wide at the axis depth (`m_per_px`
/// along the closing direction). With covered_load_length_m > 0 the moments about `lever` of
/// `log` and of what the ring shows lying on it, which exempt a ring above the fraction where
/// max_load_moment_nm > 0 holds them.
CoveredCheck CheckCovered(const RgbdFrame& frame, const PipelineSettings& settings,
                          const cv::Mat& traced_mask, const Band& band, double m_per_px,
                          double top_height_W_m, const Slope& slope, const Lever& lever,
                          const LogWeight& log) {
  CoveredCheck result;
  const bool by_moment = settings.covered_load_length_m > 0.0;
  const CoveredRing ring =
      CheckCoveredRing(frame, traced_mask, settings.covered_ring_m / m_per_px, top_height_W_m,
                       settings.covered_tolerance_m, band, by_moment ? lever : Lever{}, slope);
  result.fraction = ring.Fraction();
  if (by_moment) LoadMoments(settings, ring, lever, log, result);
  if (ring.valid_px < settings.min_depth_fraction * ring.ring_px) {
    result.failure = "the ring around the log unseen (depth on " + std::to_string(ring.valid_px) +
                     " of " + std::to_string(ring.ring_px) +
                     " pixels): whether it is pinned is unknown";
    return result;
  }
  if (ring.Fraction() <= settings.max_covered_fraction) return result;
  const std::string against = "something higher lies against the log (" +
                              std::to_string(ring.higher_px) + " of " +
                              std::to_string(ring.valid_px) + " points around it above its top)";
  if (!by_moment || settings.max_load_moment_nm <= 0.0) {
    result.failure = against + ": likely pinned";
    return result;
  }
  // What lies there is held when its lever and the log's own weight stay within the hold.
  const double moment_nm = std::abs(result.own_moment_nm + result.load_moment_nm);
  if (moment_nm <= settings.max_load_moment_nm) return result;
  std::ostringstream os;
  os.precision(3);
  os << against << ", the load about the jaws " << moment_nm << " N·m (its own weight "
     << result.own_moment_nm << ", what lies on it " << result.load_moment_nm << ") above "
     << settings.max_load_moment_nm << " N·m: likely pinned";
  result.failure = os.str();
  return result;
}

/// Check 1's failure, with the mask in `pieces` pieces.
std::string PiecesRejection(int pieces) {
  return "mask in " + std::to_string(pieces) + " pieces: log occluded";
}

/// What checks 2, 4 and 5 along the closing direction leave for the rejection: whether the grasp
/// centre lies on its mask (checks 4 and 5 are not made where it does not), and why checks 4 and 5
/// fail (empty where they pass).
struct ClosingChecks {
  bool centre_on_mask = false;
  std::string blocked;
  std::string covered;
};

/// The first of checks 1, 2, 4, 5 and 7 that `a` fails, given why checks 4 and 5 fail in
/// `closing`; empty when it passes them all. Where the grasp centre lies off its mask, checks 4 and
/// 5 were not made and the grasp fails for that (or for check 1).
std::string FirstFailedCheck(const GraspAnalysis& a, int pieces, const ClosingChecks& closing,
                             const PipelineSettings& settings) {
  if (!closing.centre_on_mask) {
    return a.checks.single_piece ? "grasp centre off its mask" : PiecesRejection(pieces);
  }
  if (!a.checks.single_piece) return PiecesRejection(pieces);
  if (a.opening_m > settings.grapple_max_opening_m) {
    return "opening " + Metres(a.opening_m) + " exceeds the grapple's " +
           Metres(settings.grapple_max_opening_m);
  }
  if (!a.checks.landing_zones_free) return closing.blocked;
  if (!closing.covered.empty()) return closing.covered;
  if (settings.max_axis_angle_deg > 0.0 && a.checks.axis_angle_deg > settings.max_axis_angle_deg) {
    std::ostringstream os;
    os.precision(3);
    os << "closing " << a.checks.axis_angle_deg << " deg off across its mask's log (limit "
       << settings.max_axis_angle_deg << " deg): the mask is another log's";
    return os.str();
  }
  return {};
}

/// Checks 2, 4 and 5 of grasp `rect` on the log `geometry` (check 5's ring around the `traced`
/// log), their figures in `a`.
ClosingChecks CheckAlongClosing(const RgbdFrame& frame, const cv::Mat& foreground,
                                const GraspRectangle& rect, const cv::Mat& mask,
                                const PipelineSettings& settings, const LogGeometry& geometry,
                                const GraspDepth& depth, const TracedLog& traced,
                                GraspAnalysis& a) {
  const cv::Point2d centre(rect.x, rect.y);
  const cv::Point2d u(std::cos(rect.theta), -std::sin(rect.theta));  // closing direction
  const double m_per_px = MetresPerPixel(frame.intrinsics, u, geometry.axis_depth_m);
  const auto chord = ChordThrough(mask, centre, u);
  const Opening opening = chord ? OpeningOverChord(*chord, m_per_px, settings)
                                : OpeningOverRect(rect.w, m_per_px, settings);
  a.checks.opening_px = opening.px;
  a.checks.opening_m = opening.m;
  a.opening_m = a.checks.opening_m;
  ClosingChecks result;
  if (!chord) return result;
  result.centre_on_mask = true;
  result.blocked = CheckLandingZones(
      frame, foreground, settings, Closing{centre, u, *chord, m_per_px}, a.checks.opening_px,
      geometry.axis_depth_m,
      depth.top_height_W_m - settings.landing_limit_below_top_diameters * a.diameter_m -
          settings.landing_limit_below_top_m,
      depth.top_height_W_m - settings.jaw_path_below_top_diameters * a.diameter_m -
          settings.jaw_path_below_top_m,
      depth.top_height_W_m);
  a.checks.landing_zones_free = result.blocked.empty();
  if (settings.covered_ring_m > 0.0) {
    const Lever lever{centre, geometry.axis, geometry.along_m_per_px,
                      geometry.along_m_per_px * m_per_px};
    // The log's top where each ring point lies, where the log was traced: a log lying on a
    // sloping one rises above its top there, not above the whole mask's highest part.
    const bool along = settings.covered_top_along_log && traced.top.has_value();
    const CoveredCheck covered = CheckCovered(
        frame, settings, traced.mask, CoveredBand(settings, a.checks.centroid_px, centre, geometry),
        m_per_px, along ? traced.top->middle_height_W_m : depth.whole_top_height_W_m,
        along ? traced.top->slope : Slope{}, lever,
        LogWeight{traced.middle_px, a.checks.traced_length_m, a.diameter_m});
    a.checks.covered_fraction = covered.fraction;
    a.checks.own_moment_nm = covered.own_moment_nm;
    a.checks.load_moment_nm = covered.load_moment_nm;
    result.covered = covered.failure;
  }
  return result;
}

/// Check 3: the log's middle `middle_px` against the grasp centre, in metres at the grasp depth
/// `depth_G_m`, and the moment it gives the log's weight about the jaws (per metre of log, over
/// ρ·g·π/4: distance × diameter²). Why it fails; empty when it passes.
std::string CentroidRejection(const RgbdFrame& frame, const PipelineSettings& settings,
                              const GraspAnalysis& a, cv::Point2d centre, cv::Point2d middle_px,
                              double depth_G_m) {
  const cv::Point2d to_centroid = middle_px - centre;
  const double offset_m = std::hypot(to_centroid.x, to_centroid.y) *
                          MetresPerPixel(frame.intrinsics, to_centroid, depth_G_m);
  const double moment_m3 = offset_m * a.diameter_m * a.diameter_m;
  const std::string what =
      a.checks.traced_length_px > 0.0 ? "traced log's middle" : "mask centroid";
  if (settings.max_centroid_offset_m > 0.0 && offset_m > settings.max_centroid_offset_m) {
    return what + " " + Metres(offset_m) + " from the grasp centre, more than " +
           Metres(settings.max_centroid_offset_m);
  }
  if (settings.max_centroid_moment_m3 > 0.0 && moment_m3 > settings.max_centroid_moment_m3) {
    std::ostringstream os;
    os.precision(3);
    os << what << " " << Metres(offset_m) << " from the grasp centre on a " << Metres(a.diameter_m)
       << " log: distance x diameter^2 " << moment_m3 * 1e6 << " cm^3 exceeds "
       << settings.max_centroid_moment_m3 * 1e6 << " cm^3 (it would slip)";
    return os.str();
  }
  return {};
}

}  // namespace

/// How far stereo depth smears a mask's edge onto a zone lying in image direction `outward` (unit)
/// from it: edge_smear_px, falling to edge_smear_left_px for a zone straight to the left (−x).
double EdgeSmearPx(const PipelineSettings& settings, cv::Point2d outward) {
  if (settings.edge_smear_left_px < 0.0) return settings.edge_smear_px;
  const double leftward = std::max(0.0, -outward.x);
  return settings.edge_smear_px + leftward * (settings.edge_smear_left_px - settings.edge_smear_px);
}

int CountPieces(const cv::Mat& mask, double min_piece_fraction) {
  cv::Mat labels;
  cv::Mat stats;
  cv::Mat centroids;
  const int n = cv::connectedComponentsWithStats(mask != 0, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  int pieces = 0;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) >= min_piece_fraction * largest) ++pieces;
  }
  return pieces;
}

std::optional<MaskChord> ChordThrough(const cv::Mat& mask, cv::Point2d centre, cv::Point2d dir) {
  if (!OnMask(mask, centre)) return std::nullopt;
  const cv::Point2d u = dir * (1.0 / std::hypot(dir.x, dir.y));
  const double limit = std::hypot(mask.cols, mask.rows);
  auto walk = [&](double sign) {
    double t = 0.0;
    while (t < limit && OnMask(mask, centre + u * (sign * (t + kChordStepPx)))) t += kChordStepPx;
    return t + kChordStepPx / 2.0;
  };
  return MaskChord{walk(-1.0), walk(1.0)};
}

std::optional<cv::Point2d> MaskCentroid(const cv::Mat& mask) {
  const cv::Moments m = cv::moments(mask != 0, true);
  if (m.m00 <= 0.0) return std::nullopt;
  return cv::Point2d(m.m10 / m.m00, m.m01 / m.m00);
}

cv::Point2d MaskAxis(const cv::Mat& mask) { return AxisOf(cv::moments(mask != 0, true)); }

LandingZone CheckLandingZone(const RgbdFrame& frame, cv::Point2d centre, cv::Point2d dir,
                             double length_px, double width_px, double limit_height_W_m,
                             double tolerance_m, const cv::Mat& foreground) {
  const cv::Point2d u = dir * (1.0 / std::hypot(dir.x, dir.y));
  const cv::Point2d v(-u.y, u.x);
  const cv::RotatedRect zone(
      cv::Point2f(centre), cv::Size2f(static_cast<float>(length_px), static_cast<float>(width_px)),
      static_cast<float>(Degrees(std::atan2(u.y, u.x))));
  const cv::Rect bounds = zone.boundingRect();
  LandingZone result;
  result.inside_image = (bounds & cv::Rect(0, 0, frame.depth.cols, frame.depth.rows)) == bounds;
  const cv::Rect clipped = bounds & cv::Rect(0, 0, frame.depth.cols, frame.depth.rows);
  const HeightInW height_W(frame);
  for (int row = clipped.y; row < clipped.y + clipped.height; ++row) {
    for (int col = clipped.x; col < clipped.x + clipped.width; ++col) {
      const cv::Point2d d = cv::Point2d(col, row) - centre;
      if (std::abs(d.dot(u)) > length_px / 2.0 || std::abs(d.dot(v)) > width_px / 2.0) continue;
      ++result.zone_px;
      const float z = frame.depth.at<float>(row, col);
      if (!ValidDepth(z)) continue;
      ++result.valid_px;
      if (height_W(col, row, z) > limit_height_W_m + tolerance_m &&
          (foreground.empty() || foreground.at<unsigned char>(row, col) != 0)) {
        ++result.blocked_px;
      }
    }
  }
  return result;
}

CoveredRing CheckCoveredRing(const RgbdFrame& frame, const cv::Mat& mask, double ring_px,
                             double limit_height_W_m, double tolerance_m, const Band& band,
                             const Lever& lever, const Slope& slope) {
  CoveredRing result;
  const int r = std::max(1, static_cast<int>(std::lround(ring_px)));
  const cv::Rect image(0, 0, mask.cols, mask.rows);
  const cv::Rect on = cv::boundingRect(mask);  // of its non-zero pixels
  if (on.area() == 0) return result;
  const cv::Rect window = cv::Rect(on.x - r, on.y - r, on.width + 2 * r, on.height + 2 * r) & image;
  const cv::Mat in = mask(window) != 0;
  const HeightInW height_W(frame);
  cv::Mat grown;
  cv::dilate(in, grown,
             cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
  for (int row = 0; row < window.height; ++row) {
    const auto* g = grown.ptr<unsigned char>(row);
    const auto* m = in.ptr<unsigned char>(row);
    const auto* z = frame.depth.ptr<float>(window.y + row) + window.x;
    for (int col = 0; col < window.width; ++col) {
      if (g[col] == 0 || m[col] != 0) continue;
      const cv::Point2d p(window.x + col, window.y + row);
      if (!band.InStrip(p)) continue;
      const bool counted = !band.InGap(p);
      if (counted) ++result.ring_px;
      if (!ValidDepth(z[col])) continue;
      if (counted) ++result.valid_px;
      const double excess =
          height_W(window.x + col, window.y + row, z[col]) - limit_height_W_m - slope.At(p);
      if (excess <= tolerance_m) continue;
      if (counted) ++result.higher_px;
      if (lever.pixel_area_m2 > 0.0) {
        result.excess_lever_m4 +=
            excess * (p - lever.origin).dot(lever.dir) * lever.along_m_per_px * lever.pixel_area_m2;
      }
    }
  }
  return result;
}

std::optional<LogTrace> TraceLog(const RgbdFrame& frame, const cv::Mat& mask,
                                 cv::Point2d centroid_px, cv::Point2d axis, double width_px,
                                 double tolerance_m, double max_extension_px,
                                 const std::optional<cv::Point2d>& from_px, double gap_depth_m) {
  const TraceAxis ax(frame, centroid_px, axis, width_px, tolerance_m);
  const MaskTop top = MaskTopAlongAxis(mask, ax);
  if (top.samples.size() < kMinTraceSamples) return std::nullopt;
  const TopLine line = FitTopLine(top.samples, tolerance_m);

  // With from_px, the log is first followed through the mask from there outwards; where a gap
  // ends it inside the mask, the trace stops there on that side.
  std::optional<double> lo_gap;
  std::optional<double> hi_gap;
  if (from_px) {
    const double s0 = std::clamp((*from_px - centroid_px).dot(ax.a), top.lo_px, top.hi_px);
    const int gap_px = std::max(4, static_cast<int>(std::lround(0.5 * width_px)));
    lo_gap = GapInsideMask(ax, line, s0, -1.0, top.lo_px, gap_px, gap_depth_m);
    hi_gap = GapInsideMask(ax, line, s0, 1.0, top.hi_px, gap_px, gap_depth_m);
  }

  LogTrace trace;
  trace.mask_lo_px = top.lo_px;
  trace.mask_hi_px = top.hi_px;
  const WalkEnd lo = lo_gap ? WalkEnd{*lo_gap, false}
                            : WalkBeyondMask(ax, line, top.lo_px, -1.0, max_extension_px);
  const WalkEnd hi =
      hi_gap ? WalkEnd{*hi_gap, false} : WalkBeyondMask(ax, line, top.hi_px, 1.0, max_extension_px);
  trace.lo_px = lo.s_px;
  trace.lo_under_higher = lo.under_higher;
  trace.hi_px = hi.s_px;
  trace.hi_under_higher = hi.under_higher;
  const double mid = (trace.lo_px + trace.hi_px) / 2.0;
  trace.middle_px = ax.OnAxis(mid);
  trace.middle_height_W_m = line.At(mid);
  trace.top_slope_m_per_px = line.beta;
  return trace;
}

GraspAnalysis AnalyseGrasp(const RgbdFrame& frame, const GraspRectangle& rect, const cv::Mat& mask,
                           const PipelineSettings& settings, bool enforce) {
  return AnalyseGrasp(frame, cv::Mat(), rect, mask, settings, enforce);
}

GraspAnalysis AnalyseGrasp(const RgbdFrame& frame, const cv::Mat& foreground,
                           const GraspRectangle& rect, const cv::Mat& mask,
                           const PipelineSettings& settings, bool enforce) {
  if (!foreground.empty() &&
      (foreground.size() != frame.depth.size() || foreground.type() != CV_8U)) {
    throw std::invalid_argument("AnalyseGrasp: the foreground must be CV_8U of the frame's size");
  }
  GraspAnalysis a;
  const cv::Point2d centre(rect.x, rect.y);
  const cv::Point2d u(std::cos(rect.theta), -std::sin(rect.theta));  // closing direction

  // Everything below looks at the mask's bounding box only (a log covers a few % of the image).
  const cv::Rect on = cv::boundingRect(mask);
  const cv::Mat on_mask = on.area() > 0 ? mask(on) : mask;
  const MaskPoints points = CollectMaskPoints(frame, mask, on, on_mask);

  const int pieces = CountPieces(on_mask, settings.min_piece_fraction);
  a.checks.single_piece = pieces == 1;
  if (const auto c = MaskCentroid(on_mask)) {
    a.checks.centroid_px = *c + cv::Point2d(on.x, on.y);
    a.checks.centroid_offset_px =
        std::hypot(a.checks.centroid_px.x - centre.x, a.checks.centroid_px.y - centre.y);
  }
  if (points.depths.empty()) {
    a.rejection = pieces == 0 ? "empty mask" : "no valid depth on the mask";
    return a;
  }

  // 3-D: G back-projected at the grasp depth; the centroid in W is X_WC applied to the points'
  // mean in C (an affine map keeps means).
  const GraspDepth depth = DepthNearGrasp(frame, mask, on, points, centre);
  a.p_WG = frame.X_WC * BackProject(frame.intrinsics, centre, depth.depth_G_m);
  a.yaw_W = ImageDirectionYawInW(frame.intrinsics, frame.X_WC, centre, u, a.p_WG);
  a.p_W_centroid = frame.X_WC * (points.sum_C / static_cast<double>(points.depths.size()));

  const LogGeometry geometry = MeasureLog(frame, mask, on_mask, centre, depth.top_depth_m);
  a.diameter_m = geometry.diameter_m;
  // Check 7: the closing direction against the mask's axis normal, in the image (deg in [0, 90]).
  a.checks.axis_angle_deg = Degrees(std::acos(std::min(1.0, std::abs(u.dot(geometry.across)))));

  const TracedLog traced =
      TraceBeyondMask(frame, mask, settings, centre, geometry, points.heights, a);
  a.checks.log_middle_px = traced.middle_px;

  const ClosingChecks closing =
      CheckAlongClosing(frame, foreground, rect, mask, settings, geometry, depth, traced, a);
  if (enforce) a.rejection = FirstFailedCheck(a, pieces, closing, settings);
  // The log's middle must be known where the release is centred on it.
  if (enforce && a.rejection.empty() && settings.require_trace &&
      settings.trace_tolerance_m > 0.0 && a.checks.traced_length_px <= 0.0) {
    a.rejection = "log not traced beyond its mask (" + traced.untraced + "): its middle is unknown";
  }
  // Check 3: the log's middle near enough the grasp centre for the jaws to hold it.
  if (enforce && a.rejection.empty() && a.checks.centroid_offset_px > 0.0 &&
      (settings.max_centroid_offset_m > 0.0 || settings.max_centroid_moment_m3 > 0.0)) {
    a.rejection = CentroidRejection(frame, settings, a, centre, traced.middle_px, depth.depth_G_m);
  }
  a.passed = a.rejection.empty();
  return a;
}

}  // namespace cranepick::detection
