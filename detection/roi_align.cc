#include "detection/roi_align.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cranepick::detection {
namespace {

/// One bilinear sample: four cell offsets and weights (all zero outside the map).
struct Sample {
  int pos[4] = {0, 0, 0, 0};
  float w[4] = {0.0f, 0.0f, 0.0f, 0.0f};
};

Sample BilinearSample(int height, int width, float y, float x) {
  Sample s;
  if (y < -1.0f || y > static_cast<float>(height) || x < -1.0f || x > static_cast<float>(width)) {
    return s;
  }
  if (y <= 0.0f) y = 0.0f;
  if (x <= 0.0f) x = 0.0f;
  int y_low = static_cast<int>(y);
  int x_low = static_cast<int>(x);
  int y_high = 0;
  int x_high = 0;
  if (y_low >= height - 1) {
    y_high = y_low = height - 1;
    y = static_cast<float>(y_low);
  } else {
    y_high = y_low + 1;
  }
  if (x_low >= width - 1) {
    x_high = x_low = width - 1;
    x = static_cast<float>(x_low);
  } else {
    x_high = x_low + 1;
  }
  const float ly = y - static_cast<float>(y_low);
  const float lx = x - static_cast<float>(x_low);
  const float hy = 1.0f - ly;
  const float hx = 1.0f - lx;
  s.pos[0] = y_low * width + x_low;
  s.pos[1] = y_low * width + x_high;
  s.pos[2] = y_high * width + x_low;
  s.pos[3] = y_high * width + x_high;
  s.w[0] = hy * hx;
  s.w[1] = hy * lx;
  s.w[2] = ly * hx;
  s.w[3] = ly * lx;
  return s;
}

}  // namespace

void RoiAlign(const cv::Mat& features, const Box& box, float spatial_scale,
              const RoiAlignParams& params, float* out) {
  const int channels = features.size[1];
  const int height = features.size[2];
  const int width = features.size[3];
  const int pooled = params.output_size;
  const float offset = params.aligned ? 0.5f : 0.0f;
  const float start_w = box.x1 * spatial_scale - offset;
  const float start_h = box.y1 * spatial_scale - offset;
  float roi_w = box.x2 * spatial_scale - offset - start_w;
  float roi_h = box.y2 * spatial_scale - offset - start_h;
  if (!params.aligned) {
    roi_w = std::max(roi_w, 1.0f);
    roi_h = std::max(roi_h, 1.0f);
  }
  const float bin_h = roi_h / static_cast<float>(pooled);
  const float bin_w = roi_w / static_cast<float>(pooled);
  const int grid_h = params.sampling_ratio > 0
                         ? params.sampling_ratio
                         : static_cast<int>(std::ceil(roi_h / static_cast<float>(pooled)));
  const int grid_w = params.sampling_ratio > 0
                         ? params.sampling_ratio
                         : static_cast<int>(std::ceil(roi_w / static_cast<float>(pooled)));
  const auto count = static_cast<float>(std::max(grid_h * grid_w, 1));

  std::vector<Sample> samples;
  samples.reserve(static_cast<std::size_t>(pooled) * pooled * grid_h * grid_w);
  for (int ph = 0; ph < pooled; ++ph) {
    for (int pw = 0; pw < pooled; ++pw) {
      for (int iy = 0; iy < grid_h; ++iy) {
        const float y = start_h + static_cast<float>(ph) * bin_h +
                        (static_cast<float>(iy) + 0.5f) * bin_h / static_cast<float>(grid_h);
        for (int ix = 0; ix < grid_w; ++ix) {
          const float x = start_w + static_cast<float>(pw) * bin_w +
                          (static_cast<float>(ix) + 0.5f) * bin_w / static_cast<float>(grid_w);
          samples.push_back(BilinearSample(height, width, y, x));
        }
      }
    }
  }
  const std::size_t per_bin = static_cast<std::size_t>(grid_h) * grid_w;
  const std::size_t plane = static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  const auto* data = features.ptr<float>();
  for (int c = 0; c < channels; ++c) {
    const float* in = data + static_cast<std::size_t>(c) * plane;
    float* o = out + static_cast<std::size_t>(c) * static_cast<std::size_t>(pooled) * pooled;
    for (std::size_t bin = 0; bin < static_cast<std::size_t>(pooled) * pooled; ++bin) {
      float value = 0.0f;
      for (std::size_t k = 0; k < per_bin; ++k) {
        const Sample& s = samples[bin * per_bin + k];
        value += s.w[0] * in[s.pos[0]] + s.w[1] * in[s.pos[1]] + s.w[2] * in[s.pos[2]] +
                 s.w[3] * in[s.pos[3]];
      }
      o[bin] = value / count;
    }
  }
}

int RoiLevel(const Box& box, const std::vector<int>& levels, float canonical_scale,
             int canonical_level) {
  const float area = std::max((box.x2 - box.x1) * (box.y2 - box.y1), 1e-6f);
  const float level = std::floor(static_cast<float>(canonical_level) +
                                 std::log2(std::sqrt(area) / canonical_scale) + 1e-6f);
  const auto [lo, hi] = std::minmax_element(levels.begin(), levels.end());
  return static_cast<int>(std::clamp(level, static_cast<float>(*lo), static_cast<float>(*hi)));
}

cv::Mat MultiLevelRoiAlign(const std::map<int, cv::Mat>& features,
                           const std::map<int, int>& strides, const std::vector<Box>& boxes,
                           const std::vector<int>& levels, float canonical_scale,
                           int canonical_level, const RoiAlignParams& params) {
  int channels = -1;
  for (int level : levels) {
    const auto f = features.find(level);
    if (f == features.end() || f->second.dims != 4 || f->second.type() != CV_32F) {
      throw std::invalid_argument("RoIAlign: no 1xCxHxW float features for level " +
                                  std::to_string(level));
    }
    if (strides.find(level) == strides.end()) {
      throw std::invalid_argument("RoIAlign: no stride for level " + std::to_string(level));
    }
    if (channels >= 0 && f->second.size[1] != channels) {
      throw std::invalid_argument("RoIAlign: levels differ in channels");
    }
    channels = f->second.size[1];
  }
  const int s = params.output_size;
  const int sizes[4] = {static_cast<int>(boxes.size()), channels, s, s};
  cv::Mat out(4, sizes, CV_32F);
  const std::size_t per_roi = static_cast<std::size_t>(channels) * static_cast<std::size_t>(s) * s;
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const int level = RoiLevel(boxes[i], levels, canonical_scale, canonical_level);
    const float scale = 1.0f / static_cast<float>(strides.at(level));
    RoiAlign(features.at(level), boxes[i], scale, params, out.ptr<float>() + i * per_roi);
  }
  return out;
}

}  // namespace cranepick::detection
