#pragma once

/// @file
/// The grasp order by the room beside the jaws (the manifest's `rerank` section; the Python
/// reference is model/cranepick_model/rerank.py, docs/model.md "Grasp re-ranking"): each
/// candidate's features — the network's score, per jaw offset the smaller and the larger of the
/// two sides' depth beside the jaw minus the depth at the centre (clipped), whether the centre has
/// no depth — weighed into a new score, by which the candidates are sorted.

#include <vector>

#include <opencv2/core.hpp>

#include "camera/grasp_rectangle.h"
#include "detection/manifest.h"

namespace cranepick::detection {

/// The features (rerank.py `features`) of a camera grasp (theta in radians) with the network's
/// `score`, on the camera depth (CV_32F metres).
std::vector<double> RerankFeatures(const ModelManifest& m, const camera::GraspRectangle& rect,
                                   double score, const cv::Mat& depth);

/// weights . RerankFeatures + bias.
double RerankScore(const ModelManifest& m, const camera::GraspRectangle& rect, double score,
                   const cv::Mat& depth);

}  // namespace cranepick::detection
