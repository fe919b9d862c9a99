#include "detection/boxes.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

namespace cranepick::detection {

Box DecodeBox(const float* delta, const Box& reference, const BoxCoding& coding) {
  const float rw = reference.x2 - reference.x1;
  const float rh = reference.y2 - reference.y1;
  const float rx = reference.x1 + 0.5f * rw;
  const float ry = reference.y1 + 0.5f * rh;
  const float dx = delta[0] / coding.weights[0];
  const float dy = delta[1] / coding.weights[1];
  const float dw = std::min(delta[2] / coding.weights[2], coding.delta_clamp);
  const float dh = std::min(delta[3] / coding.weights[3], coding.delta_clamp);
  const float cx = dx * rw + rx;
  const float cy = dy * rh + ry;
  const float w = std::exp(dw) * rw;
  const float h = std::exp(dh) * rh;
  return {cx - 0.5f * w, cy - 0.5f * h, cx + 0.5f * w, cy + 0.5f * h};
}

Box ClipBox(const Box& box, float height, float width) {
  return {std::clamp(box.x1, 0.0f, width), std::clamp(box.y1, 0.0f, height),
          std::clamp(box.x2, 0.0f, width), std::clamp(box.y2, 0.0f, height)};
}

bool LargeEnough(const Box& box, float min_size) {
  return box.x2 - box.x1 >= min_size && box.y2 - box.y1 >= min_size;
}

float BoxIoU(const Box& a, const Box& b) {
  const float area_a = (a.x2 - a.x1) * (a.y2 - a.y1);
  const float area_b = (b.x2 - b.x1) * (b.y2 - b.y1);
  const float w = std::max(0.0f, std::min(a.x2, b.x2) - std::max(a.x1, b.x1));
  const float h = std::max(0.0f, std::min(a.y2, b.y2) - std::max(a.y1, b.y1));
  const float inter = w * h;
  const float uni = area_a + area_b - inter;
  return uni > 0.0f ? inter / uni : 0.0f;
}

std::vector<int> Nms(const std::vector<Box>& boxes, const std::vector<float>& scores,
                     float iou_threshold) {
  std::vector<int> order(boxes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return scores[static_cast<std::size_t>(a)] > scores[static_cast<std::size_t>(b)];
  });
  std::vector<char> suppressed(boxes.size(), 0);
  std::vector<int> keep;
  for (std::size_t oi = 0; oi < order.size(); ++oi) {
    const auto i = static_cast<std::size_t>(order[oi]);
    if (suppressed[i]) continue;
    keep.push_back(order[oi]);
    for (std::size_t oj = oi + 1; oj < order.size(); ++oj) {
      const auto j = static_cast<std::size_t>(order[oj]);
      if (!suppressed[j] && BoxIoU(boxes[i], boxes[j]) > iou_threshold) suppressed[j] = 1;
    }
  }
  return keep;
}

std::vector<int> BatchedNms(const std::vector<Box>& boxes, const std::vector<float>& scores,
                            const std::vector<int>& labels, float iou_threshold) {
  std::map<int, std::vector<int>> by_label;
  for (std::size_t i = 0; i < boxes.size(); ++i) by_label[labels[i]].push_back(static_cast<int>(i));
  std::vector<int> keep;
  for (const auto& [label, members] : by_label) {
    std::vector<Box> b;
    std::vector<float> s;
    b.reserve(members.size());
    s.reserve(members.size());
    for (int m : members) {
      b.push_back(boxes[static_cast<std::size_t>(m)]);
      s.push_back(scores[static_cast<std::size_t>(m)]);
    }
    for (int k : Nms(b, s, iou_threshold)) keep.push_back(members[static_cast<std::size_t>(k)]);
  }
  std::stable_sort(keep.begin(), keep.end(), [&](int a, int b) {
    return scores[static_cast<std::size_t>(a)] > scores[static_cast<std::size_t>(b)];
  });
  return keep;
}

std::vector<int> TopK(const float* values, int n, int k) {
  std::vector<int> index(static_cast<std::size_t>(n));
  std::iota(index.begin(), index.end(), 0);
  k = std::clamp(k, 0, n);
  std::partial_sort(index.begin(), index.begin() + k, index.end(), [&](int a, int b) {
    return values[a] > values[b] || (values[a] == values[b] && a < b);
  });
  index.resize(static_cast<std::size_t>(k));
  return index;
}

}  // namespace cranepick::detection
