#pragma once

/// @file
/// What every graph of a model directory needs: reading an ONNX file named by manifest.json into
/// OpenCV DNN (CPU backend), and a float blob of zeros of a given shape.

#include <filesystem>
#include <initializer_list>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

namespace cranepick::detection {

/// `dir / file` in OpenCV DNN on the CPU. Throws ModelError naming the path when the file is
/// missing or OpenCV cannot load it.
cv::dnn::Net LoadGraph(const std::filesystem::path& dir, const std::string& file);

/// A CV_32F blob of `shape`, all zeros.
cv::Mat Blob(std::initializer_list<int> shape);

}  // namespace cranepick::detection
