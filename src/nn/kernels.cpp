// nn/kernels.cpp — weight packing and the dispatchers nn::* (see kernels.h).
//
// FIRST VERSION: packing is a plain copy of the TF layout and every dispatcher runs the
// reference kernel on the calling thread. This exists so the graph executor links against
// the final interface; the optimized paths replace the bodies below.
#include <algorithm>
#include <cstring>

#include "nn/kernels.h"

namespace mtc {
namespace nn {

SimdLevel clamp_simd_level(SimdLevel level) {
  static const SimdLevel best = [] {
    SimdLevel b = SimdLevel::Scalar;
#if defined(__x86_64__) || defined(__i386__)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) b = SimdLevel::Avx2;
    if (b == SimdLevel::Avx2 && __builtin_cpu_supports("avx512f") &&
        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq"))
      b = SimdLevel::Avx512;
#endif
    return b;
  }();
  return int(level) < int(best) ? level : best;
}

size_t conv2d_packed_floats(const Conv2DParams& p) {
  return size_t(p.kernel_h) * p.kernel_w * p.in_c * p.out_c;
}
void conv2d_pack_weights(const Conv2DParams& p, const float* hwio, float* packed) {
  std::memcpy(packed, hwio, conv2d_packed_floats(p) * sizeof(float));
}
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel) {
  (void)pool;
  ref::conv2d(p, input, packed, bias, output);
}
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool) {
  conv2d(p, input, packed, bias, output, pool, simd_level());
}

size_t depthwise_packed_floats(const DepthwiseParams& p) {
  return size_t(p.kernel_h) * p.kernel_w * p.in_c * p.multiplier;
}
void depthwise_pack_weights(const DepthwiseParams& p, const float* hwcm, float* packed) {
  std::memcpy(packed, hwcm, depthwise_packed_floats(p) * sizeof(float));
}
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel) {
  (void)pool;
  ref::depthwise_conv2d(p, input, packed, bias, output);
}
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool) {
  depthwise_conv2d(p, input, packed, bias, output, pool, simd_level());
}

size_t conv2d_transpose_packed_floats(const Conv2DParams& p) {
  return size_t(p.kernel_h) * p.kernel_w * p.in_c * p.out_c;
}
void conv2d_transpose_pack_weights(const Conv2DParams& p, const float* hwio, float* packed) {
  std::memcpy(packed, hwio, conv2d_transpose_packed_floats(p) * sizeof(float));
}
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel) {
  (void)pool;
  ref::conv2d_transpose(p, input, packed, bias, output);
}
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool) {
  conv2d_transpose(p, input, packed, bias, output, pool, simd_level());
}

size_t matmul_packed_floats(const MatMulParams& p) { return size_t(p.inner) * p.cols; }
void matmul_pack_weights(const MatMulParams& p, const float* kn, float* packed) {
  std::memcpy(packed, kn, matmul_packed_floats(p) * sizeof(float));
}
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel) {
  (void)pool;
  ref::matmul(p, input, packed, bias, output);
}
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool) {
  matmul(p, input, packed, bias, output, pool, simd_level());
}

void max_pool(const PoolParams& p, const float* input, float* output, ThreadPool* pool) {
  (void)pool;
  ref::max_pool(p, input, output);
}

void resize_bilinear(const ResizeParams& p, const float* input, float* output, ThreadPool* pool) {
  (void)pool;
  ref::resize_bilinear(p, input, output);
}

}  // namespace nn
}  // namespace mtc
