#include "detection/grasp_rerank.h"

#include <algorithm>
#include <cmath>

#include "detection/mask_refiner.h"

namespace cranepick::detection {

std::vector<double> RerankFeatures(const ModelManifest& m, const camera::GraspRectangle& rect,
                                   double score, const cv::Mat& depth) {
  const int half = m.rerank_window_half_px;
  const double clip = m.rerank_clip_m;
  const auto clipped = [clip](double v) { return std::clamp(v, -clip, clip) / clip; };
  std::vector<double> f;
  f.reserve(m.rerank_weights.size());
  f.push_back(score);
  const double zc = CentreDepth(depth, rect.x, rect.y, half);
  const double c = std::cos(rect.theta);
  const double s = std::sin(rect.theta);
  for (double k : m.rerank_jaw_offsets) {
    const double d = rect.w / 2.0 + k * rect.w;
    double sides[2];
    for (int side = 0; side < 2; ++side) {
      const double sign = side == 0 ? -1.0 : 1.0;
      double lowest = NAN;  // the smallest valid depth of the jaw's points
      for (double a : m.rerank_along) {
        const double z = CentreDepth(depth, rect.x + sign * d * c - a * rect.h * s,
                                     rect.y - sign * d * s - a * rect.h * c, half);
        if (std::isfinite(z) && !(lowest <= z)) lowest = z;
      }
      sides[side] = std::isfinite(lowest) && std::isfinite(zc) ? lowest - zc : 0.0;
    }
    f.push_back(clipped(std::min(sides[0], sides[1])));
    f.push_back(clipped(std::max(sides[0], sides[1])));
  }
  f.push_back(std::isfinite(zc) ? 0.0 : 1.0);
  return f;
}

double RerankScore(const ModelManifest& m, const camera::GraspRectangle& rect, double score,
                   const cv::Mat& depth) {
  const std::vector<double> f = RerankFeatures(m, rect, score, depth);
  double out = m.rerank_bias;
  for (std::size_t i = 0; i < f.size(); ++i) out += m.rerank_weights[i] * f[i];
  return out;
}

}  // namespace cranepick::detection
