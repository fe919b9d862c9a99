#pragma once
// A direct 2-D convolution with AVX-512F kernels (fast_convolution.h puts it behind OpenCV DNN's
// Convolution layers: OpenCV 4.6's own convolution has AVX2 kernels at most). ConvolveRows runs
// AVX-512F instructions: call it only where ConvKernelAvailable() is true.

#include <cstddef>
#include <vector>

namespace cranepick::detection::conv {

/// One convolution's shape: group 1, NCHW in and out, weights (cout, cin, kernel_h, kernel_w).
struct Geometry {
  int cin = 0, cout = 0;
  int kernel_h = 1, kernel_w = 1;
  int stride_h = 1, stride_w = 1;
  int dilation_h = 1, dilation_w = 1;
  int pad_top = 0, pad_left = 0, pad_bottom = 0, pad_right = 0;

  /// The output's height / width for an input of `in_h` / `in_w`; < 1 when the kernel does not fit.
  [[nodiscard]] int OutHeight(int in_h) const {
    return (in_h + pad_top + pad_bottom - dilation_h * (kernel_h - 1) - 1) / stride_h + 1;
  }
  [[nodiscard]] int OutWidth(int in_w) const {
    return (in_w + pad_left + pad_right - dilation_w * (kernel_w - 1) - 1) / stride_w + 1;
  }
};

/// Output channels computed together: two AVX-512 registers of 16.
inline constexpr int kChannelBlock = 32;

/// The weights and bias rearranged for the kernel: per block of kChannelBlock output channels,
/// the bias (kChannelBlock floats) and then, for each (input channel, kernel row, kernel column),
/// the block's kChannelBlock weights; channels past `cout` are zero.
struct PackedWeights {
  int blocks = 0;
  std::size_t block_floats = 0;  ///< floats per block, bias included
  std::vector<float> data;
};

/// `weights` (cout · cin · kernel_h · kernel_w floats, row-major) and `bias` (cout floats, or
/// null for none) packed for ConvolveRows.
PackedWeights Pack(const Geometry& g, const float* weights, const float* bias);

/// True when this CPU runs the kernels (AVX-512F).
bool ConvKernelAvailable();

/// One image: `padded` is the input (cin planes of padded_h × padded_w floats) with the
/// geometry's zero padding already around each plane; writes output rows [row_begin, row_end) of
/// channel block `block` into `out` (cout planes of out_h × out_w). AVX-512F only
/// (ConvKernelAvailable).
void ConvolveRows(const Geometry& g, const PackedWeights& w, const float* padded, int padded_h,
                  int padded_w, int block, int row_begin, int row_end, int out_h, int out_w,
                  float* out);

}  // namespace cranepick::detection::conv
