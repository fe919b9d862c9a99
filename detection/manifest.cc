#include "detection/manifest.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <sstream>

#include <nlohmann/json.hpp>

#include "detection/coordconv.h"

namespace cranepick::detection {
namespace {

using nlohmann::json;

/// Typed access to the manifest by dotted key path; every failure names file and key.
class Reader {
 public:
  Reader(const json& root, std::string file) : root_(root), file_(std::move(file)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& problem) const {
    throw ModelError(file_ + ": " + key + ": " + problem);
  }

  const json& At(const std::string& key) const {
    const json* node = &root_;
    std::size_t start = 0;
    while (true) {
      const std::size_t dot = key.find('.', start);
      const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
      if (!node->is_object() || !node->contains(part)) Fail(key, "missing");
      node = &(*node)[part];
      if (dot == std::string::npos) return *node;
      start = dot + 1;
    }
  }

  std::string String(const std::string& key) const {
    const json& v = At(key);
    if (!v.is_string()) Fail(key, "must be a string, got " + Describe(v));
    return v.get<std::string>();
  }

  /// Whether `key` (dotted path) is present.
  bool Has(const std::string& key) const {
    const json* node = &root_;
    std::size_t start = 0;
    while (true) {
      const std::size_t dot = key.find('.', start);
      const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
      if (!node->is_object() || !node->contains(part)) return false;
      node = &(*node)[part];
      if (dot == std::string::npos) return true;
      start = dot + 1;
    }
  }

  bool Bool(const std::string& key) const {
    const json& v = At(key);
    if (!v.is_boolean()) Fail(key, "must be true or false, got " + Describe(v));
    return v.get<bool>();
  }

  double Number(const std::string& key, double lo = -HUGE_VAL, double hi = HUGE_VAL) const {
    return CheckNumber(key, At(key), lo, hi);
  }

  int Integer(const std::string& key, int lo, int hi) const {
    return CheckInteger(key, At(key), lo, hi);
  }

  std::vector<double> Numbers(const std::string& key, std::size_t n, double lo = -HUGE_VAL,
                              double hi = HUGE_VAL) const {
    const json& v = At(key);
    if (!v.is_array() || (n != 0 && v.size() != n)) {
      Fail(key, "must be a list of " + (n ? std::to_string(n) : std::string("some")) +
                    " numbers, got " + Describe(v));
    }
    std::vector<double> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      out.push_back(CheckNumber(key + "[" + std::to_string(i) + "]", v[i], lo, hi));
    }
    return out;
  }

  std::vector<int> Integers(const std::string& key, std::size_t n, int lo, int hi) const {
    const json& v = At(key);
    if (!v.is_array() || v.empty() || (n != 0 && v.size() != n)) {
      Fail(key, "must be a non-empty list of " + (n ? std::to_string(n) + " " : std::string()) +
                    "integers, got " + Describe(v));
    }
    std::vector<int> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      out.push_back(CheckInteger(key + "[" + std::to_string(i) + "]", v[i], lo, hi));
    }
    return out;
  }

  std::vector<std::string> Strings(const std::string& key) const {
    const json& v = At(key);
    if (!v.is_array() || v.empty()) Fail(key, "must be a non-empty list of names");
    std::vector<std::string> out;
    for (const json& s : v) {
      if (!s.is_string()) Fail(key, "must hold names (strings), got " + Describe(s));
      out.push_back(s.get<std::string>());
    }
    return out;
  }

 private:
  static std::string Describe(const json& v) {
    std::string text = v.dump();
    if (text.size() > 60) text = text.substr(0, 57) + "...";
    return text;
  }

  double CheckNumber(const std::string& key, const json& v, double lo, double hi) const {
    if (!v.is_number()) Fail(key, "must be a number, got " + Describe(v));
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      std::ostringstream os;
      os << x << " is outside [" << lo << ", " << hi << "]";
      Fail(key, os.str());
    }
    return x;
  }

  int CheckInteger(const std::string& key, const json& v, int lo, int hi) const {
    if (!v.is_number_integer()) Fail(key, "must be an integer, got " + Describe(v));
    const auto x = v.get<long long>();
    if (x < lo || x > hi) {
      Fail(key, std::to_string(x) + " is outside [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
    }
    return static_cast<int>(x);
  }

  const json& root_;
  std::string file_;
};

constexpr int kMaxPixels = 1 << 16;

/// The refiner's raw point features: colour (3), relative depth, has depth, across, along.
constexpr int kRefineRawChannels = 7;
/// The foreground head's raw point features: colour (3), normalised depth, has depth.
constexpr int kRefineFgRawChannels = 5;

/// The graphs this runtime knows under `graphs`; any other is refused, not ignored.
constexpr const char* kGraphs[] = {"trunk", "grasp_head", "instance_head", "instance_shared",
                                   "instance_tail"};

BoxCoding ReadCoding(const Reader& r, const std::string& section) {
  BoxCoding coding;
  const std::vector<double> w = r.Numbers(section + ".box_weights", 4, 1e-9);
  for (std::size_t i = 0; i < 4; ++i) coding.weights[i] = static_cast<float>(w[i]);
  coding.delta_clamp = static_cast<float>(r.Number(section + ".delta_clamp", 0.0, 50.0));
  return coding;
}

std::vector<int> Shape(const Reader& r, const std::string& key) {
  return r.Integers(key, 4, -1, kMaxPixels);
}

/// The manifest's sections, read in order into one ModelManifest; each step checks its section
/// against those read before it (strides against fpn.levels, shapes against the input size).
class ManifestParser {
 public:
  ManifestParser(const Reader& r, ModelManifest& m) : r_(r), m_(m) {}

  void Input() {
    m_.name = r_.String("name");
    m_.input_width = r_.Integer("input.width", 1, kMaxPixels);
    m_.input_height = r_.Integer("input.height", 1, kMaxPixels);
    const std::string order = r_.String("input.channel_order");
    if (order != "BGR" && order != "RGB")
      r_.Fail("input.channel_order", "must be BGR or RGB, got " + order);
    m_.input_bgr = order == "BGR";
    if (r_.String("input.layout") != "NCHW") r_.Fail("input.layout", "only NCHW is understood");
    const std::vector<double> mean = r_.Numbers("input.mean", 3, -10.0, 10.0);
    const std::vector<double> std = r_.Numbers("input.std", 3, 1e-6, 10.0);
    for (std::size_t c = 0; c < 3; ++c) {
      m_.mean[c] = static_cast<float>(mean[c]);
      m_.std[c] = static_cast<float>(std[c]);
    }
  }

  /// Which graphs there are (the instance head whole or split in two) and the trunk's input.
  void Graphs() {
    const json& graphs = r_.At("graphs");
    if (!graphs.is_object()) r_.Fail("graphs", "must be an object of graphs");
    for (const auto& [graph, entry] : graphs.items()) {
      if (std::find(std::begin(kGraphs), std::end(kGraphs), graph) == std::end(kGraphs)) {
        r_.Fail("graphs." + graph,
                "unknown graph (this runtime runs trunk, grasp_head and either instance_head or "
                "instance_shared with instance_tail)");
      }
    }
    m_.instance_split = r_.Has("graphs.instance_shared") || r_.Has("graphs.instance_tail");
    if (m_.instance_split) {
      for (const char* part : {"instance_shared", "instance_tail"}) {
        if (!r_.Has(std::string("graphs.") + part)) {
          r_.Fail(std::string("graphs.") + part,
                  "missing (the instance head split needs instance_shared and instance_tail)");
        }
      }
    }
    instance_graph_ =
        std::string("graphs.") + (m_.instance_split ? "instance_tail" : "instance_head");
    m_.instance_context_input = m_.instance_split ? "instance_shared" : "seg_features";
    m_.trunk_file = r_.String("graphs.trunk.file");
    m_.grasp_head_file = r_.String("graphs.grasp_head.file");
    m_.instance_head_file = r_.String(instance_graph_ + ".file");
    if (m_.instance_split) m_.instance_shared_file = r_.String("graphs.instance_shared.file");
    const json& trunk_inputs = r_.At("graphs.trunk.inputs");
    if (!trunk_inputs.is_object() || trunk_inputs.size() != 1) {
      r_.Fail("graphs.trunk.inputs", "must name exactly one input");
    }
    m_.trunk_input = trunk_inputs.begin().key();
    const std::vector<int> image_shape = Shape(r_, "graphs.trunk.inputs." + m_.trunk_input);
    if (image_shape[1] != 3 || image_shape[2] != m_.input_height ||
        image_shape[3] != m_.input_width) {
      r_.Fail("graphs.trunk.inputs." + m_.trunk_input,
              "does not match input.width/height and 3 channels");
    }
    m_.trunk_outputs = r_.Strings("graphs.trunk.outputs");
  }

  void FpnAndAnchors() {
    const std::vector<int> fpn_levels = r_.Integers("fpn.levels", 0, 0, 16);
    const std::vector<int> fpn_strides = r_.Integers("fpn.strides", fpn_levels.size(), 1, 4096);
    for (std::size_t i = 0; i < fpn_levels.size(); ++i) {
      m_.fpn_stride[fpn_levels[i]] = fpn_strides[i];
    }
    m_.anchor_levels = r_.Integers("anchors.levels", 0, 0, 16);
    m_.anchor_strides = r_.Integers("anchors.strides", m_.anchor_levels.size(), 1, 4096);
    std::size_t anchors_per_cell = 0;
    for (std::size_t i = 0; i < m_.anchor_levels.size(); ++i) {
      const int level = m_.anchor_levels[i];
      const std::string lv = "p" + std::to_string(level);
      if (StrideOf("anchors.levels", level) != m_.anchor_strides[i]) {
        r_.Fail("anchors.strides", "stride of " + lv + " differs from fpn.strides");
      }
      const std::string key = "anchors.cell_anchors." + lv;
      std::vector<Box> cell = CellAnchors(key);
      if (anchors_per_cell != 0 && cell.size() != anchors_per_cell) {
        r_.Fail(key, "every level must have the same number of anchors per cell");
      }
      anchors_per_cell = cell.size();
      m_.cell_anchors.push_back(std::move(cell));
      NeedOutput("rpn_logits_" + lv);
      NeedOutput("rpn_deltas_" + lv);
    }
  }

  void Rpn() {
    m_.rpn_coding = ReadCoding(r_, "rpn");
    m_.rpn_pre_nms_top_n = r_.Integer("rpn.pre_nms_top_n", 1, 1 << 20);
    m_.rpn_post_nms_top_n = r_.Integer("rpn.post_nms_top_n", 1, 1 << 20);
    m_.rpn_nms_iou = static_cast<float>(r_.Number("rpn.nms_iou", 0.0, 1.0));
    m_.rpn_min_size = static_cast<float>(r_.Number("rpn.min_size", 0.0, kMaxPixels));
  }

  /// The ROI head and its angle classes (one class per angle bin, plus the invalid class).
  void RoiAndAngles() {
    m_.roi_levels = r_.Integers("roi.levels", 0, 0, 16);
    for (int level : m_.roi_levels) {
      StrideOf("roi.levels", level);
      NeedOutput("p" + std::to_string(level));
    }
    m_.roi_output_size = r_.Integer("roi.output_size", 1, 64);
    m_.roi_sampling_ratio = r_.Integer("roi.sampling_ratio", 0, 64);
    m_.roi_aligned = r_.Bool("roi.aligned");
    m_.roi_canonical_scale = static_cast<float>(r_.Number("roi.canonical_scale", 1e-6));
    m_.roi_canonical_level = r_.Integer("roi.canonical_level", 0, 16);
    m_.roi_coding = ReadCoding(r_, "roi");
    m_.num_classes = r_.Integer("roi.num_classes", 2, 1000);
    m_.invalid_class = r_.Integer("roi.invalid_class", 0, 0);
    m_.score_threshold = static_cast<float>(r_.Number("roi.score_threshold", 0.0, 1.0));
    m_.roi_nms_iou = static_cast<float>(r_.Number("roi.nms_iou", 0.0, 1.0));
    m_.detections_per_image = r_.Integer("roi.detections_per_image", 1, 1 << 20);
    m_.roi_min_size = static_cast<float>(r_.Number("roi.min_size", 0.0, kMaxPixels));

    m_.num_bins = r_.Integer("angles.num_bins", 1, 1000);
    m_.bin_deg = r_.Number("angles.bin_deg", 1e-6, 180.0);
    if (m_.num_bins != m_.num_classes - 1) {
      r_.Fail("angles.num_bins",
              "must be roi.num_classes - 1 (" + std::to_string(m_.num_classes - 1) + ")");
    }
    if (std::abs(m_.num_bins * m_.bin_deg - 180.0) > 1e-6) {
      r_.Fail("angles.bin_deg", "num_bins * bin_deg must be 180");
    }
  }

  /// The segmentation features and the grasp head's ROI input.
  void SegmentationAndGraspHead() {
    m_.seg_stride = r_.Integer("segmentation.stride", 1, 64);
    m_.seg_channels = r_.Integer("segmentation.channels", 1, 1 << 16);
    NeedOutput("seg_features");
    NeedOutput("sem_logits");
    NeedNames("graphs.grasp_head.outputs", {"class_logits", "box_deltas"});
    NeedNames(instance_graph_ + ".outputs", {"mask_logits"});
    const std::string roi_key = "graphs.grasp_head.inputs.roi_features";
    const std::vector<int> roi_shape = Shape(r_, roi_key);
    m_.roi_channels = roi_shape[1];
    if (roi_shape[2] != m_.roi_output_size || roi_shape[3] != m_.roi_output_size) {
      r_.Fail(roi_key, "spatial size differs from roi.output_size");
    }
    if (m_.roi_channels < 1) r_.Fail(roi_key, "needs a channel count");
  }

  /// The instance head's point-proposal maps: CoordConv (with its depth prior) and axis maps.
  void InstanceMaps() {
    m_.coordconv_variant = r_.String("instance.coordconv.variant");
    const int known_channels = CoordConvChannels(m_.coordconv_variant);
    if (known_channels < 0) {
      r_.Fail("instance.coordconv.variant",
              "unknown CoordConv variant '" + m_.coordconv_variant + "'");
    }
    m_.coord_channels = r_.Integer("instance.coordconv.channels", 0, 64);
    if (m_.coord_channels != known_channels) {
      r_.Fail("instance.coordconv.channels", "variant " + m_.coordconv_variant + " has " +
                                                 std::to_string(known_channels) + " channels");
    }
    m_.coord_radius_px = r_.Number("instance.coordconv.radius_px", 1e-6);
    m_.coord_alpha = r_.Number("instance.coordconv.alpha");
    m_.coord_beta = r_.Number("instance.coordconv.beta");
    m_.coord_depth_min_m = r_.Number("instance.coordconv.depth_min_m", 0.0);
    m_.coord_depth_max_m = r_.Number("instance.coordconv.depth_max_m", 0.0);
    if (!(m_.coord_depth_max_m > m_.coord_depth_min_m)) {
      r_.Fail("instance.coordconv.depth_max_m", "must exceed depth_min_m");
    }
    m_.coord_focal_px = r_.Number("instance.coordconv.focal_px", 1e-6);
    m_.coord_stride = r_.Integer("instance.coordconv.stride", 1, 64);
    if (m_.coord_stride != m_.seg_stride) {
      r_.Fail("instance.coordconv.stride", "must equal segmentation.stride");
    }
    if (m_.input_width % m_.seg_stride != 0 || m_.input_height % m_.seg_stride != 0) {
      r_.Fail("segmentation.stride", "input size is not a multiple of it");
    }
    if (r_.Has("instance.axis_maps")) {
      m_.axis_maps = r_.Bool("instance.axis_maps.enabled");
      if (m_.axis_maps) {
        m_.axis_channels = r_.Integer("instance.axis_maps.channels", kAxisChannels, kAxisChannels);
        m_.axis_radius_px = r_.Number("instance.axis_maps.radius_px", 1e-6);
        if (r_.Integer("instance.axis_maps.stride", 1, 64) != m_.seg_stride) {
          r_.Fail("instance.axis_maps.stride", "must equal segmentation.stride");
        }
      }
    }
    m_.mask_threshold_logit = static_cast<float>(r_.Number("instance.mask_threshold_logit"));
    m_.max_masks_per_image = r_.Integer("instance.max_masks_per_image", 1, 1 << 20);
  }

  /// The instance graphs' inputs: feature maps at the segmentation stride, the descriptor, and
  /// the maps of InstanceMaps.
  void InstanceGraphs() {
    const std::string& ig = instance_graph_;
    m_.instance_batch = r_.Integer(ig + ".batch", -1, 1 << 16);
    if (m_.instance_batch == 0) r_.Fail(ig + ".batch", "must be -1 (any) or at least 1");
    if (m_.instance_split) {
      const std::string sg = "graphs.instance_shared";
      NeedMap(sg + ".inputs.seg_features", m_.seg_channels, "segmentation.channels");
      NeedNames(sg + ".outputs", {"instance_shared"});
      const std::vector<int> shared_shape = Shape(r_, sg + ".output_shapes.instance_shared");
      if (shared_shape[1] < 1) {
        r_.Fail(sg + ".output_shapes.instance_shared", "needs a channel count");
      }
      m_.instance_shared_channels = shared_shape[1];
      NeedMap(ig + ".inputs.instance_shared", m_.instance_shared_channels,
              sg + ".output_shapes.instance_shared");
    } else {
      NeedMap(ig + ".inputs.seg_features", m_.seg_channels, "segmentation.channels");
    }
    const std::vector<int> desc_shape = Shape(r_, ig + ".inputs.descriptor");
    if (desc_shape[1] != m_.seg_channels) {
      r_.Fail(ig + ".inputs.descriptor", "channels differ from segmentation.channels");
    }
    if (m_.coord_channels + m_.axis_channels > 0) {
      NeedMap(ig + ".inputs.coord_maps", m_.coord_channels + m_.axis_channels,
              "instance.coordconv.channels plus instance.axis_maps.channels");
    }
  }

  /// The optional mask refiner: its two graphs' shapes against the input size and the trunk's
  /// segmentation features, and the settings of the points' features.
  void Refiner() {
    if (!r_.Has("refiner")) return;
    if (!r_.At("refiner").is_object()) r_.Fail("refiner", "must be an object");
    m_.refiner = true;
    const int h = m_.input_height;
    const int w = m_.input_width;
    if (h % 2 != 0 || w % 2 != 0) r_.Fail("refiner", "needs an even input size");
    m_.refine_features_file = r_.String("refiner.features.file");
    m_.refine_points_file = r_.String("refiner.points.file");
    const auto need_shape = [&](const std::string& key, int channels, int rows, int cols,
                                const std::string& what) {
      const std::vector<int> shape = Shape(r_, key);
      if (shape[0] != 1 || (channels > 0 && shape[1] != channels) || shape[2] != rows ||
          shape[3] != cols) {
        r_.Fail(key, "must be (1, " + (channels > 0 ? std::to_string(channels) : "C") + ", " +
                         std::to_string(rows) + ", " + std::to_string(cols) + "): " + what);
      }
      return shape[1];
    };
    const std::string in = "refiner.features.inputs.";
    need_shape(in + "image", 3, h, w, "the trunk's image blob");
    need_shape(in + "depth", 2, h, w, "normalised depth and has-depth at the input size");
    need_shape(in + "seg_features", m_.seg_channels, h / m_.seg_stride, w / m_.seg_stride,
               "the trunk's seg_features");
    NeedNames("refiner.features.outputs", {"fine", "context"});
    const std::string out = "refiner.features.output_shapes.";
    m_.refine_fine_channels = need_shape(out + "fine", 0, h / 2, w / 2, "stride 2");
    m_.refine_context_channels =
        need_shape(out + "context", 0, h / m_.seg_stride, w / m_.seg_stride, "segmentation stride");
    if (m_.refine_fine_channels < 1 || m_.refine_context_channels < 1) {
      r_.Fail(out + "fine", "fine and context need at least one channel each");
    }
    m_.refine_point_channels =
        1 + 2 * m_.refine_fine_channels + 2 * m_.refine_context_channels + kRefineRawChannels;
    NeedPointGraph("refiner.points", m_.refine_point_channels,
                   "1 + 2 fine + 2 context + " + std::to_string(kRefineRawChannels));
    m_.refine_band_px = r_.Integer("refiner.band_px", 0, 64);
    m_.refine_depth_min_m = r_.Number("refiner.depth_min_m", 0.0, 100.0);
    m_.refine_depth_max_m = r_.Number("refiner.depth_max_m", 0.0, 100.0);
    if (!(m_.refine_depth_max_m > m_.refine_depth_min_m)) {
      r_.Fail("refiner.depth_max_m", "must exceed refiner.depth_min_m");
    }
    m_.refine_radius_px = r_.Number("refiner.radius_px", 1e-6);
    m_.refine_centre_half_px = r_.Integer("refiner.centre_depth_half_px", 0, 64);
    if (r_.Has("refiner.max_abs_logit")) {
      m_.refine_max_abs_logit = r_.Number("refiner.max_abs_logit", 0.0, 1000.0);
    }
    if (r_.Has("refiner.foreground")) ForegroundHead();
  }

  /// The optional grasp re-ranking: its features' settings and one weight a feature.
  void Rerank() {
    if (!r_.Has("rerank")) return;
    if (!r_.At("rerank").is_object()) r_.Fail("rerank", "must be an object");
    m_.rerank = true;
    m_.rerank_jaw_offsets = r_.Numbers("rerank.features.jaw_offsets", 0, 0.0, 5.0);
    if (m_.rerank_jaw_offsets.empty()) r_.Fail("rerank.features.jaw_offsets", "needs an offset");
    m_.rerank_along = r_.Numbers("rerank.features.along", 0, -2.0, 2.0);
    if (m_.rerank_along.empty()) r_.Fail("rerank.features.along", "needs a point");
    m_.rerank_window_half_px = r_.Integer("rerank.features.window_half_px", 0, 16);
    m_.rerank_clip_m = r_.Number("rerank.features.clip_m", 1e-6, 10.0);
    const std::size_t n = 2 + 2 * m_.rerank_jaw_offsets.size();
    m_.rerank_weights = r_.Numbers("rerank.weights", n);
    m_.rerank_bias = r_.Number("rerank.bias");
  }

  /// A point graph's section: point_features (1, channels, -1, 1), any number of points, and one
  /// output, logit_delta; `what` says what the channels are.
  void NeedPointGraph(const std::string& section, int channels, const std::string& what) const {
    const std::string key = section + ".inputs.point_features";
    const std::vector<int> shape = Shape(r_, key);
    if (shape[0] != 1 || shape[1] != channels || shape[2] != -1 || shape[3] != 1) {
      r_.Fail(key, "must be (1, " + std::to_string(channels) + ", -1, 1): " + what +
                       " channels, any number of points");
    }
    NeedNames(section + ".outputs", {"logit_delta"});
  }

  /// The refiner's optional foreground head: its graph's point features against the maps.
  void ForegroundHead() {
    if (!r_.At("refiner.foreground").is_object())
      r_.Fail("refiner.foreground", "must be an object");
    m_.refine_foreground = true;
    m_.refine_foreground_file = r_.String("refiner.foreground.file");
    m_.refine_fg_point_channels =
        1 + m_.refine_fine_channels + m_.refine_context_channels + kRefineFgRawChannels;
    NeedPointGraph("refiner.foreground", m_.refine_fg_point_channels,
                   "1 + fine + context + " + std::to_string(kRefineFgRawChannels));
    // 0 would decide no point again: a head that does nothing is a manifest error, not a setting.
    m_.refine_fg_max_abs_logit = r_.Number("refiner.foreground.max_abs_logit", 1e-6, 1000.0);
  }

 private:
  int StrideOf(const std::string& key, int level) const {
    const auto it = m_.fpn_stride.find(level);
    if (it == m_.fpn_stride.end()) {
      r_.Fail(key, "level " + std::to_string(level) + " is not in fpn.levels");
    }
    return it->second;
  }

  void NeedOutput(const std::string& name) const {
    for (const std::string& o : m_.trunk_outputs) {
      if (o == name) return;
    }
    r_.Fail("graphs.trunk.outputs", "lacks '" + name + "'");
  }

  void NeedNames(const std::string& key, std::initializer_list<const char*> names) const {
    const std::vector<std::string> have = r_.Strings(key);
    for (const char* name : names) {
      if (std::find(have.begin(), have.end(), name) == have.end()) {
        r_.Fail(key, std::string("lacks '") + name + "'");
      }
    }
  }

  /// A feature-map input of `channels` channels at the input size over segmentation.stride (or
  /// of any size, -1).
  void NeedMap(const std::string& key, int channels, const std::string& of) const {
    const int fh = m_.input_height / m_.seg_stride;
    const int fw = m_.input_width / m_.seg_stride;
    const std::vector<int> shape = Shape(r_, key);
    if (shape[1] != channels) r_.Fail(key, "channels differ from " + of);
    if ((shape[2] != fh && shape[2] != -1) || (shape[3] != fw && shape[3] != -1)) {
      r_.Fail(key, "is not " + std::to_string(fh) + "x" + std::to_string(fw) +
                       " (the input size over segmentation.stride)");
    }
  }

  std::vector<Box> CellAnchors(const std::string& key) const {
    const json& rows = r_.At(key);
    if (!rows.is_array() || rows.empty()) r_.Fail(key, "must be a non-empty list of boxes");
    std::vector<Box> cell;
    for (std::size_t a = 0; a < rows.size(); ++a) {
      const json& row = rows[a];
      const std::string row_key = key + "[" + std::to_string(a) + "]";
      if (!row.is_array() || row.size() != 4) r_.Fail(row_key, "must be a box of 4 numbers");
      std::array<float, 4> v{};
      for (std::size_t k = 0; k < 4; ++k) {
        if (!row[k].is_number()) r_.Fail(row_key, "must be a box of 4 numbers");
        v[k] = row[k].get<float>();
      }
      if (!(v[2] > v[0] && v[3] > v[1])) r_.Fail(row_key, "is not a box with x2 > x1 and y2 > y1");
      cell.push_back({v[0], v[1], v[2], v[3]});
    }
    return cell;
  }

  const Reader& r_;
  ModelManifest& m_;
  std::string instance_graph_;  ///< "graphs.instance_head", or "graphs.instance_tail" when split
};

}  // namespace

ModelManifest ParseManifest(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number beyond a double (1E400): both unreadable JSON.
    throw ModelError(source + ": not valid JSON: " + e.what());
  }
  const Reader r(root, source);
  if (!root.is_object()) throw ModelError(source + ": not a JSON object");
  const std::string format = r.String("format");
  if (format != kManifestFormat) {
    r.Fail("format", "unknown manifest format '" + format + "' (this runtime reads '" +
                         kManifestFormat + "')");
  }
  ModelManifest m;
  m.file = source;
  ManifestParser parse(r, m);
  parse.Input();
  parse.Graphs();
  parse.FpnAndAnchors();
  parse.Rpn();
  parse.RoiAndAngles();
  parse.SegmentationAndGraspHead();
  parse.InstanceMaps();
  parse.InstanceGraphs();
  parse.Refiner();
  parse.Rerank();
  return m;
}

ModelManifest LoadManifest(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw ModelError(file.string() + ": cannot read the model manifest");
  std::stringstream text;
  text << in.rdbuf();
  return ParseManifest(text.str(), file.string());
}

}  // namespace cranepick::detection
