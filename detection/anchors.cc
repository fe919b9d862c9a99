#include "detection/anchors.h"

namespace cranepick::detection {

std::vector<Box> GridAnchors(const std::vector<Box>& cell_anchors, int stride, int height,
                             int width) {
  std::vector<Box> anchors;
  anchors.reserve(static_cast<std::size_t>(height) * static_cast<std::size_t>(width) *
                  cell_anchors.size());
  for (int i = 0; i < height; ++i) {
    const auto sy = static_cast<float>(i * stride);
    for (int j = 0; j < width; ++j) {
      const auto sx = static_cast<float>(j * stride);
      for (const Box& a : cell_anchors)
        anchors.push_back({a.x1 + sx, a.y1 + sy, a.x2 + sx, a.y2 + sy});
    }
  }
  return anchors;
}

}  // namespace cranepick::detection
