#include "detection/graph_io.h"

#include <vector>

#include "detection/errors.h"

namespace cranepick::detection {

cv::dnn::Net LoadGraph(const std::filesystem::path& dir, const std::string& file) {
  const std::filesystem::path path = dir / file;
  if (!std::filesystem::is_regular_file(path)) {
    throw ModelError(path.string() + ": graph file named in manifest.json is missing");
  }
  try {
    cv::dnn::Net net = cv::dnn::readNetFromONNX(path.string());
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    return net;
  } catch (const cv::Exception& e) {
    throw ModelError(path.string() + ": OpenCV DNN cannot load the graph: " + e.what());
  }
}

cv::Mat Blob(std::initializer_list<int> shape) {
  const std::vector<int> sizes(shape);
  return cv::Mat(static_cast<int>(sizes.size()), sizes.data(), CV_32F, cv::Scalar(0));
}

}  // namespace cranepick::detection
