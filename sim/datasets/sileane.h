#pragma once

/// @file
/// The Siléane bin-picking dataset (Brégier et al. 2017): one folder per object with
///
///     camera_params.txt   lines "<key> <value…>": fu fv cu cv clip_start clip_end (one number
///                         each), location (3: camera position), rotation (4: quaternion w x y z)
///     depth/<n>.PNG       16-bit: z = clip_start + (clip_end − clip_start)·v/65535, 65535 = none
///     rgb/<n>.PNG         colour
///     segmentation/<n>.PNG  8/16-bit: each pixel the segmentation_id of the object there
///     gt/<n>.json         a list of objects {"segmentation_id", "R" (3×3), "t" (3), …}
///
/// Instances are numbered 1…N in the order of gt/<n>.json; pixels whose value no object of the
/// list claims are background (0). Siléane has no grasps, so `grasps` is empty.
/// File extensions may be .PNG or .png.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sim/datasets/dataset.h"

namespace cranepick::datasets {

struct SileaneCamera {
  double fu = 0.0;  ///< px
  double fv = 0.0;
  double cu = 0.0;
  double cv = 0.0;
  double clip_start = 0.0;  ///< m
  double clip_end = 0.0;
  Eigen::Vector3d location = Eigen::Vector3d::Zero();
  Eigen::Vector4d rotation = Eigen::Vector4d(1.0, 0.0, 0.0, 0.0);  ///< quaternion w, x, y, z
};

/// One object of a gt/<n>.json file.
struct SileaneObject {
  int segmentation_id = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

/// Reads camera_params.txt. Throws DatasetFormatError naming file and line for a value that is not
/// a number, a wrong count of values or a repeated key; naming the file for a missing key or
/// clip_end ≤ clip_start. Unknown keys are ignored.
SileaneCamera ReadSileaneCamera(const std::filesystem::path& file);
/// Reads a gt/<n>.json file. Throws DatasetFormatError naming file and line for JSON that does not
/// parse; naming the file and the object for a missing or malformed field.
std::vector<SileaneObject> ReadSileaneObjects(const std::filesystem::path& file);

class SileaneDataset final : public DatasetReader {
 public:
  /// Reads root/camera_params.txt and lists root/depth/*.png (sorted). Throws DatasetFormatError.
  explicit SileaneDataset(std::filesystem::path root);

  std::size_t size() const override { return names_.size(); }
  DatasetSample Load(std::size_t index) const override;
  const SileaneCamera& camera() const { return camera_; }
  const std::vector<std::string>& names() const { return names_; }
  /// The objects of sample `index` (its gt file).
  std::vector<SileaneObject> Objects(std::size_t index) const;

 private:
  std::filesystem::path root_;
  SileaneCamera camera_;
  std::vector<std::string> names_;
};

}  // namespace cranepick::datasets
