// nn/kernels_internal.h — private to the kernel files: the packed weight layouts and the
// entry points of each instruction-set build of kernels_impl.h.
//
// Packed layouts (identical for every SimdLevel, so one packed buffer serves all paths):
//   conv2d / matmul:   [ceil(out_c / 16)][kh][kw][in_c][16]  — blocks of 16 output channels,
//                      the last block zero-padded (matmul: kh = kw = 1, in_c = inner, out_c = cols);
//                      out_c == 1: plain [kh][kw][in_c] (TF's HWIO), rest of the buffer zero
//   depthwise:         [kh][kw][round_up(in_c * multiplier, 16)] — TF's [kh][kw][c][m] flattened
//                      per tap to the output channel c * multiplier + m, zero-padded per tap
//   conv2d_transpose:  [ceil(p.in_c / 16)][kh][kw][p.out_c][16] — for each tap, the forward
//                      filter transposed so the 16 lanes are the transpose's output channels
#pragma once
#include "nn/kernels.h"

namespace mtc {
namespace nn {

constexpr int kBlock = 16;
inline int round_up16(int n) { return (n + 15) / 16 * 16; }

#define MTC_NN_DECLARE_ISA(ns)                                                                \
  namespace ns {                                                                              \
  void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias, \
              float* output, ThreadPool* pool);                                               \
  void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,     \
                        const float* bias, float* output, ThreadPool* pool);                  \
  void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,        \
                        const float* bias, float* output, ThreadPool* pool);                  \
  void activation(Activation act, const float* alpha, int channels, const float* x, float* y,  \
                  size_t n, ThreadPool* pool);                                                \
  }
MTC_NN_DECLARE_ISA(portable)
MTC_NN_DECLARE_ISA(avx2)    // x86-64 builds only (kernels_conv_avx2.cpp)
MTC_NN_DECLARE_ISA(avx512)  // x86-64 builds only (kernels_conv_avx512.cpp)
MTC_NN_DECLARE_ISA(neon)    // ARM builds only (kernels_conv_neon.cpp)
#undef MTC_NN_DECLARE_ISA

}  // namespace nn
}  // namespace mtc
