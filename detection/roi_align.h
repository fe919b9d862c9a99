#pragma once

/// @file
/// RoIAlign as torchvision.ops.roi_align computes it on the CPU (float arithmetic, the same
/// sample positions and bilinear weights), and the multi-level assignment of
/// model/cranepick_model/roi_head.py: each box pooled on the FPN level
/// floor(k0 + log2(sqrt(w·h)/s0) + 1e-6), clamped to the RoI levels.

#include <map>
#include <vector>

#include <opencv2/core.hpp>

#include "detection/manifest.h"

namespace cranepick::detection {

/// RoIAlign parameters.
struct RoiAlignParams {
  int output_size = 7;     ///< S: output is S × S per channel
  int sampling_ratio = 2;  ///< samples per bin and axis; 0 = ceil(roi size / S) (adaptive)
  bool aligned = true;     ///< shift by half a pixel (pixel-centre model)
};

/// Pools `box` (input pixels) from `features` (CV_32F blob 1 × C × H × W) at `spatial_scale`
/// (feature cells per input pixel) into `out` (C × S × S floats, channel-major).
void RoiAlign(const cv::Mat& features, const Box& box, float spatial_scale,
              const RoiAlignParams& params, float* out);

/// The FPN level of a box: floor(canonical_level + log2(sqrt(area) / canonical_scale) + 1e-6)
/// clamped to [min(levels), max(levels)], area clamped below at 1e-6.
int RoiLevel(const Box& box, const std::vector<int>& levels, float canonical_scale,
             int canonical_level);

/// Every box pooled on its level: a CV_32F blob N × C × S × S in the order of `boxes`.
/// `features` maps level k to its blob, `strides` level k to its stride in input pixels.
/// Throws std::invalid_argument when a level's blob is missing or the channels differ.
cv::Mat MultiLevelRoiAlign(const std::map<int, cv::Mat>& features,
                           const std::map<int, int>& strides, const std::vector<Box>& boxes,
                           const std::vector<int>& levels, float canonical_scale,
                           int canonical_level, const RoiAlignParams& params);

}  // namespace cranepick::detection
