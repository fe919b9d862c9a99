#include "detection/mask_refiner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

#include "detection/errors.h"
#include "detection/fast_convolution.h"
#include "detection/graph_io.h"

namespace cranepick::detection {
namespace {

/// Where camera pixel (x, y) falls on a map of `map_size` covering the whole camera image, for
/// bilinear reading with clamped borders (grid_sample, align_corners=False, border padding).
struct Tap {
  int x0, x1, y0, y1;
  float ax, ay;
};

/// One axis of a Tap: camera coordinate `v` on an axis of `camera_px` pixels, read on a map axis of
/// `cells` cells.
struct AxisTap {
  int i0, i1;
  float a;
};

AxisTap AxisTapAt(double v, int camera_px, int cells) {
  const double m = std::clamp((v + 0.5) * cells / camera_px - 0.5, 0.0, cells - 1.0);
  AxisTap t{};
  t.i0 = static_cast<int>(m);
  t.i1 = std::min(t.i0 + 1, cells - 1);
  t.a = static_cast<float>(m - t.i0);
  return t;
}

Tap TapOf(const AxisTap& x, const AxisTap& y) { return {x.i0, x.i1, y.i0, y.i1, x.a, y.a}; }

Tap TapAt(double x, double y, cv::Size camera, int w, int h) {
  return TapOf(AxisTapAt(x, camera.width, w), AxisTapAt(y, camera.height, h));
}

/// The taps of every camera column and row of `camera` on `map`: the points' pixels are integers,
/// so each is looked up rather than worked out again.
struct MapTaps {
  std::vector<AxisTap> cols;
  std::vector<AxisTap> rows;

  MapTaps(const cv::Mat& map, cv::Size camera) {
    cols.reserve(static_cast<std::size_t>(camera.width));
    rows.reserve(static_cast<std::size_t>(camera.height));
    for (int x = 0; x < camera.width; ++x) cols.push_back(AxisTapAt(x, camera.width, map.cols));
    for (int y = 0; y < camera.height; ++y) rows.push_back(AxisTapAt(y, camera.height, map.rows));
  }

  Tap At(cv::Point p) const {
    return TapOf(cols[static_cast<std::size_t>(p.x)], rows[static_cast<std::size_t>(p.y)]);
  }
};

/// Every channel of an interleaved map (CV_32FC(C)) read through `t` into out[0 … C).
void Read(const cv::Mat& map, const Tap& t, float* out) {
  const int c = map.channels();
  const auto* top = map.ptr<float>(t.y0);
  const auto* bottom = map.ptr<float>(t.y1);
  const float* a = top + static_cast<std::ptrdiff_t>(t.x0) * c;
  const float* b = top + static_cast<std::ptrdiff_t>(t.x1) * c;
  const float* d = bottom + static_cast<std::ptrdiff_t>(t.x0) * c;
  const float* e = bottom + static_cast<std::ptrdiff_t>(t.x1) * c;
  const float w00 = (1.0f - t.ax) * (1.0f - t.ay);
  const float w01 = t.ax * (1.0f - t.ay);
  const float w10 = (1.0f - t.ax) * t.ay;
  const float w11 = t.ax * t.ay;
  for (int k = 0; k < c; ++k) out[k] = a[k] * w00 + b[k] * w01 + d[k] * w10 + e[k] * w11;
}

/// Every channel of `map` (covering the whole camera image) at camera pixel (x, y) into out.
void ReadAt(const cv::Mat& map, double x, double y, cv::Size camera, float* out) {
  Read(map, TapAt(x, y, camera, map.cols, map.rows), out);
}

/// A (1, C, h, w) blob as h x w pixels of C interleaved channels (one transpose of the C x hw
/// planes: cv::merge is several times slower for 16 channels).
cv::Mat Interleaved(const cv::Mat& blob) {
  const int c = blob.size[1];
  const int h = blob.size[2];
  const int w = blob.size[3];
  const cv::Mat planes(c, h * w, CV_32F, const_cast<float*>(blob.ptr<float>()));
  cv::Mat out(h, w, CV_32FC(c));
  cv::Mat pixels(h * w, c, CV_32F, out.ptr<float>());
  cv::transpose(planes, pixels);
  return out;
}

bool Valid(float z) { return std::isfinite(z) && z > 0.0f; }

/// Each point of `mask` (CV_8U) decided again: 255 where its coarse logit (channel 0 of the
/// points' features) plus the graph's correction is positive, else 0.
void Decide(cv::Mat& mask, const std::vector<cv::Point>& points, const cv::Mat& features,
            const cv::Mat& delta) {
  const auto* d = delta.ptr<float>();
  const auto* logit = features.ptr<float>();
  for (std::size_t i = 0; i < points.size(); ++i) {
    mask.at<unsigned char>(points[i]) = logit[i] + d[i] > 0.0f ? 255 : 0;
  }
}

/// Throws std::invalid_argument where the frame's maps do not have the manifest's channels.
void CheckMaps(const ModelManifest& m, const RefineFrame& frame) {
  if (frame.fine.channels() != m.refine_fine_channels ||
      frame.context.channels() != m.refine_context_channels) {
    throw std::invalid_argument(
        "refiner: the frame's maps have " + std::to_string(frame.fine.channels()) + " and " +
        std::to_string(frame.context.channels()) + " channels, the manifest says " +
        std::to_string(m.refine_fine_channels) + " and " +
        std::to_string(m.refine_context_channels));
  }
}

}  // namespace

std::vector<cv::Point> BandPoints(const cv::Mat& coarse, int band_px, double max_abs_logit,
                                  const cv::Mat& positive) {
  const cv::Mat mask = positive.empty() ? cv::Mat(coarse > 0.0f) : positive;
  const cv::Rect box = cv::boundingRect(mask);
  if (box.empty()) return {};
  // Only the box about the mask, grown by the band: nothing beyond it can be reached.
  const cv::Rect grown = cv::Rect(box.x - band_px, box.y - band_px, box.width + 2 * band_px,
                                  box.height + 2 * band_px) &
                         cv::Rect(0, 0, mask.cols, mask.rows);
  cv::Mat band = mask(grown).clone();
  if (band_px > 0) {
    cv::dilate(
        band, band,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * band_px + 1, 2 * band_px + 1)));
  }
  if (max_abs_logit > 0.0) {
    band &= cv::abs(coarse(grown)) < max_abs_logit;
  }
  std::vector<cv::Point> points;
  cv::findNonZero(band, points);
  for (cv::Point& p : points) p += grown.tl();
  return points;
}

double CentreDepth(const cv::Mat& depth, double x, double y, int half) {
  // Python's round() halves to even, as lrint does in the default rounding mode.
  const long c = std::lrint(x);
  const long r = std::lrint(y);
  std::vector<float> valid;
  for (long row = std::max(r - half, 0L); row < std::min(r + half + 1, long{depth.rows}); ++row) {
    const auto* z = depth.ptr<float>(static_cast<int>(row));
    for (long col = std::max(c - half, 0L); col < std::min(c + half + 1, long{depth.cols}); ++col) {
      if (Valid(z[col])) valid.push_back(z[col]);
    }
  }
  if (valid.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(valid.begin(), valid.end());
  const std::size_t n = valid.size();
  return n % 2 == 1 ? valid[n / 2] : (static_cast<double>(valid[n / 2 - 1]) + valid[n / 2]) / 2.0;
}

RefineFrame FrameFromBlobs(const cv::Mat& fine, const cv::Mat& context) {
  return {Interleaved(fine), Interleaved(context)};
}

cv::Mat PointFeatures(const ModelManifest& m, const RefineFrame& frame,
                      const std::vector<cv::Point>& points, const cv::Mat& coarse,
                      const RefineGrasp& grasp, const cv::Mat& bgr, const cv::Mat& depth) {
  const int n = static_cast<int>(points.size());
  const int cf = m.refine_fine_channels;
  const int cc = m.refine_context_channels;
  const int k = m.refine_point_channels;
  CheckMaps(m, frame);
  const cv::Size camera = bgr.size();
  std::vector<float> fine_centre(static_cast<std::size_t>(cf));
  std::vector<float> context_centre(static_cast<std::size_t>(cc));
  ReadAt(frame.fine, grasp.x, grasp.y, camera, fine_centre.data());
  ReadAt(frame.context, grasp.x, grasp.y, camera, context_centre.data());
  const double zc = CentreDepth(depth, grasp.x, grasp.y, m.refine_centre_half_px);
  const double cos_t = std::cos(grasp.theta_rad);
  const double sin_t = std::sin(grasp.theta_rad);
  const int raw = 1 + 2 * cf + 2 * cc;
  const MapTaps fine_taps(frame.fine, camera);
  const MapTaps context_taps(frame.context, camera);

  // Straight into the graph's channel-major (1, K, N, 1): channel c of point i at c * N + i.
  cv::Mat out = Blob({1, k, n, 1});
  float* x = out.ptr<float>();
  const auto at = [x, n](int channel) { return x + static_cast<std::ptrdiff_t>(channel) * n; };
  std::vector<float> f(static_cast<std::size_t>(cf));
  std::vector<float> g(static_cast<std::size_t>(cc));
  for (int i = 0; i < n; ++i) {
    const cv::Point p = points[static_cast<std::size_t>(i)];
    at(0)[i] = coarse.at<float>(p.y, p.x);
    Read(frame.fine, fine_taps.At(p), f.data());
    for (int c = 0; c < cf; ++c) {
      const auto uc = static_cast<std::size_t>(c);
      at(1 + c)[i] = f[uc];
      at(1 + cf + c)[i] = f[uc] - fine_centre[uc];
    }
    Read(frame.context, context_taps.At(p), g.data());
    for (int c = 0; c < cc; ++c) {
      const auto uc = static_cast<std::size_t>(c);
      at(1 + 2 * cf + c)[i] = g[uc];
      at(1 + 2 * cf + cc + c)[i] = g[uc] - context_centre[uc];
    }
    const auto& colour = bgr.at<cv::Vec3b>(p.y, p.x);
    for (int c = 0; c < 3; ++c) at(raw + c)[i] = static_cast<float>(colour[c]) / 255.0f - 0.5f;
    const float z = depth.at<float>(p.y, p.x);
    const bool has = Valid(z);
    at(raw + 3)[i] = has && std::isfinite(zc)
                         ? static_cast<float>(std::clamp((z - zc) * 10.0, -3.0, 3.0))
                         : 0.0f;
    at(raw + 4)[i] = has ? 1.0f : 0.0f;
    const double dx = p.x - grasp.x;
    const double dy = p.y - grasp.y;
    at(raw + 5)[i] = static_cast<float>(
        std::clamp(std::abs(dx * cos_t - dy * sin_t) / m.refine_radius_px, 0.0, 1.5));
    at(raw + 6)[i] = static_cast<float>(
        std::clamp(std::abs(dx * sin_t + dy * cos_t) / m.refine_radius_px, 0.0, 1.5));
  }
  return out;
}

std::vector<cv::Point> ForegroundPoints(const cv::Mat& coarse, double max_abs_logit) {
  std::vector<cv::Point> points;
  cv::findNonZero(cv::abs(coarse) < max_abs_logit, points);
  return points;
}

cv::Mat ForegroundFeatures(const ModelManifest& m, const RefineFrame& frame,
                           const std::vector<cv::Point>& points, const cv::Mat& coarse,
                           const cv::Mat& bgr, const cv::Mat& depth) {
  const int n = static_cast<int>(points.size());
  const int cf = m.refine_fine_channels;
  const int cc = m.refine_context_channels;
  const int k = m.refine_fg_point_channels;
  CheckMaps(m, frame);
  const cv::Size camera = bgr.size();
  const double lo = m.refine_depth_min_m;
  const double span = m.refine_depth_max_m - m.refine_depth_min_m;
  const int raw = 1 + cf + cc;
  const MapTaps fine_taps(frame.fine, camera);
  const MapTaps context_taps(frame.context, camera);
  cv::Mat out = Blob({1, k, n, 1});  // channel c of point i at c * N + i
  float* x = out.ptr<float>();
  const auto at = [x, n](int channel) { return x + static_cast<std::ptrdiff_t>(channel) * n; };
  std::vector<float> f(static_cast<std::size_t>(std::max(cf, cc)));
  for (int i = 0; i < n; ++i) {
    const cv::Point p = points[static_cast<std::size_t>(i)];
    at(0)[i] = coarse.at<float>(p.y, p.x);
    Read(frame.fine, fine_taps.At(p), f.data());
    for (int c = 0; c < cf; ++c) at(1 + c)[i] = f[static_cast<std::size_t>(c)];
    Read(frame.context, context_taps.At(p), f.data());
    for (int c = 0; c < cc; ++c) at(1 + cf + c)[i] = f[static_cast<std::size_t>(c)];
    const auto& colour = bgr.at<cv::Vec3b>(p.y, p.x);
    for (int c = 0; c < 3; ++c) at(raw + c)[i] = static_cast<float>(colour[c]) / 255.0f - 0.5f;
    const float z = depth.at<float>(p.y, p.x);
    const bool has = Valid(z);
    at(raw + 3)[i] = has ? static_cast<float>(std::clamp((z - lo) / span, 0.0, 1.0)) : 1.0f;
    at(raw + 4)[i] = has ? 1.0f : 0.0f;
  }
  return out;
}

MaskRefiner::MaskRefiner(const std::filesystem::path& dir, const ModelManifest& manifest,
                         int workers, bool fast_convolution)
    : m_(manifest) {
  {
    const ConvolutionScope convolution(fast_convolution);
    features_ = LoadGraph(dir, manifest.refine_features_file);
  }
  {
    const ConvolutionScope convolution(false);
    for (int k = 0; k < workers; ++k)
      points_.push_back(LoadGraph(dir, manifest.refine_points_file));
    if (manifest.refine_foreground) foreground_ = LoadGraph(dir, manifest.refine_foreground_file);
  }
  // Both graphs once on zeros, their shapes against the manifest, before the first frame.
  const std::string file = (dir / "manifest.json").string();
  const int h = m_.input_height;
  const int w = m_.input_width;
  try {
    const RefineFrame f = Frame(Blob({1, 3, h, w}), cv::Mat(h, w, CV_32F, cv::Scalar(1.5f)),
                                Blob({1, m_.seg_channels, h / m_.seg_stride, w / m_.seg_stride}));
    if (f.fine.channels() != m_.refine_fine_channels || f.fine.rows != h / 2 ||
        f.fine.cols != w / 2 || f.context.channels() != m_.refine_context_channels ||
        f.context.rows != h / m_.seg_stride || f.context.cols != w / m_.seg_stride) {
      throw ModelError(file + ": refiner.features: its outputs do not have the manifest's shapes");
    }
    for (cv::dnn::Net& net : points_) {
      net.setInput(Blob({1, m_.refine_point_channels, 3, 1}), "point_features");
      if (net.forward("logit_delta").total() != 3) {
        throw ModelError(file + ": refiner.points: logit_delta is not one value a point");
      }
    }
    if (m_.refine_foreground) {
      foreground_.setInput(Blob({1, m_.refine_fg_point_channels, 3, 1}), "point_features");
      if (foreground_.forward("logit_delta").total() != 3) {
        throw ModelError(file + ": refiner.foreground: logit_delta is not one value a point");
      }
    }
  } catch (const cv::Exception& e) {
    throw ModelError(file + ": refiner: OpenCV DNN cannot run its graphs: " + e.what());
  }
}

RefineFrame MaskRefiner::Frame(const cv::Mat& blob, const cv::Mat& depth_input,
                               const cv::Mat& seg) {
  const int h = depth_input.rows;
  const int w = depth_input.cols;
  cv::Mat channels = Blob({1, 2, h, w});
  auto* norm = channels.ptr<float>();
  float* has = norm + static_cast<std::size_t>(h) * w;
  const double lo = m_.refine_depth_min_m;
  const double span = m_.refine_depth_max_m - m_.refine_depth_min_m;
  for (int row = 0; row < h; ++row) {
    const auto* z = depth_input.ptr<float>(row);
    for (int col = 0; col < w; ++col) {
      const std::size_t at = static_cast<std::size_t>(row) * w + col;
      const bool valid = Valid(z[col]);
      const double zm = valid ? z[col] : m_.refine_depth_max_m;
      norm[at] = static_cast<float>(std::clamp((zm - lo) / span, 0.0, 1.0));
      has[at] = valid ? 1.0f : 0.0f;
    }
  }
  features_.setInput(blob, "image");
  features_.setInput(channels, "depth");
  features_.setInput(seg, "seg_features");
  std::vector<cv::Mat> outs;
  features_.forward(outs, std::vector<std::string>{"fine", "context"});
  return FrameFromBlobs(outs[0], outs[1]);
}

cv::Mat MaskRefiner::Refine(std::size_t worker, const RefineFrame& frame, const cv::Mat& coarse,
                            const RefineGrasp& grasp, const cv::Mat& bgr, const cv::Mat& depth) {
  cv::Mat mask = coarse > 0.0f;  // what is not decided again stays as it was
  const std::vector<cv::Point> points =
      BandPoints(coarse, m_.refine_band_px, m_.refine_max_abs_logit, mask);
  if (points.empty()) return mask;
  const cv::Mat features = PointFeatures(m_, frame, points, coarse, grasp, bgr, depth);
  cv::dnn::Net& net = points_[worker];
  net.setInput(features, "point_features");
  Decide(mask, points, features, net.forward("logit_delta"));
  return mask;
}

cv::Mat MaskRefiner::Foreground(const RefineFrame& frame, const cv::Mat& coarse, const cv::Mat& bgr,
                                const cv::Mat& depth) {
  if (!m_.refine_foreground) {
    throw std::logic_error(
        "MaskRefiner::Foreground: the manifest's refiner has no foreground head");
  }
  cv::Mat mask = coarse > 0.0f;  // what is not decided again stays as it was
  const std::vector<cv::Point> points = ForegroundPoints(coarse, m_.refine_fg_max_abs_logit);
  if (points.empty()) return mask;
  const cv::Mat features = ForegroundFeatures(m_, frame, points, coarse, bgr, depth);
  foreground_.setInput(features, "point_features");
  Decide(mask, points, features, foreground_.forward("logit_delta"));
  return mask;
}

}  // namespace cranepick::detection
