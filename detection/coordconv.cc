#include "detection/coordconv.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace cranepick::detection {
namespace {

constexpr double kMinMetricDepthM = 0.05;

struct Variant {
  const char* name;
  int channels;
};
constexpr std::array<Variant, 6> kVariants = {{{"none", 0},
                                               {"rel", 2},
                                               {"rel+ddist", 3},
                                               {"rel+ddist+f25d", 4},
                                               {"rel+dsim", 3},
                                               {"rel+hha", 5}}};

/// HHA-like channels (disparity, height, surface angle), each rounded to float as the
/// reference does, for a camera looking straight down.
std::array<cv::Mat, 3> HhaChannels(const cv::Mat& d, const CoordConvParams& p) {
  const int h = d.rows;
  const int w = d.cols;
  cv::Mat z(h, w, CV_64F);
  for (int i = 0; i < h; ++i) {
    for (int j = 0; j < w; ++j) {
      z.at<double>(i, j) = std::max(
          p.depth_min_m + d.at<float>(i, j) * (p.depth_max_m - p.depth_min_m), kMinMetricDepthM);
    }
  }
  const double z_lo = std::max(p.depth_min_m, kMinMetricDepthM);
  std::array<cv::Mat, 3> out = {cv::Mat(h, w, CV_32F), cv::Mat(h, w, CV_32F),
                                cv::Mat(h, w, CV_32F)};
  for (int i = 0; i < h; ++i) {
    for (int j = 0; j < w; ++j) {
      const double zc = z.at<double>(i, j);
      const double disparity = std::clamp(
          (1.0 / zc - 1.0 / p.depth_max_m) / (1.0 / z_lo - 1.0 / p.depth_max_m), 0.0, 1.0);
      const double dzdx =
          (z.at<double>(i, std::min(j + 1, w - 1)) - z.at<double>(i, std::max(j - 1, 0))) / 2.0;
      const double dzdy =
          (z.at<double>(std::min(i + 1, h - 1), j) - z.at<double>(std::max(i - 1, 0), j)) / 2.0;
      const double cell_m = p.stride * zc / p.focal_px;
      const double slope = std::hypot(dzdx / cell_m, dzdy / cell_m);
      out[0].at<float>(i, j) = static_cast<float>(disparity);
      out[1].at<float>(i, j) = static_cast<float>(1.0 - d.at<float>(i, j));
      out[2].at<float>(i, j) = static_cast<float>(std::atan(slope) / (std::numbers::pi / 2.0));
    }
  }
  return out;
}

}  // namespace

int CoordConvChannels(const std::string& variant) {
  for (const Variant& v : kVariants) {
    if (variant == v.name) return v.channels;
  }
  return -1;
}

cv::Mat FeatureDepth(const cv::Mat& depth_m, int stride, double depth_min_m, double depth_max_m) {
  if (depth_m.type() != CV_32FC1) {
    throw std::invalid_argument("FeatureDepth: depth must be CV_32FC1");
  }
  if (stride < 1 || depth_m.rows % stride != 0 || depth_m.cols % stride != 0) {
    throw std::invalid_argument("FeatureDepth: depth size " + std::to_string(depth_m.cols) + "x" +
                                std::to_string(depth_m.rows) + " is not a multiple of the stride " +
                                std::to_string(stride));
  }
  const int h = depth_m.rows / stride;
  const int w = depth_m.cols / stride;
  const double range = depth_max_m - depth_min_m;
  cv::Mat out(h, w, CV_32F);
  std::vector<double> sums(static_cast<std::size_t>(w));
  std::vector<int> counts(static_cast<std::size_t>(w));
  for (int i = 0; i < h; ++i) {
    std::fill(sums.begin(), sums.end(), 0.0);
    std::fill(counts.begin(), counts.end(), 0);
    for (int r = i * stride; r < (i + 1) * stride; ++r) {
      const float* row = depth_m.ptr<float>(r);
      for (int c = 0; c < depth_m.cols; ++c) {
        const double z = row[c];
        if (!std::isfinite(z) || z <= 0.0) continue;
        const auto j = static_cast<std::size_t>(c / stride);
        sums[j] += std::clamp((z - depth_min_m) / range, 0.0, 1.0);
        ++counts[j];
      }
    }
    float* out_row = out.ptr<float>(i);
    for (int j = 0; j < w; ++j) {
      const auto k = static_cast<std::size_t>(j);
      out_row[j] = counts[k] > 0 ? static_cast<float>(sums[k] / counts[k]) : 1.0f;
    }
  }
  return out;
}

cv::Mat CoordConvMaps(const cv::Mat& feature_depth, cv::Point2d p_input,
                      const CoordConvParams& params) {
  const int k = CoordConvChannels(params.variant);
  if (k < 0) throw std::invalid_argument("unknown CoordConv variant '" + params.variant + "'");
  if (feature_depth.type() != CV_32FC1 || feature_depth.empty()) {
    throw std::invalid_argument("CoordConvMaps: feature depth must be a non-empty CV_32FC1");
  }
  const int h = feature_depth.rows;
  const int w = feature_depth.cols;
  const int sizes[4] = {1, k, h, w};
  cv::Mat maps(4, sizes, CV_32F);
  if (k == 0) return maps;
  const int s = params.stride;
  const int col = std::clamp(static_cast<int>(std::floor(p_input.x / s)), 0, w - 1);
  const int row = std::clamp(static_cast<int>(std::floor(p_input.y / s)), 0, h - 1);
  const double d_p = feature_depth.at<float>(row, col);
  std::array<cv::Mat, 3> hha;
  if (params.variant == "rel+hha") hha = HhaChannels(feature_depth, params);
  auto* out = maps.ptr<float>();
  const std::size_t plane = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
  auto put = [&](int channel, int i, int j, double value) {
    out[static_cast<std::size_t>(channel) * plane + static_cast<std::size_t>(i) * w + j] =
        static_cast<float>(std::clamp(value, -1.0, 1.0));
  };
  for (int i = 0; i < h; ++i) {
    const double y_rel = (i * s + (s - 1) / 2.0 - p_input.y) / params.radius_px;
    for (int j = 0; j < w; ++j) {
      const double x_rel = (j * s + (s - 1) / 2.0 - p_input.x) / params.radius_px;
      put(0, i, j, x_rel);
      put(1, i, j, y_rel);
      const double diff = feature_depth.at<float>(i, j) - d_p;
      if (params.variant == "rel+ddist" || params.variant == "rel+ddist+f25d") {
        const double d_dist = params.alpha * diff;
        put(2, i, j, d_dist);
        if (k == 4) put(3, i, j, std::sqrt(x_rel * x_rel + y_rel * y_rel + d_dist * d_dist));
      } else if (params.variant == "rel+dsim") {
        put(2, i, j, std::exp(params.beta * std::abs(diff)) - 1.0);
      } else if (params.variant == "rel+hha") {
        for (int c = 0; c < 3; ++c) {
          put(2 + c, i, j,
              params.alpha *
                  (static_cast<double>(hha[static_cast<std::size_t>(c)].at<float>(i, j)) -
                   hha[static_cast<std::size_t>(c)].at<float>(row, col)));
        }
      }
    }
  }
  return maps;
}

cv::Mat AxisMaps(cv::Size grid, cv::Point2d p_input, double theta, int stride, double radius_px) {
  if (grid.width < 1 || grid.height < 1 || stride < 1 || !(radius_px > 0.0)) {
    throw std::invalid_argument("AxisMaps: needs a non-empty grid, stride >= 1 and radius > 0");
  }
  const int sizes[4] = {1, kAxisChannels, grid.height, grid.width};
  cv::Mat maps(4, sizes, CV_32F);
  const std::size_t plane =
      static_cast<std::size_t>(grid.height) * static_cast<std::size_t>(grid.width);
  float* across = maps.ptr<float>();
  float* along = across + plane;
  const double c = std::cos(theta);
  const double s = std::sin(theta);
  const double centre = (stride - 1) / 2.0;
  for (int i = 0; i < grid.height; ++i) {
    const double dy = i * stride + centre - p_input.y;
    for (int j = 0; j < grid.width; ++j) {
      const double dx = j * stride + centre - p_input.x;
      const std::size_t at = static_cast<std::size_t>(i) * static_cast<std::size_t>(grid.width) +
                             static_cast<std::size_t>(j);
      across[at] = static_cast<float>(std::min(std::abs(dx * c - dy * s) / radius_px, 1.0));
      along[at] = static_cast<float>(std::min(std::abs(dx * s + dy * c) / radius_px, 1.0));
    }
  }
  return maps;
}

cv::Mat ConcatChannels(const cv::Mat& first, const cv::Mat& second) {
  const auto is_blob = [](const cv::Mat& m) {
    return m.dims == 4 && m.size[0] == 1 && m.type() == CV_32F;
  };
  if (!is_blob(first) || !is_blob(second) || first.size[2] != second.size[2] ||
      first.size[3] != second.size[3]) {
    throw std::invalid_argument(
        "ConcatChannels: needs two CV_32F blobs 1 x K x h x w of one spatial size");
  }
  const int sizes[4] = {1, first.size[1] + second.size[1], first.size[2], first.size[3]};
  cv::Mat joined(4, sizes, CV_32F);
  const std::size_t head = first.total() * sizeof(float);
  if (head > 0) std::memcpy(joined.ptr<float>(), first.ptr<float>(), head);
  if (second.total() > 0)
    std::memcpy(joined.ptr<uchar>() + head, second.ptr<float>(), second.total() * sizeof(float));
  return joined;
}

}  // namespace cranepick::detection
