#pragma once

/// @file
/// Axis-aligned box operations of the detector, in float as the PyTorch reference computes them:
/// Faster R-CNN box decoding (model/cranepick_model/box_coder.py), clipping, size filtering,
/// IoU and torchvision's NMS semantics (greedy, by decreasing score, suppress IoU > threshold).
/// Boxes are (x1, y1, x2, y2) in input pixels; widths are x2 − x1 (no +1).

#include <vector>

#include "detection/manifest.h"

namespace cranepick::detection {

/// The box that `delta` (dx, dy, dw, dh) codes relative to `reference`: centre shifted by
/// (dx/wx·w_r, dy/wy·h_r), size scaled by exp(min(dw/ww, clamp)), exp(min(dh/wh, clamp)).
Box DecodeBox(const float* delta, const Box& reference, const BoxCoding& coding);

/// The box clipped to [0, width] × [0, height].
Box ClipBox(const Box& box, float height, float width);

/// Whether both sides are at least `min_size`.
bool LargeEnough(const Box& box, float min_size);

/// Intersection over union (0 when both are empty).
float BoxIoU(const Box& a, const Box& b);

/// torchvision.ops.nms: indices of the kept boxes, by decreasing score. Boxes are suppressed by
/// a kept box of higher score with IoU > `iou_threshold`.
std::vector<int> Nms(const std::vector<Box>& boxes, const std::vector<float>& scores,
                     float iou_threshold);

/// torchvision.ops.batched_nms: NMS within each label independently; kept indices by decreasing
/// score.
std::vector<int> BatchedNms(const std::vector<Box>& boxes, const std::vector<float>& scores,
                            const std::vector<int>& labels, float iou_threshold);

/// The `k` largest values' indices, largest first (ties by lower index), as torch.topk.
std::vector<int> TopK(const float* values, int n, int k);

}  // namespace cranepick::detection
