// nn/kernels.h — the compute kernels of the network engine, shared by the graph executor
// (nn/graph.*) and the benchmarks.
//
// Data: float32, NHWC with batch 1, rows contiguous: element (y, x, c) of an H x W x C tensor is
// at ((y * W) + x) * C + c. Weights are packed once at load (conv*_pack_*) into a layout the
// optimized kernel likes; the packed buffer is owned by the caller (the net's weight arena).
//
// Every op has two implementations behind the same signature:
//   nn::ref::*   naive loops, the specification (kernels_ref.cpp)
//   nn::*        the dispatcher: picks the optimized path for simd_level() (kernels_fast*.cpp,
//                kernels_*_avx2.cpp, ...), falling back to portable blocked C++.
// Tests compare the two on seeded random inputs across shapes, strides, paddings (test_nn).
//
// Threads: kernels take a ThreadPool* (nullptr = run on the calling thread) and split work into
// tasks whose boundaries never depend on pool->size(), so outputs are bit-identical for any
// thread count. Kernels never allocate.
#pragma once
#include <cstddef>

#include "core/cpu.h"
#include "core/thread_pool.h"

namespace mtc {
namespace nn {

// Fused activation applied after bias (TFJS _FusedConv2D / FusedDepthwiseConv2dNative /
// _FusedMatMul "fused_ops" and the standalone activation ops).
enum class Activation { None = 0, Relu = 1, Relu6 = 2, Prelu = 3, Sigmoid = 4, Tanh = 5 };

struct Conv2DParams {
  int in_h = 0, in_w = 0, in_c = 0;
  int out_h = 0, out_w = 0, out_c = 0;
  int kernel_h = 1, kernel_w = 1;
  int stride_h = 1, stride_w = 1;
  int dilation_h = 1, dilation_w = 1;
  int pad_top = 0, pad_left = 0;  // explicit zero padding; bottom/right follow from out_h/out_w
  Activation act = Activation::None;
  const float* prelu_alpha = nullptr;  // [out_c] when act == Prelu
};

// Regular convolution. Source weights are TF's HWIO: [kernel_h][kernel_w][in_c][out_c].
size_t conv2d_packed_floats(const Conv2DParams& p);  // size of the packed weight buffer
void conv2d_pack_weights(const Conv2DParams& p, const float* hwio, float* packed);
// output[out_h][out_w][out_c] = act(conv(input, W) + bias); bias may be nullptr (zeros).
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool);

struct DepthwiseParams {
  int in_h = 0, in_w = 0, in_c = 0;
  int multiplier = 1;  // out_c = in_c * multiplier
  int out_h = 0, out_w = 0;
  int kernel_h = 3, kernel_w = 3;
  int stride_h = 1, stride_w = 1;
  int dilation_h = 1, dilation_w = 1;
  int pad_top = 0, pad_left = 0;
  Activation act = Activation::None;
  const float* prelu_alpha = nullptr;  // [in_c * multiplier]
};

// Depthwise convolution. Source weights are TF's [kernel_h][kernel_w][in_c][multiplier];
// output channel c * multiplier + m reads input channel c.
size_t depthwise_packed_floats(const DepthwiseParams& p);
void depthwise_pack_weights(const DepthwiseParams& p, const float* hwcm, float* packed);
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool);

// Transposed convolution (TF Conv2DBackpropInput): the gradient of conv2d with the same
// params w.r.t. its input. Here p describes the *forward* conv whose input has the shape of
// our output: p.in_* = our output dims, p.out_* = our input dims. Source weights are the
// forward conv's HWIO filter as TF stores it for Conv2DBackpropInput: [kh][kw][p.in_c][p.out_c].
size_t conv2d_transpose_packed_floats(const Conv2DParams& p);
void conv2d_transpose_pack_weights(const Conv2DParams& p, const float* hwio, float* packed);
// input: [p.out_h][p.out_w][p.out_c]; output: [p.in_h][p.in_w][p.in_c] (+ bias[p.in_c], act).
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool);

struct MatMulParams {
  int rows = 1;      // M (batch rows of the input)
  int inner = 0;     // K
  int cols = 0;      // N
  Activation act = Activation::None;
  const float* prelu_alpha = nullptr;  // [cols]
};
// Source weights are [inner][cols] (TF MatMul with transpose_b = false).
size_t matmul_packed_floats(const MatMulParams& p);
void matmul_pack_weights(const MatMulParams& p, const float* kn, float* packed);
// output[rows][cols] = act(input[rows][inner] * W + bias)
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool);

struct PoolParams {
  int in_h = 0, in_w = 0, channels = 0;
  int out_h = 0, out_w = 0;
  int kernel_h = 2, kernel_w = 2, stride_h = 2, stride_w = 2;
  int pad_top = 0, pad_left = 0;  // padded cells are ignored (TF MaxPool SAME semantics)
};
void max_pool(const PoolParams& p, const float* input, float* output, ThreadPool* pool);

struct ResizeParams {
  int in_h = 0, in_w = 0, channels = 0;
  int out_h = 0, out_w = 0;
  bool align_corners = false;
  bool half_pixel_centers = false;
};
// TF ResizeBilinear semantics for both flags.
void resize_bilinear(const ResizeParams& p, const float* input, float* output, ThreadPool* pool);

// ---- Explicit SIMD level (tests, benchmarks) ----------------------------------------------
// The dispatchers above run at simd_level() (cached at the first call, capped by MTC_SIMD).
// These overloads run one op at a given level instead, clamped to what this CPU supports, so
// one test process can compare every path against nn::ref. The packed weight layout is the
// same for every level, so one packed buffer serves all of them.
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel level);
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel level);
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel level);
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel level);
// The level a request runs at on this CPU: min(level, best the CPU has).
SimdLevel clamp_simd_level(SimdLevel level);

// Elementwise activation for the executor's standalone activation ops: y[i] = act(x[i]),
// PReLU slope alpha[i % channels] (n a multiple of channels when act == Prelu). x may equal y.
// Vectorized like the kernels above (sigmoid/tanh through a polynomial exp, ~1 ulp).
void activation(Activation act, const float* alpha, int channels, const float* x, float* y,
                size_t n, ThreadPool* pool);
void activation(Activation act, const float* alpha, int channels, const float* x, float* y,
                size_t n, ThreadPool* pool, SimdLevel level);

namespace ref {
void conv2d(const Conv2DParams& p, const float* input, const float* hwio, const float* bias,
            float* output);
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* hwcm,
                      const float* bias, float* output);
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* hwio,
                      const float* bias, float* output);
void matmul(const MatMulParams& p, const float* input, const float* kn, const float* bias,
            float* output);
void max_pool(const PoolParams& p, const float* input, float* output);
void resize_bilinear(const ResizeParams& p, const float* input, float* output);
// Applies ACT in place to n values whose channel index is (i % channels).
void activate(Activation act, const float* prelu_alpha, int channels, float* data, size_t n);
}  // namespace ref

}  // namespace nn
}  // namespace mtc
