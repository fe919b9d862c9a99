#include "sim/datasets/dataset.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

namespace cranepick::datasets {

namespace {

std::string Message(const std::filesystem::path& file, int line, const std::string& problem) {
  return file.string() + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + problem;
}

}  // namespace

DatasetFormatError::DatasetFormatError(std::filesystem::path file, int line, std::string problem)
    : std::runtime_error(Message(file, line, problem)),
      file_(std::move(file)),
      line_(line),
      problem_(std::move(problem)) {}

cv::Mat DepthFromMillimetres(const cv::Mat& millimetres) {
  CV_Assert(millimetres.type() == CV_16UC1);
  cv::Mat metres(millimetres.size(), CV_32F);
  for (int v = 0; v < millimetres.rows; ++v) {
    const auto* in = millimetres.ptr<std::uint16_t>(v);
    auto* out = metres.ptr<float>(v);
    for (int u = 0; u < millimetres.cols; ++u) {
      out[u] = in[u] == 0 ? std::numeric_limits<float>::quiet_NaN()
                          : static_cast<float>(in[u]) / 1000.0F;
    }
  }
  return metres;
}

cv::Mat DepthToMillimetres(const cv::Mat& metres) {
  CV_Assert(metres.type() == CV_32FC1);
  cv::Mat millimetres(metres.size(), CV_16U);
  for (int v = 0; v < metres.rows; ++v) {
    const auto* in = metres.ptr<float>(v);
    auto* out = millimetres.ptr<std::uint16_t>(v);
    for (int u = 0; u < metres.cols; ++u) {
      const double mm = static_cast<double>(in[u]) * 1000.0;
      // Rounded to the nearest millimetre (half to even, as lrint does in the default mode).
      out[u] = mm >= 0.5 && mm < 65535.5 ? static_cast<std::uint16_t>(std::lrint(mm)) : 0;
    }
  }
  return millimetres;
}

}  // namespace cranepick::datasets
