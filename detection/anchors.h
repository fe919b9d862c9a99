#pragma once

/// @file
/// Grasp-shaped anchors on the RPN levels (model/cranepick_model/anchors.py): the manifest's cell
/// anchors of a level (centred on the origin) shifted to every feature cell (row i, column j) by
/// (j·stride, i·stride), ordered (row, column, anchor) as the RPN outputs are flattened.

#include <vector>

#include "detection/manifest.h"

namespace cranepick::detection {

/// The (height · width · A) anchors of one level, in input pixels.
std::vector<Box> GridAnchors(const std::vector<Box>& cell_anchors, int stride, int height,
                             int width);

}  // namespace cranepick::detection
