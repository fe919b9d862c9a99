#pragma once
// Our convolution behind OpenCV DNN's "Convolution" layers.
//
// OpenCV 4.6's convolution has AVX2 kernels at most; on a CPU with AVX-512F ours (conv_kernel.h)
// runs the shipped graphs 1.7–2.6 times faster (conv-bench, docs/benchmarks.md). The
// graphs stay OpenCV DNN's: it imports them, fuses, plans memory and runs every other layer; a
// net read inside a ConvolutionScope(true) gets our layer for each 2-D, group-1 convolution with
// constant weights and explicit padding, and OpenCV's own for anything else.

#include <mutex>
#include <vector>

#include <opencv2/dnn.hpp>

namespace cranepick::detection {

/// True when this CPU runs our convolution (AVX-512F).
bool FastConvolutionAvailable();

/// The layer for OpenCV DNN's "Convolution" `params`: ours when it can compute them (see the
/// file comment), else OpenCV's ConvolutionLayer. Throws cv::Exception naming the layer for
/// weights that do not fit the parameters, like OpenCV's own layers.
cv::Ptr<cv::dnn::Layer> CreateFastConvolution(cv::dnn::LayerParams& params);

/// True when `layer` is one of ours (CreateFastConvolution), false for OpenCV's and others.
bool IsFastConvolution(const cv::Ptr<cv::dnn::Layer>& layer);

/// One layer run outside a net on an input of one shape (tests, conv-bench): its output and
/// internal blobs allocated and `finalize` called once, at construction.
class LayerRunner final {
 public:
  /// Throws cv::Exception where the layer refuses `input`'s shape.
  LayerRunner(cv::Ptr<cv::dnn::Layer> layer, const cv::Mat& input);
  /// One forward pass; the output, owned by the runner (overwritten by the next pass).
  const cv::Mat& Forward();

 private:
  cv::Ptr<cv::dnn::Layer> layer_;
  std::vector<cv::Mat> inputs_;
  std::vector<cv::Mat> outputs_;
  std::vector<cv::Mat> internals_;
};

/// While alive, nets that OpenCV DNN reads (readNetFromONNX, …; it builds their layers then) get
/// CreateFastConvolution's layers when `fast`, and OpenCV's own when not. OpenCV's layer registry
/// is one for the process: the scopes take turns (a process-wide mutex), so a net read in one
/// scope never gets the other's convolution.
class ConvolutionScope final {
 public:
  /// `fast` on a CPU without AVX-512F is an error of the caller (FastConvolutionAvailable).
  explicit ConvolutionScope(bool fast);
  ~ConvolutionScope();
  ConvolutionScope(const ConvolutionScope&) = delete;
  ConvolutionScope& operator=(const ConvolutionScope&) = delete;

 private:
  std::unique_lock<std::mutex> lock_;
  bool fast_;
};

}  // namespace cranepick::detection
