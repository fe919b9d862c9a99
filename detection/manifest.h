#pragma once

/// @file
/// `manifest.json` of an exported model (DESIGN.md §3 "Model artefact", format
/// `cranepick-model/1`, written by model/cranepick_model/manifest.py): every number the runtime
/// needs. The pipeline reads these values only; nothing of the model is hard-coded twice.

#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "detection/errors.h"

namespace cranepick::detection {

/// The manifest format this runtime understands.
inline constexpr const char* kManifestFormat = "cranepick-model/1";

/// Box coding of one stage (Faster R-CNN parameterisation, model/cranepick_model/box_coder.py).
struct BoxCoding {
  std::array<float, 4> weights{};  ///< (wx, wy, ww, wh)
  float delta_clamp = 0.0f;        ///< upper clamp of dw, dh before exp
};

/// Axis-aligned box (x1, y1, x2, y2) in input pixels, float as in the reference.
struct Box {
  float x1 = 0.0f;
  float y1 = 0.0f;
  float x2 = 0.0f;
  float y2 = 0.0f;
};

struct ModelManifest {
  std::string file;  ///< where it was read, for messages
  std::string name;

  // input
  int input_width = 0;          ///< px
  int input_height = 0;         ///< px
  bool input_bgr = true;        ///< channel order of the image blob: BGR (true) or RGB
  std::array<float, 3> mean{};  ///< per blob channel, of pixel / 255
  std::array<float, 3> std{};

  // graphs
  std::string trunk_file, grasp_head_file;
  std::string trunk_input;                 ///< input name of the trunk
  std::vector<std::string> trunk_outputs;  ///< output names of the trunk
  std::string instance_head_file;          ///< the per-mask graph: instance_tail's file when split
  std::string instance_shared_file;        ///< empty unless split
  std::string instance_context_input;      ///< the per-mask graph's first input: seg_features or
                                           ///< instance_shared
  int roi_channels = 0;                    ///< grasp head input channels
  int instance_shared_channels = 0;        ///< channels of instance_shared (split only)
  int instance_batch = 1;                  ///< masks per per-mask call; -1 = any
  int seg_channels = 0;
  int coord_channels = 0;
  int axis_channels = 0;  ///< grasp-axis maps after the CoordConv maps (0 or kAxisChannels)

  // FPN: stride of each level k, as levels[i] -> strides[i]
  std::map<int, int> fpn_stride;

  // anchors
  std::vector<int> anchor_levels;
  std::vector<int> anchor_strides;
  std::vector<std::vector<Box>> cell_anchors;  ///< per anchor level, centred on the origin

  // RPN
  BoxCoding rpn_coding;
  int rpn_pre_nms_top_n = 0;
  int rpn_post_nms_top_n = 0;
  float rpn_nms_iou = 0.0f;
  float rpn_min_size = 0.0f;

  // RoI head
  std::vector<int> roi_levels;
  int roi_output_size = 0;
  int roi_sampling_ratio = 0;
  bool roi_aligned = true;
  float roi_canonical_scale = 0.0f;
  int roi_canonical_level = 0;
  BoxCoding roi_coding;
  int num_classes = 0;
  int invalid_class = 0;
  float score_threshold = 0.0f;
  float roi_nms_iou = 0.0f;
  int detections_per_image = 0;
  float roi_min_size = 0.0f;

  // angles
  int num_bins = 0;
  double bin_deg = 0.0;

  // segmentation and instances
  int seg_stride = 0;
  std::string coordconv_variant;
  double coord_radius_px = 0.0;
  double coord_alpha = 0.0;
  double coord_beta = 0.0;
  double coord_depth_min_m = 0.0;
  double coord_depth_max_m = 0.0;
  double coord_focal_px = 0.0;
  int coord_stride = 0;
  bool axis_maps = false;  ///< instance.axis_maps.enabled (absent in older manifests: off)
  /// The instance head in two graphs (graphs.instance_shared and graphs.instance_tail): the shared
  /// graph runs once per frame on seg_features, the tail per mask on its output. Without them
  /// (the first layout) graphs.instance_head runs whole for every mask.
  bool instance_split = false;
  double axis_radius_px = 0.0;  ///< R of the axis maps, input pixels
  float mask_threshold_logit = 0.0f;
  int max_masks_per_image = 0;

  /// The mask refiner at camera resolution (the manifest's optional `refiner` section; without
  /// it the masks are the coarse ones): docs/model.md "Mask refinement", mask_refiner.h.
  std::string refine_features_file;  ///< once a frame: image, depth, seg_features -> fine, context
  std::string refine_points_file;    ///< once a mask: point_features (1, K, N, 1) -> logit_delta
  /// The optional foreground head (refiner.foreground): once a frame, on the same maps, it decides
  /// the fore-/background again at the camera pixels whose coarse foreground logit lies within
  /// ± refine_fg_max_abs_logit (point_features (1, Kf, N, 1) -> logit_delta).
  std::string refine_foreground_file;
  double refine_depth_min_m = 0.0;  ///< of the features graph's depth channels
  double refine_depth_max_m = 0.0;
  double refine_radius_px = 0.0;  ///< of the across/along features (camera pixels)
  /// Only band points whose coarse logit lies within ± this are decided again (0: all); the
  /// others keep the coarse decision.
  double refine_max_abs_logit = 0.0;
  double refine_fg_max_abs_logit = 0.0;

  /// The optional grasp re-ranking (the manifest's `rerank` section; grasp_rerank.h).
  std::vector<double> rerank_jaw_offsets;  ///< of the opening, beyond each jaw's edge
  std::vector<double> rerank_along;        ///< of the plate width, the points across each jaw
  std::vector<double> rerank_weights;      ///< one a feature: 1 + 2 jaw offsets + 1
  double rerank_clip_m = 0.0;              ///< the depth differences are clipped to ± this
  double rerank_bias = 0.0;

  int refine_fine_channels = 0;      ///< of `fine`, at half the input size
  int refine_context_channels = 0;   ///< of `context`, at the segmentation stride
  int refine_point_channels = 0;     ///< K = 1 + 2 fine + 2 context + 7
  int refine_band_px = 0;            ///< the coarse mask is grown by this (camera pixels)
  int refine_centre_half_px = 0;     ///< half the window of the grasp centre's median depth
  int refine_fg_point_channels = 0;  ///< Kf = 1 + fine + context + 5
  int rerank_window_half_px = 0;     ///< of the re-ranking's median depth windows
  bool refiner = false;              ///< the refiner section is there
  bool refine_foreground = false;    ///< the refiner has a foreground head
  bool rerank = false;               ///< the rerank section is there

  /// theta in degrees of a grasp-head class c >= 1: bin_deg * (c - 1) + bin_deg / 2.
  double ClassToThetaDeg(int c) const { return bin_deg * (c - 1) + bin_deg / 2.0; }
};

/// Reads `file`. Throws ModelError "<file>: <key>: <problem>" when it cannot be read, is not JSON,
/// has another format, names a graph this runtime does not know, or a key is missing, ill-typed,
/// out of range or inconsistent.
ModelManifest LoadManifest(const std::filesystem::path& file);

/// Same from JSON text; `source` names it in messages.
ModelManifest ParseManifest(const std::string& text, const std::string& source);

}  // namespace cranepick::detection
