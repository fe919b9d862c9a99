// Our convolution (detection/fast_convolution.h) against OpenCV DNN's own: layer by layer on
// random geometries, and graph by graph on the shipped model.

#include "detection/fast_convolution.h"

#include <chrono>
#include <filesystem>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/dnn/all_layers.hpp>

#include "tests/build_paths.h"

namespace cranepick::detection {
namespace {

const std::filesystem::path kModel = build_tree::SourceDir() / "model/weights/default";

cv::Mat Random(const std::vector<int>& shape, cv::RNG& rng) {
  cv::Mat m(shape, CV_32F);
  rng.fill(m, cv::RNG::NORMAL, 0.0, 1.0);
  return m;
}

/// The largest |a - b| over the largest |b|: a scale-free measure of disagreement.
double RelativeError(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a, b, cv::NORM_INF) / std::max(cv::norm(b, cv::NORM_INF), 1e-12);
}

struct LayerCase {
  std::string name;
  int cin, cout, kernel, stride, dilation, pad, h, w;
  bool bias;
};

class FastConvolutionLayerTest : public ::testing::TestWithParam<LayerCase> {};

cv::dnn::LayerParams ConvParams(const LayerCase& c, cv::RNG& rng) {
  cv::dnn::LayerParams p;
  p.name = c.name;
  p.type = "Convolution";
  p.set("kernel_size",
        cv::dnn::DictValue::arrayInt(std::vector<int>{c.kernel, c.kernel}.data(), 2));
  p.set("stride", cv::dnn::DictValue::arrayInt(std::vector<int>{c.stride, c.stride}.data(), 2));
  p.set("dilation",
        cv::dnn::DictValue::arrayInt(std::vector<int>{c.dilation, c.dilation}.data(), 2));
  p.set("pad",
        cv::dnn::DictValue::arrayInt(std::vector<int>{c.pad, c.pad, c.pad, c.pad}.data(), 4));
  p.set("group", 1);
  p.set("num_output", c.cout);
  p.set("bias_term", c.bias);
  p.blobs.push_back(Random({c.cout, c.cin, c.kernel, c.kernel}, rng));
  if (c.bias) p.blobs.push_back(Random({1, c.cout}, rng));
  return p;
}

cv::dnn::MatShape ShapeOf(const cv::Mat& m) { return {m.size.p, m.size.p + m.dims}; }

cv::Mat Forward(const cv::Ptr<cv::dnn::Layer>& layer, const cv::Mat& x) {
  LayerRunner runner(layer, x);
  return runner.Forward().clone();
}

TEST_P(FastConvolutionLayerTest, MatchesOpenCVsConvolution) {
  if (!FastConvolutionAvailable()) GTEST_SKIP() << "this CPU lacks AVX-512F: ours cannot run";
  const LayerCase& c = GetParam();
  cv::RNG rng(7);
  cv::dnn::LayerParams params = ConvParams(c, rng);
  const cv::Ptr<cv::dnn::Layer> ours = CreateFastConvolution(params);
  ASSERT_TRUE(IsFastConvolution(ours)) << c.name << ": ours should take this geometry";
  const cv::Ptr<cv::dnn::Layer> theirs = cv::dnn::ConvolutionLayer::create(params);
  const cv::Mat x = Random({2, c.cin, c.h, c.w}, rng);
  const cv::Mat a = Forward(ours, x);
  const cv::Mat b = Forward(theirs, x);
  ASSERT_EQ(ShapeOf(a), ShapeOf(b)) << c.name;
  EXPECT_LT(RelativeError(a, b), 1e-5) << c.name;
}

INSTANTIATE_TEST_SUITE_P(Geometries, FastConvolutionLayerTest,
                         ::testing::Values(LayerCase{"plain3x3", 32, 32, 3, 1, 1, 1, 24, 40, true},
                                           LayerCase{"dilated4", 32, 32, 3, 1, 4, 4, 30, 33, true},
                                           LayerCase{"stem7x7s2", 3, 32, 7, 2, 1, 3, 37, 50, false},
                                           LayerCase{"stride2", 16, 40, 3, 2, 1, 1, 19, 26, true},
                                           LayerCase{"pointwise", 64, 3, 1, 1, 1, 0, 9, 13, true},
                                           LayerCase{"narrow", 5, 70, 3, 1, 2, 2, 7, 1, true}),
                         [](const ::testing::TestParamInfo<LayerCase>& p) { return p.param.name; });

TEST(FastConvolution, TakesOnlyWhatItComputes) {
  cv::RNG rng(3);
  cv::dnn::LayerParams grouped = ConvParams({"grouped", 8, 8, 3, 1, 1, 1, 8, 8, true}, rng);
  grouped.set("group", 2);
  EXPECT_FALSE(IsFastConvolution(CreateFastConvolution(grouped)));
  cv::dnn::LayerParams same = ConvParams({"same", 8, 8, 3, 1, 1, 1, 8, 8, true}, rng);
  same.set("pad_mode", "SAME");
  EXPECT_FALSE(IsFastConvolution(CreateFastConvolution(same)));
  cv::dnn::LayerParams plain = ConvParams({"plain", 8, 8, 3, 1, 1, 1, 8, 8, true}, rng);
  EXPECT_TRUE(IsFastConvolution(CreateFastConvolution(plain)));
}

TEST(FastConvolution, ScopeRefusesACpuWithoutAvx512) {
  if (FastConvolutionAvailable()) {
    EXPECT_NO_THROW(ConvolutionScope{true});
  } else {
    EXPECT_THROW(ConvolutionScope{true}, std::logic_error);
  }
  EXPECT_NO_THROW(ConvolutionScope{false});
}

TEST(FastConvolution, ScopesTakeTurns) {
  // A net read while another thread's fast scope is alive must still get OpenCV's convolution:
  // the registry is one for the process, so the second scope waits for the first to end.
  if (!FastConvolutionAvailable()) GTEST_SKIP() << "this CPU lacks AVX-512F: ours cannot run";
  const std::string file = (kModel / "instance_shared.onnx").string();
  const auto ours_in = [](const cv::dnn::Net& net) {
    int n = 0;
    for (const std::string& name : net.getLayerNames()) n += IsFastConvolution(net.getLayer(name));
    return n;
  };
  std::promise<void> fast_open;
  int fast_count = -1;
  std::thread fast([&] {
    const ConvolutionScope scope(true);
    fast_open.set_value();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the other thread tries now
    fast_count = ours_in(cv::dnn::readNetFromONNX(file));
  });
  fast_open.get_future().wait();
  int opencv_count = -1;
  {
    const ConvolutionScope scope(false);
    opencv_count = ours_in(cv::dnn::readNetFromONNX(file));
  }
  fast.join();
  EXPECT_GT(fast_count, 0);
  EXPECT_EQ(opencv_count, 0);
}

struct GraphCase {
  std::string file;
  std::vector<std::pair<std::string, std::vector<int>>> inputs;
};

class FastConvolutionGraphTest : public ::testing::TestWithParam<GraphCase> {};

/// The graph read inside a ConvolutionScope(fast), and how many of its layers are ours.
std::pair<cv::dnn::Net, int> ReadGraph(const std::string& file, bool fast) {
  const ConvolutionScope scope(fast);
  cv::dnn::Net net = cv::dnn::readNetFromONNX((kModel / file).string());
  int ours = 0;
  for (const std::string& name : net.getLayerNames()) {
    if (IsFastConvolution(net.getLayer(name))) ++ours;
  }
  return {net, ours};
}

TEST_P(FastConvolutionGraphTest, ShippedGraphGivesOpenCVsOutputs) {
  if (!FastConvolutionAvailable()) GTEST_SKIP() << "this CPU lacks AVX-512F: ours cannot run";
  const GraphCase& c = GetParam();
  auto [fast_net, ours] = ReadGraph(c.file, true);
  auto [opencv_net, none] = ReadGraph(c.file, false);
  EXPECT_GT(ours, 0) << c.file << ": no convolution of it is ours";
  EXPECT_EQ(none, 0) << c.file << ": read outside our scope, yet some convolution is ours";
  cv::RNG rng(11);
  for (const auto& [name, shape] : c.inputs) {
    const cv::Mat x = Random(shape, rng);
    fast_net.setInput(x, name);
    opencv_net.setInput(x, name);
  }
  const std::vector<std::string> outs = opencv_net.getUnconnectedOutLayersNames();
  std::vector<cv::Mat> a;
  std::vector<cv::Mat> b;
  fast_net.forward(a, outs);
  opencv_net.forward(b, outs);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT(RelativeError(a[i], b[i]), 1e-4) << c.file << " output " << outs[i];
  }
}

INSTANTIATE_TEST_SUITE_P(Shipped, FastConvolutionGraphTest,
                         ::testing::Values(GraphCase{"trunk.onnx", {{"image", {1, 3, 288, 384}}}},
                                           GraphCase{"instance_shared.onnx",
                                                     {{"seg_features", {1, 128, 72, 96}}}},
                                           GraphCase{"instance_tail.onnx",
                                                     {{"instance_shared", {1, 32, 72, 96}},
                                                      {"coord_maps", {1, 6, 72, 96}},
                                                      {"descriptor", {1, 128, 1, 1}}}}),
                         [](const ::testing::TestParamInfo<GraphCase>& p) {
                           return p.param.file.substr(0, p.param.file.find('.'));
                         });

}  // namespace
}  // namespace cranepick::detection
