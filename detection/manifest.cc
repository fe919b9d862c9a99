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

}  // namespace

ModelManifest ParseManifest(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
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
  m.name = r.String("name");

  m.input_width = r.Integer("input.width", 1, kMaxPixels);
  m.input_height = r.Integer("input.height", 1, kMaxPixels);
  const std::string order = r.String("input.channel_order");
  if (order != "BGR" && order != "RGB")
    r.Fail("input.channel_order", "must be BGR or RGB, got " + order);
  m.input_bgr = order == "BGR";
  if (r.String("input.layout") != "NCHW") r.Fail("input.layout", "only NCHW is understood");
  const std::vector<double> mean = r.Numbers("input.mean", 3, -10.0, 10.0);
  const std::vector<double> std = r.Numbers("input.std", 3, 1e-6, 10.0);
  for (std::size_t c = 0; c < 3; ++c) {
    m.mean[c] = static_cast<float>(mean[c]);
    m.std[c] = static_cast<float>(std[c]);
  }

  const json& graphs = r.At("graphs");
  if (!graphs.is_object()) r.Fail("graphs", "must be an object of graphs");
  for (const auto& [graph, entry] : graphs.items()) {
    if (std::find(std::begin(kGraphs), std::end(kGraphs), graph) == std::end(kGraphs)) {
      r.Fail("graphs." + graph,
             "unknown graph (this runtime runs trunk, grasp_head and either instance_head or "
             "instance_shared with instance_tail)");
    }
  }
  m.instance_split = r.Has("graphs.instance_shared") || r.Has("graphs.instance_tail");
  if (m.instance_split) {
    for (const char* part : {"instance_shared", "instance_tail"}) {
      if (!r.Has(std::string("graphs.") + part)) {
        r.Fail(std::string("graphs.") + part,
               "missing (the instance head split needs instance_shared and instance_tail)");
      }
    }
  }
  const std::string instance_graph = m.instance_split ? "instance_tail" : "instance_head";
  m.instance_context_input = m.instance_split ? "instance_shared" : "seg_features";
  m.trunk_file = r.String("graphs.trunk.file");
  m.grasp_head_file = r.String("graphs.grasp_head.file");
  m.instance_head_file = r.String("graphs." + instance_graph + ".file");
  if (m.instance_split) m.instance_shared_file = r.String("graphs.instance_shared.file");
  const json& trunk_inputs = r.At("graphs.trunk.inputs");
  if (!trunk_inputs.is_object() || trunk_inputs.size() != 1) {
    r.Fail("graphs.trunk.inputs", "must name exactly one input");
  }
  m.trunk_input = trunk_inputs.begin().key();
  const std::vector<int> image_shape = Shape(r, "graphs.trunk.inputs." + m.trunk_input);
  if (image_shape[1] != 3 || image_shape[2] != m.input_height || image_shape[3] != m.input_width) {
    r.Fail("graphs.trunk.inputs." + m.trunk_input,
           "does not match input.width/height and 3 channels");
  }
  m.trunk_outputs = r.Strings("graphs.trunk.outputs");

  const std::vector<int> fpn_levels = r.Integers("fpn.levels", 0, 0, 16);
  const std::vector<int> fpn_strides = r.Integers("fpn.strides", fpn_levels.size(), 1, 4096);
  for (std::size_t i = 0; i < fpn_levels.size(); ++i) m.fpn_stride[fpn_levels[i]] = fpn_strides[i];
  auto stride_of = [&](const std::string& key, int level) {
    const auto it = m.fpn_stride.find(level);
    if (it == m.fpn_stride.end())
      r.Fail(key, "level " + std::to_string(level) + " is not in fpn.levels");
    return it->second;
  };
  auto need_output = [&](const std::string& name) {
    for (const std::string& o : m.trunk_outputs) {
      if (o == name) return;
    }
    r.Fail("graphs.trunk.outputs", "lacks '" + name + "'");
  };

  m.anchor_levels = r.Integers("anchors.levels", 0, 0, 16);
  m.anchor_strides = r.Integers("anchors.strides", m.anchor_levels.size(), 1, 4096);
  std::size_t anchors_per_cell = 0;
  for (std::size_t i = 0; i < m.anchor_levels.size(); ++i) {
    const int level = m.anchor_levels[i];
    const std::string lv = "p" + std::to_string(level);
    if (stride_of("anchors.levels", level) != m.anchor_strides[i]) {
      r.Fail("anchors.strides", "stride of " + lv + " differs from fpn.strides");
    }
    const std::string key = "anchors.cell_anchors." + lv;
    const json& rows = r.At(key);
    if (!rows.is_array() || rows.empty()) r.Fail(key, "must be a non-empty list of boxes");
    if (anchors_per_cell != 0 && rows.size() != anchors_per_cell) {
      r.Fail(key, "every level must have the same number of anchors per cell");
    }
    anchors_per_cell = rows.size();
    std::vector<Box> cell;
    for (std::size_t a = 0; a < rows.size(); ++a) {
      const json& row = rows[a];
      const std::string row_key = key + "[" + std::to_string(a) + "]";
      if (!row.is_array() || row.size() != 4) r.Fail(row_key, "must be a box of 4 numbers");
      std::array<float, 4> v{};
      for (std::size_t k = 0; k < 4; ++k) {
        if (!row[k].is_number()) r.Fail(row_key, "must be a box of 4 numbers");
        v[k] = row[k].get<float>();
      }
      if (!(v[2] > v[0] && v[3] > v[1])) r.Fail(row_key, "is not a box with x2 > x1 and y2 > y1");
      cell.push_back({v[0], v[1], v[2], v[3]});
    }
    m.cell_anchors.push_back(std::move(cell));
    need_output("rpn_logits_" + lv);
    need_output("rpn_deltas_" + lv);
  }

  m.rpn_coding = ReadCoding(r, "rpn");
  m.rpn_pre_nms_top_n = r.Integer("rpn.pre_nms_top_n", 1, 1 << 20);
  m.rpn_post_nms_top_n = r.Integer("rpn.post_nms_top_n", 1, 1 << 20);
  m.rpn_nms_iou = static_cast<float>(r.Number("rpn.nms_iou", 0.0, 1.0));
  m.rpn_min_size = static_cast<float>(r.Number("rpn.min_size", 0.0, kMaxPixels));

  m.roi_levels = r.Integers("roi.levels", 0, 0, 16);
  for (int level : m.roi_levels) {
    stride_of("roi.levels", level);
    need_output("p" + std::to_string(level));
  }
  m.roi_output_size = r.Integer("roi.output_size", 1, 64);
  m.roi_sampling_ratio = r.Integer("roi.sampling_ratio", 0, 64);
  m.roi_aligned = r.Bool("roi.aligned");
  m.roi_canonical_scale = static_cast<float>(r.Number("roi.canonical_scale", 1e-6));
  m.roi_canonical_level = r.Integer("roi.canonical_level", 0, 16);
  m.roi_coding = ReadCoding(r, "roi");
  m.num_classes = r.Integer("roi.num_classes", 2, 1000);
  m.invalid_class = r.Integer("roi.invalid_class", 0, 0);
  m.score_threshold = static_cast<float>(r.Number("roi.score_threshold", 0.0, 1.0));
  m.roi_nms_iou = static_cast<float>(r.Number("roi.nms_iou", 0.0, 1.0));
  m.detections_per_image = r.Integer("roi.detections_per_image", 1, 1 << 20);
  m.roi_min_size = static_cast<float>(r.Number("roi.min_size", 0.0, kMaxPixels));

  m.num_bins = r.Integer("angles.num_bins", 1, 1000);
  m.bin_deg = r.Number("angles.bin_deg", 1e-6, 180.0);
  if (m.num_bins != m.num_classes - 1) {
    r.Fail("angles.num_bins",
           "must be roi.num_classes - 1 (" + std::to_string(m.num_classes - 1) + ")");
  }
  if (std::abs(m.num_bins * m.bin_deg - 180.0) > 1e-6) {
    r.Fail("angles.bin_deg", "num_bins * bin_deg must be 180");
  }

  m.seg_stride = r.Integer("segmentation.stride", 1, 64);
  m.seg_channels = r.Integer("segmentation.channels", 1, 1 << 16);
  need_output("seg_features");
  need_output("sem_logits");

  auto need_names = [&](const std::string& key, std::initializer_list<const char*> names) {
    const std::vector<std::string> have = r.Strings(key);
    for (const char* name : names) {
      if (std::find(have.begin(), have.end(), name) == have.end()) {
        r.Fail(key, std::string("lacks '") + name + "'");
      }
    }
  };
  need_names("graphs.grasp_head.outputs", {"class_logits", "box_deltas"});
  need_names("graphs." + instance_graph + ".outputs", {"mask_logits"});
  const std::vector<int> roi_shape = Shape(r, "graphs.grasp_head.inputs.roi_features");
  m.roi_channels = roi_shape[1];
  if (roi_shape[2] != m.roi_output_size || roi_shape[3] != m.roi_output_size) {
    r.Fail("graphs.grasp_head.inputs.roi_features", "spatial size differs from roi.output_size");
  }
  if (m.roi_channels < 1) r.Fail("graphs.grasp_head.inputs.roi_features", "needs a channel count");

  m.coordconv_variant = r.String("instance.coordconv.variant");
  const int known_channels = CoordConvChannels(m.coordconv_variant);
  if (known_channels < 0) {
    r.Fail("instance.coordconv.variant", "unknown CoordConv variant '" + m.coordconv_variant + "'");
  }
  m.coord_channels = r.Integer("instance.coordconv.channels", 0, 64);
  if (m.coord_channels != known_channels) {
    r.Fail("instance.coordconv.channels", "variant " + m.coordconv_variant + " has " +
                                              std::to_string(known_channels) + " channels");
  }
  m.coord_radius_px = r.Number("instance.coordconv.radius_px", 1e-6);
  m.coord_alpha = r.Number("instance.coordconv.alpha");
  m.coord_beta = r.Number("instance.coordconv.beta");
  m.coord_depth_min_m = r.Number("instance.coordconv.depth_min_m", 0.0);
  m.coord_depth_max_m = r.Number("instance.coordconv.depth_max_m", 0.0);
  if (!(m.coord_depth_max_m > m.coord_depth_min_m)) {
    r.Fail("instance.coordconv.depth_max_m", "must exceed depth_min_m");
  }
  m.coord_focal_px = r.Number("instance.coordconv.focal_px", 1e-6);
  m.coord_stride = r.Integer("instance.coordconv.stride", 1, 64);
  if (m.coord_stride != m.seg_stride) {
    r.Fail("instance.coordconv.stride", "must equal segmentation.stride");
  }
  if (m.input_width % m.seg_stride != 0 || m.input_height % m.seg_stride != 0) {
    r.Fail("segmentation.stride", "input size is not a multiple of it");
  }
  if (r.Has("instance.axis_maps")) {
    m.axis_maps = r.Bool("instance.axis_maps.enabled");
    if (m.axis_maps) {
      m.axis_channels = r.Integer("instance.axis_maps.channels", kAxisChannels, kAxisChannels);
      m.axis_radius_px = r.Number("instance.axis_maps.radius_px", 1e-6);
      if (r.Integer("instance.axis_maps.stride", 1, 64) != m.seg_stride) {
        r.Fail("instance.axis_maps.stride", "must equal segmentation.stride");
      }
    }
  }
  m.mask_threshold_logit = static_cast<float>(r.Number("instance.mask_threshold_logit"));
  m.max_masks_per_image = r.Integer("instance.max_masks_per_image", 1, 1 << 20);

  const std::string ig = "graphs." + instance_graph;
  m.instance_batch = r.Integer(ig + ".batch", -1, 1 << 16);
  if (m.instance_batch == 0) r.Fail(ig + ".batch", "must be -1 (any) or at least 1");
  const int fh = m.input_height / m.seg_stride;
  const int fw = m.input_width / m.seg_stride;
  auto need_map = [&](const std::string& key, int channels, const std::string& of) {
    const std::vector<int> shape = Shape(r, key);
    if (shape[1] != channels) r.Fail(key, "channels differ from " + of);
    if ((shape[2] != fh && shape[2] != -1) || (shape[3] != fw && shape[3] != -1)) {
      r.Fail(key, "is not " + std::to_string(fh) + "x" + std::to_string(fw) +
                      " (the input size over segmentation.stride)");
    }
  };
  if (m.instance_split) {
    const std::string sg = "graphs.instance_shared";
    need_map(sg + ".inputs.seg_features", m.seg_channels, "segmentation.channels");
    need_names(sg + ".outputs", {"instance_shared"});
    const std::vector<int> shared_shape = Shape(r, sg + ".output_shapes.instance_shared");
    if (shared_shape[1] < 1) r.Fail(sg + ".output_shapes.instance_shared", "needs a channel count");
    m.instance_shared_channels = shared_shape[1];
    need_map(ig + ".inputs.instance_shared", m.instance_shared_channels,
             sg + ".output_shapes.instance_shared");
  } else {
    need_map(ig + ".inputs.seg_features", m.seg_channels, "segmentation.channels");
  }
  const std::vector<int> desc_shape = Shape(r, ig + ".inputs.descriptor");
  if (desc_shape[1] != m.seg_channels) {
    r.Fail(ig + ".inputs.descriptor", "channels differ from segmentation.channels");
  }
  if (m.coord_channels + m.axis_channels > 0) {
    need_map(ig + ".inputs.coord_maps", m.coord_channels + m.axis_channels,
             "instance.coordconv.channels plus instance.axis_maps.channels");
  }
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
