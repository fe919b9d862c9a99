// conv-bench: our convolution (detection/fast_convolution.h) against OpenCV DNN's own, layer by
// layer on the shipped model's shapes and graph by graph on its graphs, on one thread. Prints
// figures; never passes or fails on them.
//
//   conv-bench [--model DIR] [--repeats N] [--threads T]
//
// Per layer: the best of N forwards of each layer (ours, OpenCV's ConvolutionLayer) on the same
// random input, ms and GFLOPS (2 · multiply-adds / time). Per graph: the best of N forwards of
// the graph read inside ConvolutionScope(true) and (false). Ends with one line per graph:
// conv-bench: graph=NAME ours_ms=T opencv_ms=T speedup=S
// On a CPU without AVX-512F it says so and prints OpenCV's figures only.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/dnn/all_layers.hpp>

#include "detection/fast_convolution.h"
#include "tests/build_paths.h"

namespace {

namespace fs = std::filesystem;
using cranepick::detection::ConvolutionScope;
using cranepick::detection::CreateFastConvolution;
using cranepick::detection::FastConvolutionAvailable;
using Clock = std::chrono::steady_clock;

struct Shape {
  const char* name;
  int cin, cout, kernel, stride, dilation, h, w;
};

// The shipped model's convolutions that take the most time (docs/detection.md).
constexpr Shape kShapes[] = {
    {"tail 32->32 3x3 dilation 2, 72x96", 32, 32, 3, 1, 2, 72, 96},
    {"tail 32->32 3x3 dilation 4, 72x96", 32, 32, 3, 1, 4, 72, 96},
    {"fpn/rpn 64->64 3x3, 72x96", 64, 64, 3, 1, 1, 72, 96},
    {"stem 3->32 7x7 stride 2, 288x384", 3, 32, 7, 2, 1, 288, 384},
    {"stage 4 256->256 3x3, 9x12", 256, 256, 3, 1, 1, 9, 12},
    {"seg 64->32 3x3, 72x96", 64, 32, 3, 1, 1, 72, 96},
};

cv::Mat Random(const std::vector<int>& shape, cv::RNG& rng) {
  cv::Mat m(shape, CV_32F);
  rng.fill(m, cv::RNG::NORMAL, 0.0, 1.0);
  return m;
}

cv::dnn::LayerParams Params(const Shape& s, cv::RNG& rng) {
  cv::dnn::LayerParams p;
  p.name = s.name;
  p.type = "Convolution";
  const int pad = s.dilation * (s.kernel / 2);
  const std::vector<int> kernel{s.kernel, s.kernel};
  const std::vector<int> stride{s.stride, s.stride};
  const std::vector<int> dilation{s.dilation, s.dilation};
  const std::vector<int> pads{pad, pad, pad, pad};
  p.set("kernel_size", cv::dnn::DictValue::arrayInt(kernel.data(), 2));
  p.set("stride", cv::dnn::DictValue::arrayInt(stride.data(), 2));
  p.set("dilation", cv::dnn::DictValue::arrayInt(dilation.data(), 2));
  p.set("pad", cv::dnn::DictValue::arrayInt(pads.data(), 4));
  p.set("num_output", s.cout);
  p.set("bias_term", true);
  p.blobs.push_back(Random({s.cout, s.cin, s.kernel, s.kernel}, rng));
  p.blobs.push_back(Random({1, s.cout}, rng));
  return p;
}

template <typename F>
double BestMs(int repeats, F&& run) {
  run();  // warm-up
  double best = 1e30;
  for (int i = 0; i < repeats; ++i) {
    const Clock::time_point t = Clock::now();
    run();
    best = std::min(best, std::chrono::duration<double, std::milli>(Clock::now() - t).count());
  }
  return best;
}

/// The best forward time of `layer` on `x`, ms.
double LayerMs(const cv::Ptr<cv::dnn::Layer>& layer, const cv::Mat& x, int repeats) {
  cranepick::detection::LayerRunner runner(layer, x);
  return BestMs(repeats, [&] { runner.Forward(); });
}

struct Graph {
  const char* file;
  std::vector<std::pair<const char*, std::vector<int>>> inputs;
};

/// The best forward time of the graph read inside ConvolutionScope(fast), ms.
double GraphMs(const fs::path& dir, const Graph& g, bool fast, int repeats) {
  cv::dnn::Net net;
  {
    const ConvolutionScope scope(fast);
    net = cv::dnn::readNetFromONNX((dir / g.file).string());
  }
  cv::RNG rng(5);
  std::vector<cv::Mat> inputs;
  for (const auto& [name, shape] : g.inputs) inputs.push_back(Random(shape, rng));
  const std::vector<std::string> outs = net.getUnconnectedOutLayersNames();
  std::vector<cv::Mat> results;
  return BestMs(repeats, [&] {
    for (std::size_t i = 0; i < inputs.size(); ++i) net.setInput(inputs[i], g.inputs[i].first);
    net.forward(results, outs);
  });
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"conv-bench: our convolution against OpenCV DNN's"};
  std::string model = (cranepick::build_tree::SourceDir() / "model/weights/default").string();
  int repeats = 20;
  int threads = 1;
  app.add_option("--model", model, "model directory with trunk.onnx and instance_tail.onnx")
      ->capture_default_str();
  app.add_option("--repeats", repeats, "timed forwards of each; the best counts")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--threads", threads, "OpenCV threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  cv::setNumThreads(threads);
  const bool ours = FastConvolutionAvailable();
  if (!ours) std::printf("conv-bench: this CPU lacks AVX-512F: OpenCV's figures only\n");

  cv::RNG rng(3);
  for (const Shape& s : kShapes) {
    cv::dnn::LayerParams params = Params(s, rng);
    const cv::Mat x = Random({1, s.cin, s.h, s.w}, rng);
    const int out_h = (s.h - 1) / s.stride + 1;  // "same" padding
    const int out_w = (s.w - 1) / s.stride + 1;
    const double out_px = static_cast<double>(out_h) * out_w;
    const double gflop = 2.0 * out_px * s.cout * s.cin * s.kernel * s.kernel / 1e9;
    const double theirs = LayerMs(cv::dnn::ConvolutionLayer::create(params), x, repeats);
    if (ours) {
      const double mine = LayerMs(CreateFastConvolution(params), x, repeats);
      std::printf("layer %s: ours_ms=%.3f (%.0f GFLOPS) opencv_ms=%.3f (%.0f GFLOPS)\n", s.name,
                  mine, gflop / mine * 1e3, theirs, gflop / theirs * 1e3);
    } else {
      std::printf("layer %s: opencv_ms=%.3f (%.0f GFLOPS)\n", s.name, theirs, gflop / theirs * 1e3);
    }
  }

  const Graph graphs[] = {
      {"trunk.onnx", {{"image", {1, 3, 288, 384}}}},
      {"instance_tail.onnx",
       {{"instance_shared", {1, 32, 72, 96}},
        {"coord_maps", {1, 6, 72, 96}},
        {"descriptor", {1, 128, 1, 1}}}},
  };
  for (const Graph& g : graphs) {
    try {
      const double theirs = GraphMs(model, g, false, repeats);
      if (ours) {
        const double mine = GraphMs(model, g, true, repeats);
        std::printf("conv-bench: graph=%s ours_ms=%.2f opencv_ms=%.2f speedup=%.2f\n", g.file, mine,
                    theirs, theirs / mine);
      } else {
        std::printf("conv-bench: graph=%s opencv_ms=%.2f\n", g.file, theirs);
      }
    } catch (const cv::Exception& e) {
      std::fprintf(stderr, "conv-bench: %s/%s: %s\n", model.c_str(), g.file, e.what());
      return 1;
    }
  }
  return 0;
}
