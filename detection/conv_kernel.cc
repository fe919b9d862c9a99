// The AVX-512F kernel of conv_kernel.h. Only the functions marked CRANEPICK_AVX512 are compiled for
// AVX-512F (a function attribute, not a flag for the whole file: inline functions of the standard
// library instantiated here stay plain x86-64, so the linker cannot hand an AVX-512 copy of them
// to the rest of the program); none of them may run before ConvKernelAvailable() said yes.
//
// Vectorised over output channels: a block of 32 channels is two registers, and kPixels output
// pixels of one row are computed together (2 · kPixels accumulators). For each (input channel,
// kernel row, kernel column) the block's 32 weights are two loads, and each pixel's input value
// one broadcast feeding two FMAs; stride and dilation are only the addresses of the broadcasts,
// so one kernel serves every geometry.

#include "detection/conv_kernel.h"

#include <algorithm>
#include <array>
#include <cstddef>
#include <utility>

#include <immintrin.h>

#define CRANEPICK_AVX512 __attribute__((target("avx512f")))

namespace cranepick::detection::conv {
namespace {

constexpr int kPixels = 12;  // 24 accumulators + 2 weights + 1 broadcast of the 32 registers

template <int N>
CRANEPICK_AVX512 void Block(const Geometry& g, const float* block_weights, const float* padded,
                            int padded_h, int padded_w, int out_y, int out_x, float* tile) {
  __m512 lo[N];
  __m512 hi[N];
  const __m512 bias_lo = _mm512_loadu_ps(block_weights);
  const __m512 bias_hi = _mm512_loadu_ps(block_weights + 16);
  // Unrolled, so that the accumulators stay in registers (GCC leaves this loop rolled at -O2).
#pragma GCC unroll 16
  for (int t = 0; t < N; ++t) {
    lo[t] = bias_lo;
    hi[t] = bias_hi;
  }
  const float* w = block_weights + kChannelBlock;
  const std::size_t plane = static_cast<std::size_t>(padded_h) * padded_w;
  const int x0 = out_x * g.stride_w;
  for (int c = 0; c < g.cin; ++c) {
    const float* in = padded + c * plane;
    for (int i = 0; i < g.kernel_h; ++i) {
      const float* row =
          in + static_cast<std::size_t>(out_y * g.stride_h + i * g.dilation_h) * padded_w + x0;
      for (int j = 0; j < g.kernel_w; ++j, w += kChannelBlock) {
        const __m512 w_lo = _mm512_loadu_ps(w);
        const __m512 w_hi = _mm512_loadu_ps(w + 16);
        const float* px = row + static_cast<std::ptrdiff_t>(j * g.dilation_w);
#pragma GCC unroll 16
        for (int t = 0; t < N; ++t) {
          const __m512 v = _mm512_set1_ps(px[static_cast<std::ptrdiff_t>(t * g.stride_w)]);
          lo[t] = _mm512_fmadd_ps(w_lo, v, lo[t]);
          hi[t] = _mm512_fmadd_ps(w_hi, v, hi[t]);
        }
      }
    }
  }
#pragma GCC unroll 16
  for (int t = 0; t < N; ++t) {
    float* lanes = tile + static_cast<std::ptrdiff_t>(t) * kChannelBlock;
    _mm512_storeu_ps(lanes, lo[t]);
    _mm512_storeu_ps(lanes + 16, hi[t]);
  }
}

using BlockFn = void (*)(const Geometry&, const float*, const float*, int, int, int, int, float*);

template <int... N>
constexpr auto MakeBlockTable(std::integer_sequence<int, N...> /*unused*/) {
  return std::array<BlockFn, sizeof...(N)>{&Block<N + 1>...};
}

// Block<n> for n = 1 … kPixels, by n - 1: the last pixels of a row are a shorter block.
constexpr auto kBlocks = MakeBlockTable(std::make_integer_sequence<int, kPixels>{});

}  // namespace

CRANEPICK_AVX512 void ConvolveRows(const Geometry& g, const PackedWeights& w, const float* padded,
                                   int padded_h, int padded_w, int block, int row_begin,
                                   int row_end, int out_h, int out_w, float* out) {
  alignas(64) float tile[kPixels * kChannelBlock];
  const float* block_weights = w.data.data() + static_cast<std::size_t>(block) * w.block_floats;
  const int first = block * kChannelBlock;
  const int channels = std::min(kChannelBlock, g.cout - first);
  const std::size_t out_plane = static_cast<std::size_t>(out_h) * out_w;
  for (int y = row_begin; y < row_end; ++y) {
    for (int x = 0; x < out_w; x += kPixels) {
      const int n = std::min(kPixels, out_w - x);
      kBlocks[static_cast<std::size_t>(n - 1)](g, block_weights, padded, padded_h, padded_w, y, x,
                                               tile);
      float* dst = out + first * out_plane + static_cast<std::size_t>(y) * out_w + x;
      for (int c = 0; c < channels; ++c, dst += out_plane) {
        for (int t = 0; t < n; ++t) dst[t] = tile[t * kChannelBlock + c];
      }
    }
  }
}

bool ConvKernelAvailable() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") != 0;
}

PackedWeights Pack(const Geometry& g, const float* weights, const float* bias) {
  PackedWeights p;
  p.blocks = (g.cout + kChannelBlock - 1) / kChannelBlock;
  const std::size_t taps = static_cast<std::size_t>(g.cin) * g.kernel_h * g.kernel_w;
  p.block_floats = (taps + 1) * kChannelBlock;
  p.data.assign(static_cast<std::size_t>(p.blocks) * p.block_floats, 0.0f);
  for (int o = 0; o < g.cout; ++o) {
    float* block = p.data.data() + static_cast<std::size_t>(o / kChannelBlock) * p.block_floats;
    const int lane = o % kChannelBlock;
    if (bias != nullptr) block[lane] = bias[o];
    for (std::size_t k = 0; k < taps; ++k) {
      block[(k + 1) * kChannelBlock + lane] = weights[static_cast<std::size_t>(o) * taps + k];
    }
  }
  return p;
}

}  // namespace cranepick::detection::conv
