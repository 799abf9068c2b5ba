// nn/kernels.cpp — weight packing (layouts: kernels_internal.h) and the dispatchers nn::*,
// which pick the AVX-512, AVX2 (x86-64), NEON (ARM) or portable build of kernels_impl.h for the
// requested level;
// plus the portable max_pool, resize_bilinear and the depthwise fallback for multiplier > 1.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "nn/kernels.h"
#include "nn/kernels_internal.h"

namespace mtc {
namespace nn {

SimdLevel clamp_simd_level(SimdLevel level) {
  static const SimdLevel best = [] {
    SimdLevel b = SimdLevel::Scalar;
#if defined(MTC_X86)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) b = SimdLevel::Avx2;
    if (b == SimdLevel::Avx2 && __builtin_cpu_supports("avx512f") &&
        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq"))
      b = SimdLevel::Avx512;
#elif defined(MTC_ARM_NEON)
    b = SimdLevel::Neon;
#endif
    return b;
  }();
  return cap_simd_level(level, best);
}

namespace {
template <class F>
void run_tasks(ThreadPool* pool, int n, F&& f) {
  if (!pool || n <= 1) {
    for (int i = 0; i < n; ++i) f(i);
  } else {
    pool->parallel_for(n, f);
  }
}
inline float act_scalar(Activation act, const float* alpha, int c, float v) {
  switch (act) {
    case Activation::None: return v;
    case Activation::Relu: return v > 0.f ? v : 0.f;
    case Activation::Relu6: return std::min(std::max(v, 0.f), 6.f);
    case Activation::Prelu: return std::max(v, 0.f) + alpha[c] * std::min(v, 0.f);
    case Activation::Sigmoid: return 1.f / (1.f + std::exp(-v));
    case Activation::Tanh: return std::tanh(v);
  }
  return v;
}
}  // namespace

// ---- conv2d ------------------------------------------------------------------------------
size_t conv2d_packed_floats(const Conv2DParams& p) {
  return size_t(round_up16(p.out_c)) * p.kernel_h * p.kernel_w * p.in_c;
}
void conv2d_pack_weights(const Conv2DParams& p, const float* hwio, float* packed) {
  const int NB = round_up16(p.out_c) / kBlock;
  const size_t rows = size_t(p.kernel_h) * p.kernel_w * p.in_c;  // (ky, kx, ic) flattened
  if (p.out_c == 1) {  // dot-product path: the filter as it is
    std::memcpy(packed, hwio, rows * sizeof(float));
    std::memset(packed + rows, 0, (conv2d_packed_floats(p) - rows) * sizeof(float));
    return;
  }
  for (int ob = 0; ob < NB; ++ob)
    for (size_t row = 0; row < rows; ++row)
      for (int l = 0; l < kBlock; ++l) {
        const int o = ob * kBlock + l;
        packed[(size_t(ob) * rows + row) * kBlock + l] =
            o < p.out_c ? hwio[row * p.out_c + o] : 0.f;
      }
}
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel level) {
  switch (clamp_simd_level(level)) {
#if defined(MTC_X86)
    case SimdLevel::Avx512: return avx512::conv2d(p, input, packed, bias, output, pool);
    case SimdLevel::Avx2: return avx2::conv2d(p, input, packed, bias, output, pool);
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: return neon::conv2d(p, input, packed, bias, output, pool);
#endif
    default: break;
  }
  portable::conv2d(p, input, packed, bias, output, pool);
}
void conv2d(const Conv2DParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool) {
  conv2d(p, input, packed, bias, output, pool, simd_level());
}

// ---- depthwise -----------------------------------------------------------------------------
size_t depthwise_packed_floats(const DepthwiseParams& p) {
  return size_t(p.kernel_h) * p.kernel_w * round_up16(p.in_c * p.multiplier);
}
void depthwise_pack_weights(const DepthwiseParams& p, const float* hwcm, float* packed) {
  const int oc = p.in_c * p.multiplier, ocp = round_up16(oc);
  const int taps = p.kernel_h * p.kernel_w;
  for (int t = 0; t < taps; ++t)
    for (int o = 0; o < ocp; ++o)
      packed[size_t(t) * ocp + o] = o < oc ? hwcm[size_t(t) * oc + o] : 0.f;
}
namespace {
// Channel multiplier > 1 (not used by the shipped nets): plain loops over the packed layout.
void depthwise_multiplier(const DepthwiseParams& p, const float* input, const float* packed,
                          const float* bias, float* output, ThreadPool* pool) {
  const int M = p.multiplier, oc = p.in_c * M, ocp = round_up16(oc);
  run_tasks(pool, p.out_h, [&](int oy) {
    for (int ox = 0; ox < p.out_w; ++ox) {
      float* out = output + (size_t(oy) * p.out_w + ox) * oc;
      for (int o = 0; o < oc; ++o) out[o] = bias ? bias[o] : 0.f;
      for (int ky = 0; ky < p.kernel_h; ++ky) {
        const int iy = oy * p.stride_h - p.pad_top + ky * p.dilation_h;
        if (iy < 0 || iy >= p.in_h) continue;
        for (int kx = 0; kx < p.kernel_w; ++kx) {
          const int ix = ox * p.stride_w - p.pad_left + kx * p.dilation_w;
          if (ix < 0 || ix >= p.in_w) continue;
          const float* in = input + (size_t(iy) * p.in_w + ix) * p.in_c;
          const float* w = packed + (size_t(ky) * p.kernel_w + kx) * ocp;
          for (int o = 0; o < oc; ++o) out[o] += in[o / M] * w[o];
        }
      }
      for (int o = 0; o < oc; ++o) out[o] = act_scalar(p.act, p.prelu_alpha, o, out[o]);
    }
  });
}
}  // namespace
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel level) {
  if (p.multiplier != 1) return depthwise_multiplier(p, input, packed, bias, output, pool);
  switch (clamp_simd_level(level)) {
#if defined(MTC_X86)
    case SimdLevel::Avx512: return avx512::depthwise_conv2d(p, input, packed, bias, output, pool);
    case SimdLevel::Avx2: return avx2::depthwise_conv2d(p, input, packed, bias, output, pool);
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: return neon::depthwise_conv2d(p, input, packed, bias, output, pool);
#endif
    default: break;
  }
  portable::depthwise_conv2d(p, input, packed, bias, output, pool);
}
void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool) {
  depthwise_conv2d(p, input, packed, bias, output, pool, simd_level());
}

// ---- conv2d_transpose --------------------------------------------------------------------------
size_t conv2d_transpose_packed_floats(const Conv2DParams& p) {
  return size_t(round_up16(p.in_c)) * p.kernel_h * p.kernel_w * p.out_c;
}
void conv2d_transpose_pack_weights(const Conv2DParams& p, const float* hwio, float* packed) {
  const int NB = round_up16(p.in_c) / kBlock;
  const int taps = p.kernel_h * p.kernel_w;
  for (int ib = 0; ib < NB; ++ib)
    for (int t = 0; t < taps; ++t)
      for (int o = 0; o < p.out_c; ++o)
        for (int l = 0; l < kBlock; ++l) {
          const int i = ib * kBlock + l;
          packed[(((size_t(ib) * taps + t) * p.out_c) + o) * kBlock + l] =
              i < p.in_c ? hwio[(size_t(t) * p.in_c + i) * p.out_c + o] : 0.f;
        }
}
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool, SimdLevel level) {
  switch (clamp_simd_level(level)) {
#if defined(MTC_X86)
    case SimdLevel::Avx512: return avx512::conv2d_transpose(p, input, packed, bias, output, pool);
    case SimdLevel::Avx2: return avx2::conv2d_transpose(p, input, packed, bias, output, pool);
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: return neon::conv2d_transpose(p, input, packed, bias, output, pool);
#endif
    default: break;
  }
  portable::conv2d_transpose(p, input, packed, bias, output, pool);
}
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                      const float* bias, float* output, ThreadPool* pool) {
  conv2d_transpose(p, input, packed, bias, output, pool, simd_level());
}

// ---- matmul: a 1x1 convolution over `rows` pixels ----------------------------------------
namespace {
Conv2DParams matmul_as_conv(const MatMulParams& p) {
  Conv2DParams c;
  c.in_h = c.out_h = p.rows;
  c.in_w = c.out_w = 1;
  c.in_c = p.inner;
  c.out_c = p.cols;
  c.act = p.act;
  c.prelu_alpha = p.prelu_alpha;
  return c;
}
}  // namespace
size_t matmul_packed_floats(const MatMulParams& p) {
  return conv2d_packed_floats(matmul_as_conv(p));
}
void matmul_pack_weights(const MatMulParams& p, const float* kn, float* packed) {
  conv2d_pack_weights(matmul_as_conv(p), kn, packed);
}
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool, SimdLevel level) {
  conv2d(matmul_as_conv(p), input, packed, bias, output, pool, level);
}
void matmul(const MatMulParams& p, const float* input, const float* packed, const float* bias,
            float* output, ThreadPool* pool) {
  matmul(p, input, packed, bias, output, pool, simd_level());
}

// ---- activation -------------------------------------------------------------------------
void activation(Activation act, const float* alpha, int channels, const float* x, float* y,
                size_t n, ThreadPool* pool, SimdLevel level) {
  if (act == Activation::None) {
    if (x != y) std::memmove(y, x, n * sizeof(float));
    return;
  }
  if (act == Activation::Prelu && (channels <= 0 || n % size_t(channels) != 0)) {
    for (size_t i = 0; i < n; ++i) y[i] = act_scalar(act, alpha, int(i % size_t(std::max(channels, 1))), x[i]);
    return;
  }
  switch (clamp_simd_level(level)) {
#if defined(MTC_X86)
    case SimdLevel::Avx512: return avx512::activation(act, alpha, channels, x, y, n, pool);
    case SimdLevel::Avx2: return avx2::activation(act, alpha, channels, x, y, n, pool);
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: return neon::activation(act, alpha, channels, x, y, n, pool);
#endif
    default: break;
  }
  portable::activation(act, alpha, channels, x, y, n, pool);
}
void activation(Activation act, const float* alpha, int channels, const float* x, float* y,
                size_t n, ThreadPool* pool) {
  activation(act, alpha, channels, x, y, n, pool, simd_level());
}

// ---- max_pool, resize_bilinear: portable, one task per output row (the inner channel loops
// vectorize); same arithmetic as the reference, so the results are identical to it. -------
void max_pool(const PoolParams& p, const float* input, float* output, ThreadPool* pool) {
  const int C = p.channels;
  const int tasks = double(p.out_h) * p.out_w * C * p.kernel_h * p.kernel_w < 65536.0 ? 1 : p.out_h;
  run_tasks(pool, tasks, [&](int task) {
    const int y0 = tasks == 1 ? 0 : task, y1 = tasks == 1 ? p.out_h : task + 1;
    for (int oy = y0; oy < y1; ++oy)
      for (int ox = 0; ox < p.out_w; ++ox) {
        float* out = output + (size_t(oy) * p.out_w + ox) * C;
        for (int c = 0; c < C; ++c) out[c] = -std::numeric_limits<float>::infinity();
        for (int ky = 0; ky < p.kernel_h; ++ky) {
          const int iy = oy * p.stride_h - p.pad_top + ky;
          if (iy < 0 || iy >= p.in_h) continue;
          for (int kx = 0; kx < p.kernel_w; ++kx) {
            const int ix = ox * p.stride_w - p.pad_left + kx;
            if (ix < 0 || ix >= p.in_w) continue;
            const float* in = input + (size_t(iy) * p.in_w + ix) * C;
            for (int c = 0; c < C; ++c) out[c] = in[c] > out[c] ? in[c] : out[c];
          }
        }
      }
  });
}

constexpr int kResizeCache = 512;  // columns whose weights are precomputed per task (stack)
void resize_bilinear(const ResizeParams& p, const float* input, float* output, ThreadPool* pool) {
  const auto scale = [&](int in, int out) -> float {
    return (p.align_corners && out > 1) ? float(in - 1) / float(out - 1) : float(in) / float(out);
  };
  const float sy = scale(p.in_h, p.out_h), sx = scale(p.in_w, p.out_w);
  const int C = p.channels;
  const int rows_per_task = 8;
  const int tasks = double(p.out_h) * p.out_w * C < 65536.0 ? 1 : (p.out_h + rows_per_task - 1) / rows_per_task;
  run_tasks(pool, tasks, [&](int task) {
    const int r0 = tasks == 1 ? 0 : task * rows_per_task;
    const int r1 = tasks == 1 ? p.out_h : std::min(p.out_h, r0 + rows_per_task);
    // Column neighbours and weights, the same for every row (first kResizeCache columns).
    int xs0[kResizeCache], xs1[kResizeCache];
    float xls[kResizeCache];
    for (int ox = 0; ox < p.out_w && ox < kResizeCache; ++ox) {
      const float fx = p.half_pixel_centers ? (float(ox) + 0.5f) * sx - 0.5f : float(ox) * sx;
      const float flx = std::floor(fx);
      xs0[ox] = std::max(int(flx), 0);
      xs1[ox] = std::min(int(std::ceil(fx)), p.in_w - 1);
      xls[ox] = fx - flx;
    }
    for (int oy = r0; oy < r1; ++oy) {
      const float fy = p.half_pixel_centers ? (float(oy) + 0.5f) * sy - 0.5f : float(oy) * sy;
      const float fly = std::floor(fy);
      const int y0 = std::max(int(fly), 0), y1 = std::min(int(std::ceil(fy)), p.in_h - 1);
      const float ly = fy - fly;
      for (int ox = 0; ox < p.out_w; ++ox) {
        int x0, x1;
        float lx;
        if (ox < kResizeCache) {
          x0 = xs0[ox], x1 = xs1[ox], lx = xls[ox];
        } else {
          const float fx = p.half_pixel_centers ? (float(ox) + 0.5f) * sx - 0.5f : float(ox) * sx;
          const float flx = std::floor(fx);
          x0 = std::max(int(flx), 0), x1 = std::min(int(std::ceil(fx)), p.in_w - 1);
          lx = fx - flx;
        }
        const float* tl = input + (size_t(y0) * p.in_w + x0) * C;
        const float* tr = input + (size_t(y0) * p.in_w + x1) * C;
        const float* bl = input + (size_t(y1) * p.in_w + x0) * C;
        const float* br = input + (size_t(y1) * p.in_w + x1) * C;
        float* out = output + (size_t(oy) * p.out_w + ox) * C;
        for (int c = 0; c < C; ++c) {
          const float top = tl[c] + (tr[c] - tl[c]) * lx;
          const float bot = bl[c] + (br[c] - bl[c]) * lx;
          out[c] = top + (bot - top) * ly;
        }
      }
    }
  });
}

}  // namespace nn
}  // namespace mtc
