// nn/kernels_ref.cpp — the naive reference kernels (nn::ref::*): the specification every
// optimized kernel is tested against. Plain loops in the order of the definitions, double
// accumulation so the reference is itself accurate to ~1e-7 relative; no speed concerns.
//
// Index conventions (TF, NHWC, batch 1):
//   conv2d:            out[oy][ox][o] = sum_{ky,kx,i} in[oy*sh - pt + ky*dh][ox*sw - pl + kx*dw][i]
//                                       * W[ky][kx][i][o]      (out-of-range input = 0)
//   depthwise_conv2d:  out[oy][ox][c*M + m] = sum_{ky,kx} in[..same..][c] * W[ky][kx][c][m]
//   conv2d_transpose:  the adjoint of conv2d: in_grad[iy][ix][i] = sum over (oy, ox, ky, kx) with
//                      iy = oy*sh - pt + ky*dh, ix = ox*sw - pl + kx*dw of
//                      W[ky][kx][i][o] * out_grad[oy][ox][o]
//   matmul:            out[r][n] = sum_k in[r][k] * W[k][n]
// then + bias, then the activation.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "nn/kernels.h"

namespace mtc {
namespace nn {
namespace ref {

namespace {
inline float act1(Activation act, const float* alpha, int c, float v) {
  switch (act) {
    case Activation::None: return v;
    case Activation::Relu: return v > 0.f ? v : 0.f;
    case Activation::Relu6: return std::min(std::max(v, 0.f), 6.f);
    case Activation::Prelu: return v >= 0.f ? v : alpha[c] * v;
    case Activation::Sigmoid: return float(1.0 / (1.0 + std::exp(-double(v))));
    case Activation::Tanh: return float(std::tanh(double(v)));
  }
  return v;
}
}  // namespace

void activate(Activation act, const float* prelu_alpha, int channels, float* data, size_t n) {
  if (act == Activation::None) return;
  const size_t ch = channels > 0 ? size_t(channels) : 1;
  for (size_t i = 0; i < n; ++i) data[i] = act1(act, prelu_alpha, int(i % ch), data[i]);
}

void conv2d(const Conv2DParams& p, const float* input, const float* hwio, const float* bias,
            float* output) {
  for (int oy = 0; oy < p.out_h; ++oy)
    for (int ox = 0; ox < p.out_w; ++ox)
      for (int o = 0; o < p.out_c; ++o) {
        double acc = bias ? double(bias[o]) : 0.0;
        for (int ky = 0; ky < p.kernel_h; ++ky) {
          const int iy = oy * p.stride_h - p.pad_top + ky * p.dilation_h;
          if (iy < 0 || iy >= p.in_h) continue;
          for (int kx = 0; kx < p.kernel_w; ++kx) {
            const int ix = ox * p.stride_w - p.pad_left + kx * p.dilation_w;
            if (ix < 0 || ix >= p.in_w) continue;
            const float* in = input + (size_t(iy) * p.in_w + ix) * p.in_c;
            const float* w = hwio + (size_t(ky) * p.kernel_w + kx) * p.in_c * p.out_c + o;
            for (int i = 0; i < p.in_c; ++i) acc += double(in[i]) * double(w[size_t(i) * p.out_c]);
          }
        }
        output[(size_t(oy) * p.out_w + ox) * p.out_c + o] =
            act1(p.act, p.prelu_alpha, o, float(acc));
      }
}

void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* hwcm,
                      const float* bias, float* output) {
  const int M = p.multiplier;
  const int oc = p.in_c * M;
  for (int oy = 0; oy < p.out_h; ++oy)
    for (int ox = 0; ox < p.out_w; ++ox)
      for (int c = 0; c < p.in_c; ++c)
        for (int m = 0; m < M; ++m) {
          const int o = c * M + m;
          double acc = bias ? double(bias[o]) : 0.0;
          for (int ky = 0; ky < p.kernel_h; ++ky) {
            const int iy = oy * p.stride_h - p.pad_top + ky * p.dilation_h;
            if (iy < 0 || iy >= p.in_h) continue;
            for (int kx = 0; kx < p.kernel_w; ++kx) {
              const int ix = ox * p.stride_w - p.pad_left + kx * p.dilation_w;
              if (ix < 0 || ix >= p.in_w) continue;
              acc += double(input[(size_t(iy) * p.in_w + ix) * p.in_c + c]) *
                     double(hwcm[(size_t(ky) * p.kernel_w + kx) * oc + o]);
            }
          }
          output[(size_t(oy) * p.out_w + ox) * oc + o] = act1(p.act, p.prelu_alpha, o, float(acc));
        }
}

void conv2d_transpose(const Conv2DParams& p, const float* input, const float* hwio,
                      const float* bias, float* output) {
  // Accumulate in double over the scatter of every input cell, then round once.
  // Written as a gather per output cell (no scratch buffer): for output (iy, ix) find every
  // (ky, oy) with oy*sh - pt + ky*dh == iy.
  for (int iy = 0; iy < p.in_h; ++iy)
    for (int ix = 0; ix < p.in_w; ++ix)
      for (int i = 0; i < p.in_c; ++i) {
        double acc = bias ? double(bias[i]) : 0.0;
        for (int ky = 0; ky < p.kernel_h; ++ky) {
          const int ny = iy + p.pad_top - ky * p.dilation_h;
          if (ny < 0 || ny % p.stride_h) continue;
          const int oy = ny / p.stride_h;
          if (oy >= p.out_h) continue;
          for (int kx = 0; kx < p.kernel_w; ++kx) {
            const int nx = ix + p.pad_left - kx * p.dilation_w;
            if (nx < 0 || nx % p.stride_w) continue;
            const int ox = nx / p.stride_w;
            if (ox >= p.out_w) continue;
            const float* g = input + (size_t(oy) * p.out_w + ox) * p.out_c;
            const float* w = hwio + ((size_t(ky) * p.kernel_w + kx) * p.in_c + i) * p.out_c;
            for (int o = 0; o < p.out_c; ++o) acc += double(g[o]) * double(w[o]);
          }
        }
        output[(size_t(iy) * p.in_w + ix) * p.in_c + i] = act1(p.act, p.prelu_alpha, i, float(acc));
      }
}

void matmul(const MatMulParams& p, const float* input, const float* kn, const float* bias,
            float* output) {
  for (int r = 0; r < p.rows; ++r)
    for (int n = 0; n < p.cols; ++n) {
      double acc = bias ? double(bias[n]) : 0.0;
      for (int k = 0; k < p.inner; ++k)
        acc += double(input[size_t(r) * p.inner + k]) * double(kn[size_t(k) * p.cols + n]);
      output[size_t(r) * p.cols + n] = act1(p.act, p.prelu_alpha, n, float(acc));
    }
}

void max_pool(const PoolParams& p, const float* input, float* output) {
  const int C = p.channels;
  for (int oy = 0; oy < p.out_h; ++oy)
    for (int ox = 0; ox < p.out_w; ++ox)
      for (int c = 0; c < C; ++c) {
        float best = -std::numeric_limits<float>::infinity();
        for (int ky = 0; ky < p.kernel_h; ++ky) {
          const int iy = oy * p.stride_h - p.pad_top + ky;
          if (iy < 0 || iy >= p.in_h) continue;
          for (int kx = 0; kx < p.kernel_w; ++kx) {
            const int ix = ox * p.stride_w - p.pad_left + kx;
            if (ix < 0 || ix >= p.in_w) continue;
            best = std::max(best, input[(size_t(iy) * p.in_w + ix) * C + c]);
          }
        }
        output[(size_t(oy) * p.out_w + ox) * C + c] = best;
      }
}

void resize_bilinear(const ResizeParams& p, const float* input, float* output) {
  // TF ResizeBilinear: scale = (in - 1) / (out - 1) with align_corners (and out > 1), else
  // in / out. Source coordinate: (o + 0.5) * scale - 0.5 with half_pixel_centers, else o * scale.
  // Neighbours floor/ceil clamped to the image, weight = src - floor(src).
  const auto scale = [&](int in, int out) -> float {
    return (p.align_corners && out > 1) ? float(in - 1) / float(out - 1) : float(in) / float(out);
  };
  const float sy = scale(p.in_h, p.out_h), sx = scale(p.in_w, p.out_w);
  const int C = p.channels;
  for (int oy = 0; oy < p.out_h; ++oy) {
    const float fy = p.half_pixel_centers ? (float(oy) + 0.5f) * sy - 0.5f : float(oy) * sy;
    const float fly = std::floor(fy);
    const int y0 = std::max(int(fly), 0), y1 = std::min(int(std::ceil(fy)), p.in_h - 1);
    const float ly = fy - fly;
    for (int ox = 0; ox < p.out_w; ++ox) {
      const float fx = p.half_pixel_centers ? (float(ox) + 0.5f) * sx - 0.5f : float(ox) * sx;
      const float flx = std::floor(fx);
      const int x0 = std::max(int(flx), 0), x1 = std::min(int(std::ceil(fx)), p.in_w - 1);
      const float lx = fx - flx;
      for (int c = 0; c < C; ++c) {
        const float tl = input[(size_t(y0) * p.in_w + x0) * C + c];
        const float tr = input[(size_t(y0) * p.in_w + x1) * C + c];
        const float bl = input[(size_t(y1) * p.in_w + x0) * C + c];
        const float br = input[(size_t(y1) * p.in_w + x1) * C + c];
        const float top = tl + (tr - tl) * lx;
        const float bot = bl + (br - bl) * lx;
        output[(size_t(oy) * p.out_w + ox) * C + c] = top + (bot - top) * ly;
      }
    }
  }
}

}  // namespace ref
}  // namespace nn
}  // namespace mtc
