#pragma once

/// @file
/// The C++ inference pipeline of graspd: one RGB-D camera frame in, grasp candidates in pixels
/// and in the crane frame W out, with the instance-mask sanity checks of the paper (§5) and the
/// landing-zone check it left for future work.
///
/// The network runs as ONNX graphs in OpenCV DNN (DESIGN.md §3 "Model artefact"); every
/// number of the pre- and post-processing comes from the model directory's `manifest.json`.
/// The Python reference `model/cranepick_model/runtime.py` is the parity target: same resizing and
/// normalisation, anchors, proposal selection, RoIAlign, box decoding, NMS, CoordConv maps and
/// mask rule. docs/detection.md describes the stages and the decisions the design left open.

#include <filesystem>
#include <memory>
#include <string>

#include "detection/errors.h"
#include "detection/types.h"

namespace cranepick::detection {

/// The pipeline over one model directory. Loads the manifest and its graphs once; not
/// thread-safe (one caller at a time). Non-copyable.
class Pipeline final {
 public:
  /// Loads `model_dir` (manifest.json, trunk.onnx, grasp_head.onnx, and instance_head.onnx or,
  /// where the manifest splits the instance head, instance_shared.onnx and instance_tail.onnx).
  /// Throws ModelError naming the file and key for a missing, unknown or ill-typed manifest or a
  /// graph OpenCV cannot load; std::invalid_argument for settings out of range.
  explicit Pipeline(const std::filesystem::path& model_dir, const PipelineSettings& settings = {});
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Grasp candidates in `frame`. Throws FrameError naming the problem for an empty frame, wrong
  /// image types, a size mismatch between colour, depth and intrinsics, non-positive focal
  /// lengths, a non-finite pose, or depth without a single valid value; std::invalid_argument for
  /// options out of range. An empty scene gives no candidates.
  DetectionResult Detect(const RgbdFrame& frame, const DetectOptions& options);

  /// The model's name from the manifest.
  const std::string& model_id() const;

  /// True when the graphs' convolutions are ours (fast_convolution.h), false when OpenCV's.
  bool fast_convolution() const;

  /// True when the masks are refined at camera resolution (the model ships a refiner and
  /// PipelineSettings::refine_masks is on), false when they are the instance head's coarse ones.
  bool refines_masks() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cranepick::detection
