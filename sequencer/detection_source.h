#pragma once

/// @file
/// Where the sequencer gets its grasps from. The production source asks graspd over DDS
/// (sequencer/dds_detection_source.h); tests may script the answers. Only the detector is ever
/// replaced: the crane side is always the real PLC link.

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "kinematics/waypoints.h"

namespace cranepick::sequencer {

/// One grasp candidate as the sequencer needs it, in W.
struct DetectedGrasp {
  kinematics::GraspInW grasp;  ///< centre, closing-direction yaw, optimised opening, centroid
  double score = 0.0;
  double diameter = 0.0;  ///< log diameter, m
  bool passed = true;     ///< all of detection's sanity checks passed
  std::string rejection;  ///< why not, when !passed
};

enum class DetectionStatus {
  kOk,       ///< candidates follow (possibly none that passes)
  kNoGrasp,  ///< no grasp candidate left: the pile is done
  kError,    ///< the detector could not answer (message says why)
};
std::string_view DetectionStatusName(DetectionStatus status);

struct Detection {
  DetectionStatus status = DetectionStatus::kError;
  std::vector<DetectedGrasp> candidates;  ///< sorted by score, best first
  std::string message;
  std::string model_id;
  double frame_stamp_s = 0.0;  ///< when the frame detected on was taken, Unix s; 0 unknown
};

struct DetectionQuery {
  int max_candidates = 5;
  bool sanity_checks = true;
};

/// The detector did not answer within the timeout.
class DetectionTimeout : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A detector. Detect() blocks until the answer or the timeout (then throws DetectionTimeout).
class DetectionSource {
 public:
  virtual ~DetectionSource() = default;
  virtual Detection Detect(const DetectionQuery& query, std::chrono::milliseconds timeout) = 0;
};

}  // namespace cranepick::sequencer
