#pragma once

/// @file
/// The mask refiner at camera resolution (docs/model.md "Mask refinement"; the Python reference
/// is model/cranepick_model/runtime.py, `OnnxRefiner`). The instance head decides on a grid of
/// 6.7 camera pixels a cell while most logs are 15-25 pixels across; the refiner decides again,
/// pixel by pixel, on the pixels near each coarse mask:
/// - once a frame, `refine_features.onnx` turns the trunk's image blob, the depth and the trunk's
///   segmentation features into two small feature maps, `fine` (half the input size) and
///   `context` (the segmentation stride);
/// - per mask, the points are the camera pixels of the coarse mask grown by `band_px`; each
///   point's features (PointFeatures) go through `refine_points.onnx`, whose output corrects the
///   coarse logit there. Pixels off the grown mask stay background;
/// - where the manifest has `refiner.foreground`, once a frame the camera pixels whose coarse
///   foreground logit lies within ± its max_abs_logit go through `refine_foreground.onnx`
///   (ForegroundFeatures), whose output corrects the foreground logit there.

#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "detection/manifest.h"

namespace cranepick::detection {

/// What the masks of one frame share: the features graph's two maps, each as h x w pixels of
/// C interleaved channels (CV_32FC(C)), so that a point's channels lie side by side.
struct RefineFrame {
  cv::Mat fine;
  cv::Mat context;
};

/// The frame's maps from the features graph's (1, C, h, w) outputs.
RefineFrame FrameFromBlobs(const cv::Mat& fine, const cv::Mat& context);

/// A grasp in camera pixels as the refiner takes it: centre and closing direction.
struct RefineGrasp {
  double x = 0.0;
  double y = 0.0;
  double theta_rad = 0.0;
};

/// The feature matrix (1, K, N, 1), channel-major, of the points (x, y) (camera pixels) of one
/// mask: the coarse logit, `fine` and `context` there and their difference from the same maps at
/// the grasp centre (bilinear, clamped borders, half-pixel centres: grid_sample with
/// align_corners=False), the colour / 255 - 0.5 (B, G, R), the depth relative to the median
/// depth about the grasp centre in decimetres (clamped to ±3; 0 where either is missing), has
/// depth, and |across| and |along| the grasp over radius_px (clamped to 1.5). `coarse` is the
/// coarse logits at camera size (CV_32F), `bgr` CV_8UC3 and `depth` CV_32F metres of the camera.
cv::Mat PointFeatures(const ModelManifest& m, const RefineFrame& frame,
                      const std::vector<cv::Point>& points, const cv::Mat& coarse,
                      const RefineGrasp& grasp, const cv::Mat& bgr, const cv::Mat& depth);

/// The feature matrix (1, Kf, N, 1), channel-major, of the foreground points (x, y): the coarse
/// foreground logit, `fine` and `context` there (sampled as in PointFeatures), the colour / 255 -
/// 0.5 (B, G, R), clip((z - depth_min_m) / (depth_max_m - depth_min_m), 0, 1) with 1 where the
/// depth is missing, and has depth. `coarse` is the coarse foreground logits at camera size.
cv::Mat ForegroundFeatures(const ModelManifest& m, const RefineFrame& frame,
                           const std::vector<cv::Point>& points, const cv::Mat& coarse,
                           const cv::Mat& bgr, const cv::Mat& depth);

/// The camera pixels where |coarse| < max_abs_logit, in row-major order.
std::vector<cv::Point> ForegroundPoints(const cv::Mat& coarse, double max_abs_logit);

/// The camera pixels of the mask `coarse > 0` grown by `band_px` (an ellipse of 2 band_px + 1),
/// in row-major order; with `max_abs_logit` > 0 only those where |coarse| < max_abs_logit.
/// `positive`, when given, is `coarse > 0` already computed (CV_8U).
std::vector<cv::Point> BandPoints(const cv::Mat& coarse, int band_px, double max_abs_logit = 0.0,
                                  const cv::Mat& positive = cv::Mat());

/// Median valid depth (finite, > 0) of the (2 half + 1)² window about the pixel nearest (x, y)
/// (halves to even, as Python's round); NaN where there is none.
double CentreDepth(const cv::Mat& depth, double x, double y, int half);

class MaskRefiner {
 public:
  /// Loads the manifest's two refiner graphs from `dir`, the points graph once per mask worker;
  /// the features graph with our convolution when `fast_convolution` (fast_convolution.h), the
  /// points graph always with OpenCV's (its point count is dynamic). Throws ModelError naming the
  /// file when a graph is missing or OpenCV cannot load or run it.
  MaskRefiner(const std::filesystem::path& dir, const ModelManifest& manifest, int workers,
              bool fast_convolution);

  /// The frame's maps from the trunk's image blob, the input-size depth (CV_32F metres) and the
  /// trunk's seg_features.
  RefineFrame Frame(const cv::Mat& blob, const cv::Mat& depth_input, const cv::Mat& seg);

  /// The refined mask (CV_8U 0/255, camera size) of the coarse logits at camera size (the coarse
  /// decision where the refiner does not decide again), on worker
  /// `worker`'s copy of the points graph (workers may run side by side).
  cv::Mat Refine(std::size_t worker, const RefineFrame& frame, const cv::Mat& coarse,
                 const RefineGrasp& grasp, const cv::Mat& bgr, const cv::Mat& depth);

  /// Whether the manifest's refiner decides the foreground again (refiner.foreground).
  bool refines_foreground() const { return m_.refine_foreground; }

  /// The refined foreground (CV_8U 0/255, camera size) of the coarse foreground logits at camera
  /// size (sem[1] - sem[0]; the coarse decision where the head does not decide again). Only where
  /// refines_foreground().
  cv::Mat Foreground(const RefineFrame& frame, const cv::Mat& coarse, const cv::Mat& bgr,
                     const cv::Mat& depth);

 private:
  const ModelManifest& m_;
  cv::dnn::Net features_;
  std::vector<cv::dnn::Net> points_;
  cv::dnn::Net foreground_;  ///< empty without refiner.foreground
};

}  // namespace cranepick::detection
