#include "detection/fast_convolution.h"

#include <algorithm>
#include <cstring>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/dnn/all_layers.hpp>
#include <opencv2/dnn/layer.details.hpp>

#include "detection/conv_kernel.h"

namespace cranepick::detection {
namespace {

using cv::dnn::LayerParams;
using cv::dnn::MatShape;

/// A parameter of one or two integers (height, width), as OpenCV's ONNX importer writes them;
/// nullopt for any other count.
std::optional<std::pair<int, int>> Pair(const LayerParams& params, const std::string& key,
                                        int absent) {
  if (!params.has(key)) return std::pair{absent, absent};
  const cv::dnn::DictValue& v = params.get(key);
  if (v.size() == 1) return std::pair{v.get<int>(0), v.get<int>(0)};
  if (v.size() == 2) return std::pair{v.get<int>(0), v.get<int>(1)};
  return std::nullopt;
}

/// The geometry of `params` when our kernel computes them: 2-D, group 1, constant float weights,
/// explicit padding (no pad_mode), and no parameter we do not know; nullopt for anything else.
std::optional<conv::Geometry> OurGeometry(const LayerParams& params) {
  static const std::set<std::string> kKnown = {
      "kernel_size", "stride",     "dilation",  "pad",
      "group",       "num_output", "bias_term", "has_dynamic_shapes"};
  for (auto it = params.begin(); it != params.end(); ++it) {
    if (kKnown.count(it->first) == 0) return std::nullopt;
  }
  if (params.get<int>("group", 1) != 1 || params.blobs.empty() || params.blobs.size() > 2) {
    return std::nullopt;
  }
  const cv::Mat& w = params.blobs[0];
  if (w.dims != 4 || w.type() != CV_32F || !w.isContinuous()) return std::nullopt;
  conv::Geometry g;
  g.cout = w.size[0];
  g.cin = w.size[1];
  g.kernel_h = w.size[2];
  g.kernel_w = w.size[3];
  const auto kernel = Pair(params, "kernel_size", 0);
  if (!kernel || (params.has("kernel_size") && *kernel != std::pair{g.kernel_h, g.kernel_w})) {
    return std::nullopt;
  }
  const auto stride = Pair(params, "stride", 1);
  const auto dilation = Pair(params, "dilation", 1);
  if (!stride || !dilation) return std::nullopt;
  std::tie(g.stride_h, g.stride_w) = *stride;
  std::tie(g.dilation_h, g.dilation_w) = *dilation;
  if (params.has("pad")) {
    const cv::dnn::DictValue& pad = params.get("pad");
    if (pad.size() == 4) {  // ONNX order: top, left, bottom, right
      g.pad_top = pad.get<int>(0);
      g.pad_left = pad.get<int>(1);
      g.pad_bottom = pad.get<int>(2);
      g.pad_right = pad.get<int>(3);
    } else {
      const auto p = Pair(params, "pad", 0);
      if (!p) return std::nullopt;
      g.pad_top = g.pad_bottom = p->first;
      g.pad_left = g.pad_right = p->second;
    }
  }
  const bool positive = g.stride_h > 0 && g.stride_w > 0 && g.dilation_h > 0 && g.dilation_w > 0;
  const bool padded = g.pad_top >= 0 && g.pad_left >= 0 && g.pad_bottom >= 0 && g.pad_right >= 0;
  if (!positive || !padded || g.cout < 1 || g.cin < 1) return std::nullopt;
  if (params.blobs.size() == 2 && static_cast<int>(params.blobs[1].total()) != g.cout) {
    return std::nullopt;
  }
  return g;
}

/// A Convolution layer computed by conv::ConvolveRows.
class FastConvolutionLayer final : public cv::dnn::Layer {
 public:
  FastConvolutionLayer(const LayerParams& params, const conv::Geometry& g)
      : cv::dnn::Layer(params), g_(g) {
    const cv::Mat bias = params.blobs.size() == 2 ? params.blobs[1].clone() : cv::Mat();
    w_ = conv::Pack(g_, params.blobs[0].ptr<float>(), bias.empty() ? nullptr : bias.ptr<float>());
  }

  bool getMemoryShapes(const std::vector<MatShape>& inputs, int /*required_outputs*/,
                       std::vector<MatShape>& outputs,
                       std::vector<MatShape>& /*internals*/) const override {
    if (inputs.size() != 1 || inputs[0].size() != 4 || inputs[0][1] != g_.cin) {
      CV_Error(cv::Error::StsBadArg, "convolution " + name + ": expects one (N, " +
                                         std::to_string(g_.cin) + ", H, W) input");
    }
    const int out_h = g_.OutHeight(inputs[0][2]);
    const int out_w = g_.OutWidth(inputs[0][3]);
    if (out_h < 1 || out_w < 1) {
      CV_Error(cv::Error::StsBadArg, "convolution " + name + ": its kernel does not fit a " +
                                         std::to_string(inputs[0][2]) + "x" +
                                         std::to_string(inputs[0][3]) + " input");
    }
    outputs.assign(1, MatShape{inputs[0][0], g_.cout, out_h, out_w});
    return false;
  }

  /// `image` (cin planes of in_h × in_w) into `padded` (cin planes of padded_w columns) with the
  /// geometry's zero border around each plane.
  void Pad(const float* image, int in_h, int in_w, int padded_w, float* padded) const {
    const auto w = static_cast<std::size_t>(padded_w);
    for (int c = 0; c < g_.cin; ++c) {
      const float* src = image + static_cast<std::size_t>(c) * in_h * in_w;
      float* dst = padded + static_cast<std::size_t>(c) * (in_h + g_.pad_top + g_.pad_bottom) * w;
      std::fill_n(dst, g_.pad_top * w, 0.0f);
      dst += g_.pad_top * w;
      for (int r = 0; r < in_h; ++r, dst += w, src += in_w) {
        std::fill_n(dst, g_.pad_left, 0.0f);
        std::memcpy(dst + g_.pad_left, src, sizeof(float) * static_cast<std::size_t>(in_w));
        std::fill_n(dst + g_.pad_left + in_w, g_.pad_right, 0.0f);
      }
      std::fill_n(dst, g_.pad_bottom * w, 0.0f);
    }
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays /*internals*/) override {
    std::vector<cv::Mat> inputs;
    std::vector<cv::Mat> outputs;
    inputs_arr.getMatVector(inputs);
    outputs_arr.getMatVector(outputs);
    const cv::Mat& x = inputs[0];
    cv::Mat& y = outputs[0];
    const int in_h = x.size[2];
    const int in_w = x.size[3];
    const int out_h = y.size[2];
    const int out_w = y.size[3];
    const int padded_h = in_h + g_.pad_top + g_.pad_bottom;
    const int padded_w = in_w + g_.pad_left + g_.pad_right;
    const std::size_t padded_plane = static_cast<std::size_t>(padded_h) * padded_w;
    // Each image's planes must lie back to back (they do in OpenCV's blobs; an output that is a
    // channel slice of a concatenation's blob still has its images' planes contiguous).
    const auto dense = [](const cv::Mat& m) {
      return m.dims == 4 && m.step[3] == sizeof(float) &&
             m.step[2] == m.step[3] * static_cast<std::size_t>(m.size[3]) &&
             m.step[1] == m.step[2] * static_cast<std::size_t>(m.size[2]);
    };
    if (!dense(x) || !dense(y)) {
      CV_Error(cv::Error::StsBadArg, "convolution " + name + ": an image's planes are not dense");
    }
    const bool unpadded =
        g_.pad_top == 0 && g_.pad_left == 0 && g_.pad_bottom == 0 && g_.pad_right == 0;
    // One padded copy of the image per thread, shared by every layer that thread runs (it stays
    // in cache from one layer to the next), written whole each time: border zeros and inside.
    thread_local std::vector<float> scratch;
    const std::size_t padded_size = static_cast<std::size_t>(g_.cin) * padded_plane;
    if (!unpadded && scratch.size() < padded_size) scratch.resize(padded_size);
    for (int n = 0; n < x.size[0]; ++n) {
      const float* image = x.ptr<float>(n);
      if (!unpadded) Pad(image, in_h, in_w, padded_w, scratch.data());
      const float* padded = unpadded ? image : scratch.data();
      float* out = y.ptr<float>(n);
      // Work items: (channel block, output row); OpenCV's threads take stripes of them.
      const int items = w_.blocks * out_h;
      cv::parallel_for_(
          cv::Range(0, items),
          [&](const cv::Range& range) {
            for (int k = range.start; k < range.end;) {
              const int block = k / out_h;
              const int row = k % out_h;
              const int rows = std::min(out_h - row, range.end - k);
              conv::ConvolveRows(g_, w_, padded, padded_h, padded_w, block, row, row + rows, out_h,
                                 out_w, out);
              k += rows;
            }
          },
          std::min(items, 4 * std::max(1, cv::getNumThreads())));
    }
  }

 private:
  conv::Geometry g_;
  conv::PackedWeights w_;
};

std::mutex& RegistryMutex() {
  static std::mutex mutex;
  return mutex;
}

}  // namespace

bool FastConvolutionAvailable() { return conv::ConvKernelAvailable(); }

bool IsFastConvolution(const cv::Ptr<cv::dnn::Layer>& layer) {
  return !layer.dynamicCast<FastConvolutionLayer>().empty();
}

cv::Ptr<cv::dnn::Layer> CreateFastConvolution(LayerParams& params) {
  if (const std::optional<conv::Geometry> g = OurGeometry(params)) {
    return cv::makePtr<FastConvolutionLayer>(params, *g);
  }
  return cv::dnn::ConvolutionLayer::create(params);
}

LayerRunner::LayerRunner(cv::Ptr<cv::dnn::Layer> layer, const cv::Mat& input)
    : layer_(std::move(layer)), inputs_{input} {
  std::vector<MatShape> out_shapes;
  std::vector<MatShape> internal_shapes;
  layer_->getMemoryShapes({MatShape(input.size.p, input.size.p + input.dims)}, 1, out_shapes,
                          internal_shapes);
  outputs_.reserve(out_shapes.size());
  for (const MatShape& s : out_shapes) outputs_.emplace_back(s, CV_32F);
  internals_.reserve(internal_shapes.size());
  for (const MatShape& s : internal_shapes) internals_.emplace_back(s, CV_32F);
  layer_->finalize(cv::InputArrayOfArrays(inputs_), cv::OutputArrayOfArrays(outputs_));
}

const cv::Mat& LayerRunner::Forward() {
  layer_->forward(inputs_, outputs_, internals_);
  return outputs_.at(0);
}

ConvolutionScope::ConvolutionScope(bool fast) : lock_(RegistryMutex()), fast_(fast) {
  if (fast_ && !FastConvolutionAvailable()) {
    throw std::logic_error(
        "ConvolutionScope: this CPU lacks AVX-512F, which our convolution needs");
  }
  if (fast_) cv::dnn::LayerFactory::registerLayer("Convolution", CreateFastConvolution);
}

ConvolutionScope::~ConvolutionScope() {
  if (fast_) cv::dnn::LayerFactory::unregisterLayer("Convolution");
}

}  // namespace cranepick::detection
