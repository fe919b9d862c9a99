#include "detection/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "common/angles.h"
#include "common/clock.h"
#include "detection/anchors.h"
#include "detection/boxes.h"
#include "detection/coordconv.h"
#include "detection/fast_convolution.h"
#include "detection/graph_io.h"
#include "detection/grasp_rerank.h"
#include "detection/manifest.h"
#include "detection/mask_refiner.h"
#include "detection/roi_align.h"
#include "detection/sanity_checks.h"

namespace cranepick::detection {
namespace {

using Clock = std::chrono::steady_clock;

std::string SizeText(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

std::string TypeText(const cv::Mat& m) { return cv::typeToString(m.type()); }

void CheckFrame(const RgbdFrame& frame) {
  if (frame.bgr.empty()) throw FrameError("frame has no colour image");
  if (frame.depth.empty()) throw FrameError("frame has no depth image");
  if (frame.bgr.dims != 2 || frame.bgr.type() != CV_8UC3) {
    throw FrameError("colour image must be CV_8UC3 (BGR8), got " + TypeText(frame.bgr));
  }
  if (frame.depth.dims != 2 || frame.depth.type() != CV_32FC1) {
    throw FrameError("depth image must be CV_32FC1 (metres), got " + TypeText(frame.depth));
  }
  if (frame.depth.size() != frame.bgr.size()) {
    throw FrameError("depth size " + SizeText(frame.depth) + " differs from colour size " +
                     SizeText(frame.bgr));
  }
  const CameraIntrinsics& k = frame.intrinsics;
  if (k.width != frame.bgr.cols || k.height != frame.bgr.rows) {
    throw FrameError("intrinsics are for " + std::to_string(k.width) + "x" +
                     std::to_string(k.height) + ", the images are " + SizeText(frame.bgr));
  }
  if (!(std::isfinite(k.fx) && std::isfinite(k.fy) && k.fx > 0.0 && k.fy > 0.0 &&
        std::isfinite(k.cx) && std::isfinite(k.cy))) {
    std::ostringstream os;
    os << "intrinsics need finite positive focal lengths and a finite principal point, got fx="
       << k.fx << " fy=" << k.fy << " cx=" << k.cx << " cy=" << k.cy;
    throw FrameError(os.str());
  }
  if (!frame.X_WC.matrix().allFinite()) throw FrameError("camera pose X_WC is not finite");
  const cv::Mat valid =
      (frame.depth > 0.0) & (frame.depth < std::numeric_limits<double>::infinity());
  if (cv::countNonZero(valid) == 0) {
    throw FrameError("depth image holds no valid value (all NaN, infinite or <= 0)");
  }
}

void CheckSettings(const PipelineSettings& s) {
  auto non_negative = [](const char* name, double v) {
    if (!std::isfinite(v) || v < 0.0) {
      throw std::invalid_argument(std::string("PipelineSettings.") + name +
                                  " must be finite and >= 0, got " + std::to_string(v));
    }
  };
  non_negative("safety_margin_m", s.safety_margin_m);
  non_negative("landing_zone_depth_m", s.landing_zone_depth_m);
  non_negative("landing_zone_width_m", s.landing_zone_width_m);
  non_negative("height_tolerance_m", s.height_tolerance_m);
  non_negative("max_centroid_offset_m", s.max_centroid_offset_m);
  non_negative("grapple_max_opening_m", s.grapple_max_opening_m);
  non_negative("landing_zone_gap_m", s.landing_zone_gap_m);
  non_negative("max_centroid_moment_m3", s.max_centroid_moment_m3);
  non_negative("covered_ring_m", s.covered_ring_m);
  non_negative("covered_tolerance_m", s.covered_tolerance_m);
  non_negative("covered_band_diameters", s.covered_band_diameters);
  non_negative("covered_free_near_grasp_m", s.covered_free_near_grasp_m);
  non_negative("trace_tolerance_m", s.trace_tolerance_m);
  non_negative("max_log_length_m", s.max_log_length_m);
  non_negative("max_axis_angle_deg", s.max_axis_angle_deg);
  non_negative("footprint_tolerance_m", s.footprint_tolerance_m);
  non_negative("footprint_width_m", s.footprint_width_m);
  non_negative("landing_limit_below_top_m", s.landing_limit_below_top_m);
  non_negative("jaw_path_below_top_diameters", s.jaw_path_below_top_diameters);
  non_negative("jaw_path_below_top_m", s.jaw_path_below_top_m);
  non_negative("jaw_path_beyond_tip_m", s.jaw_path_beyond_tip_m);
  non_negative("covered_load_length_m", s.covered_load_length_m);
  non_negative("max_load_moment_nm", s.max_load_moment_nm);
  if (!(s.wood_density_kg_m3 > 0.0 && std::isfinite(s.wood_density_kg_m3))) {
    throw std::invalid_argument("PipelineSettings.wood_density_kg_m3 must be finite and > 0, got " +
                                std::to_string(s.wood_density_kg_m3));
  }
  if (!(s.max_covered_fraction >= 0.0 && s.max_covered_fraction <= 1.0)) {
    throw std::invalid_argument("PipelineSettings.max_covered_fraction must lie in [0, 1], got " +
                                std::to_string(s.max_covered_fraction));
  }
  if (!(s.landing_limit_below_top_diameters >= 0.0 && s.landing_limit_below_top_diameters <= 1.0)) {
    throw std::invalid_argument(
        "PipelineSettings.landing_limit_below_top_diameters must lie in [0, 1], got " +
        std::to_string(s.landing_limit_below_top_diameters));
  }
  if (!(s.max_blocked_fraction >= 0.0 && s.max_blocked_fraction <= 1.0)) {
    throw std::invalid_argument("PipelineSettings.max_blocked_fraction must lie in [0, 1], got " +
                                std::to_string(s.max_blocked_fraction));
  }
  if (!(s.edge_smear_px >= 0.0 && s.edge_smear_px <= 50.0)) {
    throw std::invalid_argument("PipelineSettings.edge_smear_px must lie in [0, 50], got " +
                                std::to_string(s.edge_smear_px));
  }
  if (!(s.edge_smear_left_px <= 50.0)) {
    throw std::invalid_argument("PipelineSettings.edge_smear_left_px must be at most 50, got " +
                                std::to_string(s.edge_smear_left_px));
  }
  if (!(s.min_depth_fraction >= 0.0 && s.min_depth_fraction <= 1.0)) {
    throw std::invalid_argument("PipelineSettings.min_depth_fraction must lie in [0, 1], got " +
                                std::to_string(s.min_depth_fraction));
  }
  if (!(s.min_piece_fraction >= 0.0 && s.min_piece_fraction <= 1.0)) {
    throw std::invalid_argument("PipelineSettings.min_piece_fraction must lie in [0, 1], got " +
                                std::to_string(s.min_piece_fraction));
  }
  if (s.threads < 0) {
    throw std::invalid_argument("PipelineSettings.threads must be >= 0, got " +
                                std::to_string(s.threads));
  }
}

/// A 4-D blob's shape as text, for messages.
std::string ShapeText(const cv::Mat& blob) {
  std::string s = "(";
  for (int i = 0; i < blob.dims; ++i) s += (i ? ", " : "") + std::to_string(blob.size[i]);
  return s + ")";
}

/// One grasp before the move to camera pixels.
struct InputGrasp {
  Box box;
  float score = 0.0f;
  int label = 0;
};

/// The most masks computed side by side (one copy of the per-mask graph each).
constexpr int kMaxMaskWorkers = 16;

/// Runs work(0) … work(n − 1), side by side on OpenCV's threads when n > 1 (each one's own DNN
/// layers then run on its thread alone: OpenCV runs a parallel_for_ inside another one
/// serially), and rethrows the first exception after all have ended.
template <typename Work>
void SideBySide(std::size_t n, const Work& work) {
  if (n == 1) {
    work(0);  // one mask: its layers keep all of OpenCV's threads
    return;
  }
  std::vector<std::exception_ptr> errors(n);
  cv::parallel_for_(
      cv::Range(0, static_cast<int>(n)),
      [&](const cv::Range& range) {
        for (int k = range.start; k < range.end; ++k) {
          try {
            work(static_cast<std::size_t>(k));
          } catch (...) {
            errors[static_cast<std::size_t>(k)] = std::current_exception();
          }
        }
      },
      static_cast<double>(n));
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

/// Whether `choice` means our convolution on this CPU; std::invalid_argument for kFast where the
/// CPU lacks AVX-512F.
bool UseFastConvolution(Convolution choice) {
  switch (choice) {
    case Convolution::kOpenCV:
      return false;
    case Convolution::kAuto:
      return FastConvolutionAvailable();
    case Convolution::kFast:
      if (!FastConvolutionAvailable()) {
        throw std::invalid_argument(
            "convolution 'fast' needs AVX-512F, which this CPU lacks (use auto or opencv)");
      }
      return true;
  }
  throw std::invalid_argument("convolution: unknown choice");
}

}  // namespace

class Pipeline::Impl {
 public:
  Impl(const std::filesystem::path& model_dir, const PipelineSettings& settings)
      : settings_(settings) {
    CheckSettings(settings);
    if (settings.threads > 0) cv::setNumThreads(settings.threads);
    m_ = LoadManifest(model_dir / "manifest.json");
    fast_convolution_ = UseFastConvolution(settings.convolution);
    const int workers = std::clamp(settings.threads > 0 ? settings.threads : cv::getNumThreads(), 1,
                                   kMaxMaskWorkers);
    {
      // OpenCV DNN builds a net's layers while it reads the graph: the scope decides whose
      // convolution they get.
      const ConvolutionScope convolution(fast_convolution_);
      trunk_ = LoadGraph(model_dir, m_.trunk_file);
      grasp_head_ = LoadGraph(model_dir, m_.grasp_head_file);
      if (m_.instance_split) instance_shared_ = LoadGraph(model_dir, m_.instance_shared_file);
      // One per-mask graph per worker: a Net runs one forward at a time, and masks run side by
      // side (Detect). The first worker's is the graph the checks of the model use.
      for (int k = 0; k < workers; ++k) {
        mask_heads_.push_back(LoadGraph(model_dir, m_.instance_head_file));
      }
    }
    if (m_.refiner && settings.refine_masks) {
      refiner_.emplace(model_dir, m_, workers, fast_convolution_);
    }
    coordconv_ = {m_.coordconv_variant, m_.coord_stride,  m_.coord_radius_px,
                  m_.coord_alpha,       m_.coord_beta,    m_.coord_depth_min_m,
                  m_.coord_depth_max_m, m_.coord_focal_px};
    WarmUpAndCheckShapes(model_dir);
  }

  DetectionResult Detect(const RgbdFrame& frame, const DetectOptions& options);
  const std::string& name() const { return m_.name; }
  bool fast_convolution() const { return fast_convolution_; }
  bool refines_masks() const { return refiner_.has_value(); }

 private:
  std::map<std::string, cv::Mat> RunTrunk(const cv::Mat& blob) {
    trunk_.setInput(blob, m_.trunk_input);
    std::vector<cv::Mat> outs;
    trunk_.forward(outs, m_.trunk_outputs);
    std::map<std::string, cv::Mat> named;
    for (std::size_t i = 0; i < outs.size(); ++i) named[m_.trunk_outputs[i]] = outs[i];
    return named;
  }

  std::pair<cv::Mat, cv::Mat> RunGraspHead(const cv::Mat& rois) {
    grasp_head_.setInput(rois, "roi_features");
    std::vector<cv::Mat> outs;
    grasp_head_.forward(outs, std::vector<std::string>{"class_logits", "box_deltas"});
    return {outs[0], outs[1]};
  }

  /// What the masks of a frame share: instance_shared's output when the head is split, else the
  /// segmentation features themselves (the whole head takes them per mask).
  cv::Mat InstanceContext(const cv::Mat& seg) {
    if (!m_.instance_split) return seg;
    instance_shared_.setInput(seg, "seg_features");
    return instance_shared_.forward("instance_shared").clone();
  }

  /// One mask's logits from the frame's instance context (InstanceContext), on worker
  /// `worker`'s copy of the per-mask graph.
  cv::Mat RunInstanceHead(std::size_t worker, const cv::Mat& context, const cv::Mat& maps,
                          const cv::Mat& descriptor) {
    cv::dnn::Net& net = mask_heads_[worker];
    net.setInput(context, m_.instance_context_input);
    if (m_.coord_channels + m_.axis_channels > 0) net.setInput(maps, "coord_maps");
    net.setInput(descriptor, "descriptor");
    return net.forward("mask_logits").clone();
  }

  /// One forward pass of each graph on zeros: the graphs run, and their shapes agree with the
  /// manifest, before the first frame arrives.
  void WarmUpAndCheckShapes(const std::filesystem::path& dir) {
    const std::string file = (dir / "manifest.json").string();
    auto fail = [&](const std::string& graph, const std::string& problem) {
      throw ModelError(file + ": graphs." + graph + ": " + problem);
    };
    std::map<std::string, cv::Mat> out;
    try {
      out = RunTrunk(Blob({1, 3, m_.input_height, m_.input_width}));
    } catch (const cv::Exception& e) {
      fail("trunk", std::string("OpenCV DNN cannot run it: ") + e.what());
    }
    const int fh = m_.input_height / m_.seg_stride;
    const int fw = m_.input_width / m_.seg_stride;
    for (int level : m_.roi_levels) {
      const cv::Mat& p = out.at("p" + std::to_string(level));
      if (p.dims != 4 || p.size[1] != m_.roi_channels) {
        fail("trunk", "p" + std::to_string(level) + " is " + ShapeText(p) + ", expected " +
                          std::to_string(m_.roi_channels) + " channels");
      }
    }
    for (std::size_t i = 0; i < m_.anchor_levels.size(); ++i) {
      const std::string lv = "p" + std::to_string(m_.anchor_levels[i]);
      const int a = static_cast<int>(m_.cell_anchors[i].size());
      const cv::Mat& logits = out.at("rpn_logits_" + lv);
      const cv::Mat& deltas = out.at("rpn_deltas_" + lv);
      if (logits.dims != 4 || logits.size[1] != a || deltas.dims != 4 || deltas.size[1] != 4 * a ||
          deltas.size[2] != logits.size[2] || deltas.size[3] != logits.size[3]) {
        fail("trunk", "RPN outputs of " + lv + " are " + ShapeText(logits) + " and " +
                          ShapeText(deltas) + ", expected " + std::to_string(a) + " and " +
                          std::to_string(4 * a) + " channels");
      }
    }
    const cv::Mat& seg = out.at("seg_features");
    if (seg.dims != 4 || seg.size[1] != m_.seg_channels || seg.size[2] != fh || seg.size[3] != fw) {
      fail("trunk", "seg_features is " + ShapeText(seg) + ", expected (1, " +
                        std::to_string(m_.seg_channels) + ", " + std::to_string(fh) + ", " +
                        std::to_string(fw) + ")");
    }
    const cv::Mat& sem = out.at("sem_logits");
    if (sem.dims != 4 || sem.size[1] != 2) fail("trunk", "sem_logits is " + ShapeText(sem));
    try {
      const auto [cls, deltas] =
          RunGraspHead(Blob({1, m_.roi_channels, m_.roi_output_size, m_.roi_output_size}));
      if (cls.total() != static_cast<std::size_t>(m_.num_classes) ||
          deltas.total() != static_cast<std::size_t>(4) * m_.num_classes) {
        fail("grasp_head", "outputs " + ShapeText(cls) + " and " + ShapeText(deltas) +
                               " do not fit roi.num_classes " + std::to_string(m_.num_classes));
      }
    } catch (const cv::Exception& e) {
      fail("grasp_head", std::string("OpenCV DNN cannot run it: ") + e.what());
    }
    cv::Mat context;
    try {
      context = InstanceContext(seg);
    } catch (const cv::Exception& e) {
      fail("instance_shared", std::string("OpenCV DNN cannot run it: ") + e.what());
    }
    if (m_.instance_split && (context.dims != 4 || context.size[0] != 1 ||
                              context.size[1] != m_.instance_shared_channels ||
                              context.size[2] != fh || context.size[3] != fw)) {
      fail("instance_shared", "instance_shared is " + ShapeText(context) + ", expected (1, " +
                                  std::to_string(m_.instance_shared_channels) + ", " +
                                  std::to_string(fh) + ", " + std::to_string(fw) + ")");
    }
    const std::string per_mask = m_.instance_split ? "instance_tail" : "instance_head";
    for (std::size_t worker = 0; worker < mask_heads_.size(); ++worker) {
      try {
        const cv::Mat logits = RunInstanceHead(
            worker, context, Blob({1, m_.coord_channels + m_.axis_channels, fh, fw}),
            Blob({1, m_.seg_channels, 1, 1}));
        if (logits.total() != static_cast<std::size_t>(fh) * static_cast<std::size_t>(fw)) {
          fail(per_mask, "mask_logits is " + ShapeText(logits) + ", expected " +
                             std::to_string(fh) + "x" + std::to_string(fw));
        }
      } catch (const cv::Exception& e) {
        fail(per_mask, std::string("OpenCV DNN cannot run it: ") + e.what());
      }
    }
  }

  /// Image blob 1 × 3 × H × W and input-size depth, as runtime.Pipeline.preprocess.
  std::pair<cv::Mat, cv::Mat> Preprocess(const RgbdFrame& frame) const {
    const cv::Size size(m_.input_width, m_.input_height);
    cv::Mat image;
    cv::resize(frame.bgr, image, size, 0, 0, cv::INTER_LINEAR);
    cv::Mat depth;
    cv::resize(frame.depth, depth, size, 0, 0, cv::INTER_NEAREST);
    cv::Mat blob = Blob({1, 3, m_.input_height, m_.input_width});
    const std::size_t plane = static_cast<std::size_t>(size.area());
    auto* out = blob.ptr<float>();
    for (int row = 0; row < size.height; ++row) {
      const auto* px = image.ptr<unsigned char>(row);
      for (int col = 0; col < size.width; ++col) {
        const std::size_t at = static_cast<std::size_t>(row) * size.width + col;
        for (std::size_t c = 0; c < 3; ++c) {
          const std::size_t source = m_.input_bgr ? c : 2 - c;
          const float x = static_cast<float>(px[3 * col + static_cast<int>(source)]) / 255.0f;
          out[c * plane + at] = (x - m_.mean[c]) / m_.std[c];
        }
      }
    }
    return {blob, depth};
  }

  /// RPN proposals (input pixels), as rpn.RegionProposals.proposals at test time.
  std::vector<Box> Proposals(const std::map<std::string, cv::Mat>& out) {
    std::vector<Box> boxes;
    std::vector<float> scores;
    const auto height = static_cast<float>(m_.input_height);
    const auto width = static_cast<float>(m_.input_width);
    for (std::size_t l = 0; l < m_.anchor_levels.size(); ++l) {
      const std::string lv = "p" + std::to_string(m_.anchor_levels[l]);
      const cv::Mat& logits = out.at("rpn_logits_" + lv);
      const cv::Mat& deltas = out.at("rpn_deltas_" + lv);
      const int a = logits.size[1];
      const int h = logits.size[2];
      const int w = logits.size[3];
      const std::vector<Box>& anchors = Anchors(l, h, w);
      // Flattened in anchor order (row, column, anchor).
      const int n = h * w * a;
      std::vector<float> flat(static_cast<std::size_t>(n));
      const auto* lg = logits.ptr<float>();
      for (int i = 0; i < h; ++i) {
        for (int j = 0; j < w; ++j) {
          for (int k = 0; k < a; ++k) {
            flat[(static_cast<std::size_t>(i) * w + j) * a + k] = lg[(k * h + i) * w + j];
          }
        }
      }
      const auto* dl = deltas.ptr<float>();
      std::vector<Box> level_boxes;
      std::vector<float> level_scores;
      for (int index : TopK(flat.data(), n, m_.rpn_pre_nms_top_n)) {
        const int k = index % a;
        const int cell = index / a;
        const int i = cell / w;
        const int j = cell % w;
        float d[4];
        for (int c = 0; c < 4; ++c) d[c] = dl[((4 * k + c) * h + i) * w + j];
        const Box box = ClipBox(
            DecodeBox(d, anchors[static_cast<std::size_t>(index)], m_.rpn_coding), height, width);
        if (!LargeEnough(box, m_.rpn_min_size)) continue;
        level_boxes.push_back(box);
        level_scores.push_back(1.0f / (1.0f + std::exp(-flat[static_cast<std::size_t>(index)])));
      }
      for (int keep : Nms(level_boxes, level_scores, m_.rpn_nms_iou)) {
        boxes.push_back(level_boxes[static_cast<std::size_t>(keep)]);
        scores.push_back(level_scores[static_cast<std::size_t>(keep)]);
      }
    }
    std::vector<int> order(boxes.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
      return scores[static_cast<std::size_t>(x)] > scores[static_cast<std::size_t>(y)];
    });
    order.resize(std::min(order.size(), static_cast<std::size_t>(m_.rpn_post_nms_top_n)));
    std::vector<Box> result;
    result.reserve(order.size());
    for (int i : order) result.push_back(boxes[static_cast<std::size_t>(i)]);
    return result;
  }

  const std::vector<Box>& Anchors(std::size_t level_index, int h, int w) {
    const auto key = std::make_tuple(level_index, h, w);
    auto it = anchors_.find(key);
    if (it == anchors_.end()) {
      it = anchors_
               .emplace(key, GridAnchors(m_.cell_anchors[level_index],
                                         m_.anchor_strides[level_index], h, w))
               .first;
    }
    return it->second;
  }

  /// Grasps of the head outputs for `proposals`, as roi_head.postprocess.
  std::vector<InputGrasp> Postprocess(const cv::Mat& class_logits, const cv::Mat& box_deltas,
                                      const std::vector<Box>& proposals) const {
    const int nc = m_.num_classes;
    const auto* logits = class_logits.ptr<float>();
    const auto* deltas = box_deltas.ptr<float>();
    std::vector<Box> boxes;
    std::vector<float> scores;
    std::vector<int> labels;
    std::vector<float> probs(static_cast<std::size_t>(nc));
    for (std::size_t n = 0; n < proposals.size(); ++n) {
      const float* lg = logits + n * static_cast<std::size_t>(nc);
      const float top = *std::max_element(lg, lg + nc);
      float sum = 0.0f;
      for (int c = 0; c < nc; ++c) {
        probs[static_cast<std::size_t>(c)] = std::exp(lg[c] - top);
        sum += probs[static_cast<std::size_t>(c)];
      }
      for (int c = 0; c < nc; ++c) {
        if (c == m_.invalid_class) continue;
        const float score = probs[static_cast<std::size_t>(c)] / sum;
        if (!(score > m_.score_threshold)) continue;
        const Box box = ClipBox(
            DecodeBox(deltas + (n * static_cast<std::size_t>(nc) + static_cast<std::size_t>(c)) * 4,
                      proposals[n], m_.roi_coding),
            static_cast<float>(m_.input_height), static_cast<float>(m_.input_width));
        if (!LargeEnough(box, m_.roi_min_size)) continue;
        boxes.push_back(box);
        scores.push_back(score);
        labels.push_back(c);
      }
    }
    std::vector<InputGrasp> grasps;
    for (int k : BatchedNms(boxes, scores, labels, m_.roi_nms_iou)) {
      if (static_cast<int>(grasps.size()) >= m_.detections_per_image) break;
      const auto i = static_cast<std::size_t>(k);
      grasps.push_back({boxes[i], scores[i], labels[i]});
    }
    return grasps;
  }

  /// The grasp rectangle of a box in camera pixels: corners mapped by the inverse of the resize
  /// (half-pixel centres), as data.transform_grasps.
  GraspRectangle ToCamera(const Box& box, double theta_deg, const cv::Size& camera) const {
    const double sx = static_cast<double>(m_.input_width) / camera.width;
    const double sy = static_cast<double>(m_.input_height) / camera.height;
    auto to_camera = [&](const cv::Point2d& p) {
      return cv::Point2d((p.x - (0.5 * sx - 0.5)) / sx, (p.y - (0.5 * sy - 0.5)) / sy);
    };
    const double x = (static_cast<double>(box.x1) + box.x2) / 2.0;
    const double y = (static_cast<double>(box.y1) + box.y2) / 2.0;
    const double w = static_cast<double>(box.x2) - box.x1;
    const double h = static_cast<double>(box.y2) - box.y1;
    const double t = Radians(theta_deg);
    const cv::Point2d u(std::cos(t), -std::sin(t));
    const cv::Point2d v(u.y, -u.x);
    const cv::Point2d c(x, y);
    const cv::Point2d p0 = to_camera(c - u * (w / 2) - v * (h / 2));
    const cv::Point2d p1 = to_camera(c + u * (w / 2) - v * (h / 2));
    const cv::Point2d p2 = to_camera(c + u * (w / 2) + v * (h / 2));
    const cv::Point2d p3 = to_camera(c - u * (w / 2) + v * (h / 2));
    const cv::Point2d centre = (p0 + p1 + p2 + p3) * 0.25;
    const cv::Point2d edge_w = p1 - p0;
    const cv::Point2d edge_h = p3 - p0;
    double theta = std::fmod(std::atan2(-edge_w.y, edge_w.x), CV_PI);
    if (theta < 0.0) theta += CV_PI;
    return {centre.x, centre.y, std::hypot(edge_w.x, edge_w.y), std::hypot(edge_h.x, edge_h.y),
            theta};
  }

  /// The instance mask (CV_8U 0/255, camera size) of the grasp centred at `p_input` (input pixels)
  /// whose jaws close along `theta` (rad; used by the axis maps); `context` is the frame's
  /// InstanceContext(seg). With a refiner, `refine` is the frame's RefineFrame and `grasp` the
  /// candidate in camera pixels; without, both are unused.
  cv::Mat Mask(std::size_t worker, const cv::Mat& seg, const cv::Mat& context,
               const cv::Mat& feature_depth, cv::Point2d p_input, double theta,
               const RgbdFrame& frame, const RefineFrame& refine, const GraspRectangle& grasp) {
    const cv::Size camera = frame.bgr.size();
    const int c = seg.size[1];
    const int fh = seg.size[2];
    const int fw = seg.size[3];
    const int row = std::clamp(static_cast<int>(std::floor(p_input.y / m_.seg_stride)), 0, fh - 1);
    const int col = std::clamp(static_cast<int>(std::floor(p_input.x / m_.seg_stride)), 0, fw - 1);
    cv::Mat descriptor = Blob({1, c, 1, 1});
    const auto* s = seg.ptr<float>();
    auto* d = descriptor.ptr<float>();
    const std::size_t plane = static_cast<std::size_t>(fh) * static_cast<std::size_t>(fw);
    for (int k = 0; k < c; ++k) {
      d[k] = s[static_cast<std::size_t>(k) * plane + static_cast<std::size_t>(row) * fw + col];
    }
    cv::Mat maps = CoordConvMaps(feature_depth, p_input, coordconv_);
    if (m_.axis_maps) {
      maps = ConcatChannels(
          maps, AxisMaps(feature_depth.size(), p_input, theta, m_.seg_stride, m_.axis_radius_px));
    }
    const cv::Mat logits = RunInstanceHead(worker, context, maps, descriptor);
    const cv::Mat logits_2d(fh, fw, CV_32F, const_cast<float*>(logits.ptr<float>()));
    cv::Mat up;
    cv::resize(logits_2d, up, camera, 0, 0, cv::INTER_LINEAR);
    if (refiner_) {
      return refiner_->Refine(worker, refine, up, {grasp.x, grasp.y, grasp.theta}, frame.bgr,
                              frame.depth);
    }
    return up > m_.mask_threshold_logit;
  }

  PipelineSettings settings_;
  ModelManifest m_;
  bool fast_convolution_ = false;
  cv::dnn::Net trunk_;
  cv::dnn::Net grasp_head_;
  cv::dnn::Net instance_shared_;  ///< empty unless the manifest splits the instance head
  /// The per-mask graph (instance_head or instance_tail), one copy per mask worker.
  std::vector<cv::dnn::Net> mask_heads_;
  std::optional<MaskRefiner> refiner_;  ///< where the manifest has a refiner section
  CoordConvParams coordconv_;
  std::map<std::tuple<std::size_t, int, int>, std::vector<Box>> anchors_;
};

DetectionResult Pipeline::Impl::Detect(const RgbdFrame& frame, const DetectOptions& options) {
  CheckFrame(frame);
  if (options.max_candidates < 1) {
    throw std::invalid_argument("max_candidates must be at least 1, got " +
                                std::to_string(options.max_candidates));
  }
  const cv::Rect image(0, 0, frame.bgr.cols, frame.bgr.rows);
  cv::Rect roi = image;
  if (options.roi.width < 0 || options.roi.height < 0) {
    throw std::invalid_argument("region of interest has a negative size");
  }
  if (!options.roi.empty()) {
    roi = options.roi & image;
    if (roi.empty()) {
      std::ostringstream os;
      os << "region of interest " << options.roi << " lies outside the " << SizeText(frame.bgr)
         << " image";
      throw std::invalid_argument(os.str());
    }
  }
  DetectionResult result;
  Clock::time_point t = Clock::now();
  const auto [blob, depth_input] = Preprocess(frame);
  result.timing.preprocess_ms = MsSince(t);

  t = Clock::now();
  const std::map<std::string, cv::Mat> out = RunTrunk(blob);
  result.timing.trunk_ms = MsSince(t);

  t = Clock::now();
  const std::vector<Box> proposals = Proposals(out);
  cv::Mat rois;
  if (!proposals.empty()) {
    std::map<int, cv::Mat> features;
    for (int level : m_.roi_levels) features[level] = out.at("p" + std::to_string(level));
    rois = MultiLevelRoiAlign(features, m_.fpn_stride, proposals, m_.roi_levels,
                              m_.roi_canonical_scale, m_.roi_canonical_level,
                              {m_.roi_output_size, m_.roi_sampling_ratio, m_.roi_aligned});
  }
  result.timing.proposals_ms = MsSince(t);

  t = Clock::now();
  std::vector<InputGrasp> grasps;
  if (!proposals.empty()) {
    const auto [cls, deltas] = RunGraspHead(rois);
    grasps = Postprocess(cls, deltas, proposals);
  }
  const cv::Size camera = frame.bgr.size();
  cv::Mat coarse_foreground;  // sem[1] - sem[0] at camera size
  {
    const cv::Mat& sem = out.at("sem_logits");
    const int fh = sem.size[2];
    const int fw = sem.size[3];
    const auto* s = sem.ptr<float>();
    const cv::Mat bg(fh, fw, CV_32F, const_cast<float*>(s));
    const cv::Mat fg(
        fh, fw, CV_32F,
        const_cast<float*>(s + static_cast<std::size_t>(fh) * static_cast<std::size_t>(fw)));
    cv::resize(fg - bg, coarse_foreground, camera, 0, 0, cv::INTER_LINEAR);
  }
  result.timing.grasp_head_ms = MsSince(t);
  const cv::Mat& seg = out.at("seg_features");
  RefineFrame refine_frame;
  cv::Mat foreground;  // CV_8U at camera size, non-zero on the logs
  if (refiner_ && refiner_->refines_foreground()) {
    // The refiner's maps now rather than with the first mask: the foreground needs them too.
    t = Clock::now();
    refine_frame = refiner_->Frame(blob, depth_input, seg);
    foreground = refiner_->Foreground(refine_frame, coarse_foreground, frame.bgr, frame.depth);
    result.timing.instance_ms += MsSince(t);
  } else {
    foreground = coarse_foreground > 0.0f;
  }
  result.foreground_fraction =
      static_cast<double>(cv::countNonZero(foreground)) / static_cast<double>(camera.area());

  if (m_.rerank && settings_.rerank_grasps && !grasps.empty()) {
    // The candidates in the order of the room beside their jaws (grasp_rerank.h); that is their
    // score. Stable, as Python's argsort(kind="stable").
    t = Clock::now();
    for (InputGrasp& g : grasps) {
      g.score = static_cast<float>(RerankScore(
          m_, ToCamera(g.box, m_.ClassToThetaDeg(g.label), camera), g.score, frame.depth));
    }
    std::stable_sort(grasps.begin(), grasps.end(),
                     [](const InputGrasp& a, const InputGrasp& b) { return a.score > b.score; });
    result.timing.grasp_head_ms += MsSince(t);
  }

  // The candidates whose masks may be computed: score order, centre inside the region of
  // interest, among the first max_masks_per_image grasps.
  std::vector<std::pair<std::size_t, Candidate>> todo;
  for (std::size_t i = 0; i < grasps.size() && static_cast<int>(i) < m_.max_masks_per_image; ++i) {
    const InputGrasp& g = grasps[i];
    Candidate candidate;
    candidate.rect = ToCamera(g.box, m_.ClassToThetaDeg(g.label), camera);
    if (!roi.contains(cv::Point(static_cast<int>(std::floor(candidate.rect.x)),
                                static_cast<int>(std::floor(candidate.rect.y))))) {
      continue;
    }
    candidate.score = g.score;
    candidate.angle_bin = g.label - 1;
    todo.emplace_back(i, std::move(candidate));
  }

  // Masks and checks, as many side by side as there are mask workers, until max_candidates
  // have passed. The candidates are the same, in the same order, as one at a time: a batch's
  // candidates after the last one needed are computed and dropped.
  cv::Mat feature_depth;
  cv::Mat instance_context;
  int passed = 0;
  for (std::size_t next = 0; next < todo.size() && passed < options.max_candidates;) {
    const std::size_t n = std::min(mask_heads_.size(), todo.size() - next);
    std::vector<cv::Mat> masks(n);
    std::vector<GraspAnalysis> analyses(n);
    t = Clock::now();
    if (feature_depth.empty()) {
      feature_depth =
          FeatureDepth(depth_input, m_.seg_stride, m_.coord_depth_min_m, m_.coord_depth_max_m);
      instance_context = InstanceContext(seg);
      if (refiner_ && refine_frame.fine.empty()) {
        refine_frame = refiner_->Frame(blob, depth_input, seg);
      }
    }
    SideBySide(n, [&](std::size_t k) {
      const InputGrasp& g = grasps[todo[next + k].first];
      const cv::Point2d p_input((static_cast<double>(g.box.x1) + g.box.x2) / 2.0,
                                (static_cast<double>(g.box.y1) + g.box.y2) / 2.0);
      masks[k] = Mask(k, seg, instance_context, feature_depth, p_input,
                      Radians(m_.ClassToThetaDeg(g.label)), frame, refine_frame,
                      todo[next + k].second.rect);
    });
    result.timing.instance_ms += MsSince(t);

    t = Clock::now();
    SideBySide(n, [&](std::size_t k) {
      analyses[k] = AnalyseGrasp(frame, foreground, todo[next + k].second.rect, masks[k], settings_,
                                 options.sanity_checks);
    });
    result.timing.checks_ms += MsSince(t);

    for (std::size_t k = 0; k < n && passed < options.max_candidates; ++k) {
      Candidate& candidate = todo[next + k].second;
      GraspAnalysis& a = analyses[k];
      candidate.checks = a.checks;
      candidate.passed = a.passed;
      candidate.rejection = std::move(a.rejection);
      candidate.p_WG = a.p_WG;
      candidate.yaw_W = a.yaw_W;
      candidate.diameter_m = a.diameter_m;
      candidate.opening_m = a.opening_m;
      candidate.p_W_centroid = a.p_W_centroid;
      if (options.return_masks) candidate.mask = std::move(masks[k]);
      if (candidate.passed) ++passed;
      result.candidates.push_back(std::move(candidate));
    }
    next += n;
  }
  // total_ms: Pipeline::Detect times the whole call, this frame's teardown included
  return result;
}

Pipeline::Pipeline(const std::filesystem::path& model_dir, const PipelineSettings& settings)
    : impl_(std::make_unique<Impl>(model_dir, settings)) {}

Pipeline::~Pipeline() = default;

DetectionResult Pipeline::Detect(const RgbdFrame& frame, const DetectOptions& options) {
  // The whole call is the pipeline's time: freeing the network's outputs when Impl::Detect
  // returns cost 0.03 ms a frame that was once counted as graspd's DDS overhead.
  const auto start = Clock::now();
  DetectionResult result = impl_->Detect(frame, options);
  result.timing.total_ms = MsSince(start);
  return result;
}

const std::string& Pipeline::model_id() const { return impl_->name(); }

bool Pipeline::fast_convolution() const { return impl_->fast_convolution(); }

bool Pipeline::refines_masks() const { return impl_->refines_masks(); }

}  // namespace cranepick::detection
