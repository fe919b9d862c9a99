#pragma once

/// @file
/// The Cornell grasping dataset: folders of
///
///     pcd<n>r.png      colour image (640×480)
///     pcd<n>.txt       point cloud, PCD v0.7 ASCII with fields x y z … index (mm; index is the
///                      pixel, row·width + column)
///     pcd<n>cpos.txt   positive grasp rectangles, four lines "x y" each
///
/// Depth is each pixel's range sqrt(x² + y² + z²) in metres, as GG-CNN reads it (the clouds are
/// not in the optical frame); pixels without a point, and every pixel when pcd<n>.txt is absent,
/// have none. Cornell has no instance masks: `instances` is all 0. A few cpos files hold NaN
/// corners; those rectangles are skipped with a warning naming file and line.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/datasets/dataset.h"

namespace cranepick::datasets {

/// Depth (CV_32F, m, NaN = none) of `size` from a Cornell point cloud. Throws DatasetFormatError
/// naming file and line for a malformed header or point line, or an index outside the image.
cv::Mat ReadCornellDepth(const std::filesystem::path& cloud, cv::Size size);

class CornellDataset final : public DatasetReader {
 public:
  /// Finds every pcd*cpos.txt below `root` (sorted by path). Throws DatasetFormatError when root
  /// is not a directory or holds none.
  explicit CornellDataset(std::filesystem::path root);

  std::size_t size() const override { return positives_.size(); }
  DatasetSample Load(std::size_t index) const override;

 private:
  std::filesystem::path root_;
  std::vector<std::filesystem::path> positives_;
};

}  // namespace cranepick::datasets
