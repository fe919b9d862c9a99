#pragma once

/// @file
/// Depth-aware CoordConv (paper §4.2.3 and supplement; DESIGN.md §3), the C++ twin of
/// model/cranepick_model/coordconv.py: both are checked against tests/data/coordconv_vectors.json.
///
/// The maps live at the segmentation-feature resolution (stride s input pixels); feature cell
/// (row i, column j) stands for input pixel (j·s + (s−1)/2, i·s + (s−1)/2). For a point proposal
/// p in input pixels, with D the per-cell depth normalised to [0, 1] over the working range:
/// X_rel = (x − p_x)/R, Y_rel = (y − p_y)/R, D_dist = α·(D − D(p)),
/// F_2.5D = sqrt(X_rel² + Y_rel² + D_dist²), D_sim = exp(β·|D − D(p)|) − 1, H_dist^c = α·(H^c −
/// H^c(p)) on HHA-like channels; each clamped to [−1, 1]. D(p) is the cell containing p, clamped
/// to the grid.

#include <string>

#include <opencv2/core.hpp>

namespace cranepick::detection {

/// The parameters of the maps (manifest `instance.coordconv`).
struct CoordConvParams {
  std::string variant;  ///< none, rel, rel+ddist, rel+ddist+f25d, rel+dsim, rel+hha
  int stride = 4;       ///< input pixels per feature cell
  double radius_px = 96.0;
  double alpha = 8.0;
  double beta = 1.0;
  double depth_min_m = 0.5;  ///< working range, m
  double depth_max_m = 3.5;
  double focal_px = 525.0;  ///< for the HHA surface angle
};

/// Channels of a variant; −1 for an unknown one.
int CoordConvChannels(const std::string& variant);

/// Normalised per-cell depth, CV_32F (H/stride × W/stride), from input-resolution depth in metres
/// (CV_32F; NaN, inf and ≤ 0 invalid): per cell the mean of clip((z − min)/(max − min), 0, 1) over
/// its valid pixels, 1 (the far end) where none is valid. Throws std::invalid_argument when the
/// size is not a multiple of the stride or the type is not CV_32F.
cv::Mat FeatureDepth(const cv::Mat& depth_m, int stride, double depth_min_m, double depth_max_m);

/// The maps for point `p_input` (input pixels) as a CV_32F blob of shape 1 × K × h × w, channel
/// order as in the file comment. Throws std::invalid_argument for an unknown variant.
cv::Mat CoordConvMaps(const cv::Mat& feature_depth, cv::Point2d p_input,
                      const CoordConvParams& params);

/// Channels of the grasp-axis maps (cranepick's addition to the paper, manifest
/// `instance.axis_maps`), which follow the CoordConv maps in the instance head's input.
inline constexpr int kAxisChannels = 2;

/// The grasp-axis maps of a grasp centre `p_input` (input pixels) whose jaws close along `theta`
/// (rad, the grasp convention: counter-clockwise on screen from +x, so the direction in pixels is
/// (cos θ, −sin θ)), as a CV_32F blob 1 × 2 × rows × cols over `grid` feature cells:
/// A_across = |dx·cos θ − dy·sin θ|/R and A_along = |dx·sin θ + dy·cos θ|/R, clamped to [0, 1],
/// with (dx, dy) from p to the cell centre. The twin of coordconv.py `axis_maps`.
/// Throws std::invalid_argument for an empty grid, a stride < 1 or a radius ≤ 0.
cv::Mat AxisMaps(cv::Size grid, cv::Point2d p_input, double theta, int stride, double radius_px);

/// Two blobs 1 × K1 × h × w and 1 × K2 × h × w joined along the channels (either may have K = 0).
/// Throws std::invalid_argument when they are not such blobs of one spatial size.
cv::Mat ConcatChannels(const cv::Mat& first, const cv::Mat& second);

}  // namespace cranepick::detection
