// nn/kernels_impl.h — the optimized conv2d / depthwise / conv2d_transpose kernels, written once
// against the 16-float vector V of kernels_simd.h and compiled once per instruction set
// (kernels_fast.cpp, kernels_conv_avx2.cpp, kernels_conv_avx512.cpp each define MTC_NN_ISA,
// MTC_NN_NS, and the register tile MTC_NN_MR x MTC_NN_NV, then include this file).
//
// conv2d is an implicit GEMM: C[pixel][oc] = sum over (tap, ic) A[pixel, tap][ic] * W[tap][ic][oc],
// where row (pixel, tap) of A is the input pixel that tap reads, or a row of zeros outside the
// image (explicit padding). The register tile holds MR output pixels x NV blocks of 16 output
// channels; for every (tap, ic) it loads NV weight vectors and broadcasts MR input values.
// Weight layout: kernels_internal.h. Bias, activation and the partial last channel block are
// applied when the tile is stored.
//
// Determinism: every output value is one sequence of FMAs in a fixed order (taps, then input
// channels), whatever the tile or task it falls in, so neither the thread count nor the task
// split changes a bit. Task boundaries depend on the shape only.
//
// No allocation: the only scratch is on the stack (row pointers) plus a static zero row.
#pragma once
#include <type_traits>
#include <cstddef>
#include <cstdint>

#include "nn/kernels_internal.h"
#include "nn/kernels_simd.h"

namespace mtc {
namespace nn {
namespace MTC_NN_NS {

constexpr int kMR = MTC_NN_MR;        // output pixels per register tile
constexpr int kNV = MTC_NN_NV;        // 16-channel blocks per register tile
constexpr int kMaxTaps = 32;          // taps per pass (more: several passes accumulating)
constexpr int kZeroFloats = 4096;     // input channels per pass (the zero row's length)
alignas(64) static const float kZeros[kZeroFloats] = {};

struct Epilogue {
  const float* bias;   // [n_total] or nullptr
  Activation act;
  const float* alpha;  // [n_total] when act == Prelu
  int n_total;         // real channel count (the last block may be partial)
};

inline int lanes_of(int block, int n_total) {
  const int left = n_total - block * kLanes;
  return left < kLanes ? left : kLanes;
}

__attribute__((always_inline)) inline V activate_v(V v, Activation act, const float* alpha, int c0,
                                                   int lanes) {
  switch (act) {
    case Activation::None: return v;
    case Activation::Relu: return vmax(v, vzero());
    case Activation::Relu6: return vmin(vmax(v, vzero()), vset1(6.f));
    case Activation::Prelu: {
      const V a = lanes == kLanes ? vload(alpha + c0) : vloadn(alpha + c0, lanes);
      return vadd(vmax(v, vzero()), vmul(a, vmin(v, vzero())));
    }
    case Activation::Sigmoid: return vsigmoid(v);
    case Activation::Tanh: return vtanh(v);
  }
  return v;
}

// One register tile. arows[t * MR + r] is the input row (K floats) of pixel r for tap t;
// woff[t] the offset of tap t's [K][16] weight slab inside a channel block; blocks are bstride
// floats apart; ob is the first channel block of the tile; outs[r] the output pixel (channel
// 0). first: start from the bias (else from the values in outs). last: activate.
template <int MR, int NV>
void tile(const float* const* arows, const size_t* woff, int ntaps, int K, const float* w,
          size_t bstride, int ob, float* const* outs, const Epilogue& e, bool first, bool last) {
  constexpr int NP = NV * kParts;  // native vectors per pixel row of the tile
  P acc[MR][NP];
#pragma GCC unroll 4
  for (int v = 0; v < NV; ++v) {
    const int lanes = lanes_of(ob + v, e.n_total);
    if (first) {
      P b[kParts];
      vsplit(!e.bias ? vzero()
             : lanes == kLanes ? vload(e.bias + (ob + v) * kLanes)
                               : vloadn(e.bias + (ob + v) * kLanes, lanes), b);
#pragma GCC unroll 16
      for (int r = 0; r < MR; ++r)
#pragma GCC unroll 4
        for (int q = 0; q < kParts; ++q) acc[r][v * kParts + q] = b[q];
    } else {
#pragma GCC unroll 16
      for (int r = 0; r < MR; ++r) vsplit(vloadn(outs[r] + (ob + v) * kLanes, lanes), &acc[r][v * kParts]);
    }
  }
  const float* wb = w + size_t(ob) * bstride;
  for (int t = 0; t < ntaps; ++t) {
    const float* a[MR];
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) a[r] = arows[t * MR + r];
    const float* wt = wb + woff[t];
    for (int k = 0; k < K; ++k) {
      P wv[NP];
#pragma GCC unroll 8
      for (int j = 0; j < NP; ++j)
        wv[j] = pload(wt + (j / kParts) * bstride + size_t(k) * kLanes + (j % kParts) * kPartLanes);
#pragma GCC unroll 16
      for (int r = 0; r < MR; ++r) {
        const P x = pset1(a[r][k]);
#pragma GCC unroll 8
        for (int j = 0; j < NP; ++j) acc[r][j] = pfma(x, wv[j], acc[r][j]);
      }
    }
  }
#pragma GCC unroll 4
  for (int v = 0; v < NV; ++v) {
    const int lanes = lanes_of(ob + v, e.n_total);
    const int c0 = (ob + v) * kLanes;
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) {
      const V sum = vjoin(&acc[r][v * kParts]);
      const V o = last ? activate_v(sum, e.act, e.alpha, c0, lanes) : sum;
      if (lanes == kLanes) vstore(outs[r] + c0, o);
      else vstoren(outs[r] + c0, o, lanes);
    }
  }
}

using TileFn = void (*)(const float* const*, const size_t*, int, int, const float*, size_t, int,
                        float* const*, const Epilogue&, bool, bool);

template <int NV>
TileFn pick_tile(int mr) {
  switch (mr) {
#define MTC_CASE(n) \
  case n:           \
    if constexpr (n <= kMR) return &tile<n, NV>; else break;
    MTC_CASE(1) MTC_CASE(2) MTC_CASE(3) MTC_CASE(4) MTC_CASE(5) MTC_CASE(6)
    MTC_CASE(7) MTC_CASE(8) MTC_CASE(9) MTC_CASE(10) MTC_CASE(11) MTC_CASE(12)
    MTC_CASE(13) MTC_CASE(14)
#undef MTC_CASE
    default: break;
  }
  return nullptr;
}

inline TileFn pick(int mr, int nv) {
  if constexpr (kNV >= 2) {
    if (nv >= 2) return pick_tile<2>(mr);
  }
  (void)nv;
  return pick_tile<1>(mr);
}

template <class F>
void run_tasks(ThreadPool* pool, int n, F&& f) {
  if (!pool || n <= 1) {
    for (int i = 0; i < n; ++i) f(i);
  } else {
    pool->parallel_for(n, f);
  }
}

// Splits M rows x NB channel blocks into tasks: fixed pixel tiles, channel chunks added until
// there are enough tasks to share; tiny problems stay one task. Depends on the shape only.
struct Split {
  int m_tile, m_tiles, nb_chunk, n_chunks;
  int count() const { return m_tiles * n_chunks; }
};
inline Split split_work(int M, int NB, double fmas) {
  Split s;
  s.m_tile = kMR * ((64 + kMR - 1) / kMR);
  s.m_tiles = (M + s.m_tile - 1) / s.m_tile;
  s.n_chunks = 1;
  while (s.m_tiles * s.n_chunks < 16 && NB >= 2 * kNV * s.n_chunks) s.n_chunks *= 2;
  s.nb_chunk = (NB + s.n_chunks - 1) / s.n_chunks;
  s.nb_chunk = (s.nb_chunk + kNV - 1) / kNV * kNV;
  s.n_chunks = (NB + s.nb_chunk - 1) / s.nb_chunk;
  if (fmas < 65536.0) {  // too small to be worth waking a thread
    s.m_tile = M;
    s.m_tiles = 1;
    s.nb_chunk = NB;
    s.n_chunks = 1;
  }
  return s;
}

// One output channel (segmentation heads, 1-column matmuls): the GEMM tile would waste 15 of 16
// lanes, so each output pixel is a dot product over its valid taps, vectorized along the
// contiguous (kx, ic) run of each kernel row; weights packed as plain [kh][kw][in_c]. Per pixel:
// lane partial sums in a fixed order, then a fixed-order horizontal sum.
inline V dot_run(const float* a, const float* w, int len, V acc) {
  int i = 0;
  for (; i + kLanes <= len; i += kLanes) acc = vfma(vload(a + i), vload(w + i), acc);
  if (i < len) acc = vfma(vloadn(a + i, len - i), vloadn(w + i, len - i), acc);
  return acc;
}
void conv2d_single(const Conv2DParams& p, const float* input, const float* packed,
                   const float* bias, float* output, ThreadPool* pool) {
  const int C = p.in_c, KW = p.kernel_w;
  const double fmas = double(p.out_h) * p.out_w * p.kernel_h * KW * C;
  const int tasks = fmas < 65536.0 ? 1 : p.out_h;
  run_tasks(pool, tasks, [&](int task) {
    const int y0 = tasks == 1 ? 0 : task, y1 = tasks == 1 ? p.out_h : task + 1;
    for (int oy = y0; oy < y1; ++oy)
      for (int ox = 0; ox < p.out_w; ++ox) {
        V acc = vzero();
        const int ix0 = ox * p.stride_w - p.pad_left;
        int kx0 = 0, kx1 = KW;
        while (kx0 < KW && ix0 + kx0 * p.dilation_w < 0) ++kx0;
        while (kx1 > kx0 && ix0 + (kx1 - 1) * p.dilation_w >= p.in_w) --kx1;
        for (int ky = 0; ky < p.kernel_h; ++ky) {
          const int iy = oy * p.stride_h - p.pad_top + ky * p.dilation_h;
          if (iy < 0 || iy >= p.in_h || kx0 >= kx1) continue;
          const float* w = packed + (size_t(ky) * KW + kx0) * C;
          const float* a = input + (size_t(iy) * p.in_w + ix0 + kx0 * p.dilation_w) * C;
          if (p.dilation_w == 1) {
            acc = dot_run(a, w, (kx1 - kx0) * C, acc);
          } else {
            for (int kx = kx0; kx < kx1; ++kx)
              acc = dot_run(a + size_t(kx - kx0) * p.dilation_w * C, w + size_t(kx - kx0) * C, C, acc);
          }
        }
        const float sum = vhsum(acc) + (bias ? bias[0] : 0.f);
        const V o = activate_v(vset1(sum), p.act, p.prelu_alpha, 0, 1);
        vstoren(output + size_t(oy) * p.out_w + ox, o, 1);
      }
  });
}

void conv2d(const Conv2DParams& p, const float* input, const float* packed,
                   const float* bias, float* output, ThreadPool* pool) {
  if (p.out_c == 1) return conv2d_single(p, input, packed, bias, output, pool);
  const int M = p.out_h * p.out_w;
  const int NB = (p.out_c + kLanes - 1) / kLanes;
  const int K = p.in_c;
  const int taps = p.kernel_h * p.kernel_w;
  const size_t bstride = size_t(taps) * K * kLanes;
  const Epilogue e{bias, p.act, p.prelu_alpha, p.out_c};
  const Split s = split_work(M, NB, double(M) * NB * kLanes * K * taps);
  const int tap_passes = (taps + kMaxTaps - 1) / kMaxTaps;
  const int k_passes = (K + kZeroFloats - 1) / kZeroFloats;
  const bool pointwise = taps == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_top == 0 &&
                         p.pad_left == 0 && p.in_w == p.out_w && p.in_h >= p.out_h;
  run_tasks(pool, s.count(), [&](int task) {
    const int mt = task / s.n_chunks, nc = task % s.n_chunks;
    const int m0 = mt * s.m_tile, m1 = m0 + s.m_tile < M ? m0 + s.m_tile : M;
    const int b0 = nc * s.nb_chunk, b1 = b0 + s.nb_chunk < NB ? b0 + s.nb_chunk : NB;
    const float* arows[kMaxTaps * kMR];
    size_t woff[kMaxTaps];
    float* outs[kMR];
    int oy[kMR], ox[kMR];
    for (int m = m0; m < m1; m += kMR) {
      const int mr = m1 - m < kMR ? m1 - m : kMR;
      oy[0] = m / p.out_w;
      ox[0] = m % p.out_w;
      for (int r = 1; r < mr; ++r) {
        oy[r] = oy[r - 1];
        ox[r] = ox[r - 1] + 1;
        if (ox[r] == p.out_w) ox[r] = 0, ++oy[r];
      }
      for (int r = 0; r < mr; ++r) outs[r] = output + size_t(m + r) * p.out_c;
      if (pointwise) {  // 1x1, stride 1, no padding: pixel m reads input pixel m
        for (int kp = 0; kp < k_passes; ++kp) {
          const int k0 = kp * kZeroFloats;
          const int kn = K - k0 < kZeroFloats ? K - k0 : kZeroFloats;
          woff[0] = size_t(k0) * kLanes;
          for (int r = 0; r < mr; ++r) arows[r] = input + size_t(m + r) * K + k0;
          for (int b = b0; b < b1; b += kNV) {
            const int nv = b1 - b < kNV ? b1 - b : kNV;
            pick(mr, nv)(arows, woff, 1, kn, packed, bstride, b, outs, e, kp == 0,
                         kp == k_passes - 1);
          }
        }
        continue;
      }
      for (int kp = 0; kp < k_passes; ++kp) {
        const int k0 = kp * kZeroFloats;
        const int kn = K - k0 < kZeroFloats ? K - k0 : kZeroFloats;
        for (int tp = 0; tp < tap_passes; ++tp) {
          const int t0 = tp * kMaxTaps, t1 = t0 + kMaxTaps < taps ? t0 + kMaxTaps : taps;
          for (int t = t0; t < t1; ++t) {
            const int ky = t / p.kernel_w, kx = t % p.kernel_w;
            woff[t - t0] = (size_t(t) * K + k0) * kLanes;
            for (int r = 0; r < mr; ++r) {
              const int iy = oy[r] * p.stride_h - p.pad_top + ky * p.dilation_h;
              const int ix = ox[r] * p.stride_w - p.pad_left + kx * p.dilation_w;
              arows[(t - t0) * mr + r] =
                  (iy < 0 || iy >= p.in_h || ix < 0 || ix >= p.in_w)
                      ? kZeros
                      : input + (size_t(iy) * p.in_w + ix) * K + k0;
            }
          }
          const bool first = kp == 0 && tp == 0;
          const bool last = kp == k_passes - 1 && tp == tap_passes - 1;
          for (int b = b0; b < b1; b += kNV) {
            const int nv = b1 - b < kNV ? b1 - b : kNV;
            pick(mr, nv)(arows, woff, t1 - t0, kn, packed, bstride, b, outs, e, first, last);
          }
        }
      }
    }
  });
}

// Transposed convolution as a gather (see kernels.h for the shapes): output pixel (iy, ix)
// sums, over taps with iy = oy*sh - pt + ky*dh and ix = ox*sw - pl + kx*dw, the input pixel
// (oy, ox) times that tap's filter. Pixels of one output row with equal ix mod sw share their
// tap set, so they are tiled together; an (oy, ox) off the input reads the zero row.
void conv2d_transpose(const Conv2DParams& p, const float* input, const float* packed,
                             const float* bias, float* output, ThreadPool* pool) {
  const int OH = p.in_h, OW = p.in_w, OC = p.in_c;  // our output
  const int K = p.out_c;                           // our input channels
  const int NB = (OC + kLanes - 1) / kLanes;
  const int taps = p.kernel_h * p.kernel_w;
  const size_t bstride = size_t(taps) * K * kLanes;
  const Epilogue e{bias, p.act, p.prelu_alpha, OC};
  const int k_passes = (K + kZeroFloats - 1) / kZeroFloats;
  const int tasks = double(OH) * OW * OC * K * taps < 65536.0 ? 1 : OH;
  run_tasks(pool, tasks, [&](int task) {
    const int y0 = tasks == 1 ? 0 : task, y1 = tasks == 1 ? OH : task + 1;
    const float* arows[kMaxTaps * kMR];
    size_t woff[kMaxTaps];
    int tap_ky[kMaxTaps], tap_kx[kMaxTaps];
    float* outs[kMR];
    for (int iy = y0; iy < y1; ++iy) {
      for (int phase = 0; phase < p.stride_w && phase < OW; ++phase) {
        const int cols = (OW - phase + p.stride_w - 1) / p.stride_w;  // pixels of this phase
        for (int j0 = 0; j0 < cols; j0 += kMR) {
          const int mr = cols - j0 < kMR ? cols - j0 : kMR;
          for (int r = 0; r < mr; ++r)
            outs[r] = output + (size_t(iy) * OW + phase + (j0 + r) * p.stride_w) * OC;
          // Taps valid for this row and phase, in (ky, kx) order, in passes of kMaxTaps.
          int t = 0;
          bool first = true;
          int nt = 0;
          auto flush = [&](bool last) {
            for (int kp = 0; kp < k_passes; ++kp) {
              const int k0 = kp * kZeroFloats;
              const int kn = K - k0 < kZeroFloats ? K - k0 : kZeroFloats;
              for (int q = 0; q < nt; ++q) {
                woff[q] = (size_t(tap_ky[q] * p.kernel_w + tap_kx[q]) * K + k0) * kLanes;
                const int oy = (iy + p.pad_top - tap_ky[q] * p.dilation_h) / p.stride_h;
                for (int r = 0; r < mr; ++r) {
                  const int ix = phase + (j0 + r) * p.stride_w;
                  const int ox = (ix + p.pad_left - tap_kx[q] * p.dilation_w) / p.stride_w;
                  const bool ok = ox >= 0 && ox < p.out_w &&
                                  ix + p.pad_left - tap_kx[q] * p.dilation_w >= 0;
                  arows[q * mr + r] = ok ? input + (size_t(oy) * p.out_w + ox) * K + k0 : kZeros;
                }
              }
              const bool f = first && kp == 0, l = last && kp == k_passes - 1;
              for (int b = 0; b < NB; b += kNV) {
                const int nv = NB - b < kNV ? NB - b : kNV;
                pick(mr, nv)(arows, woff, nt, kn, packed, bstride, b, outs, e, f, l);
              }
            }
            first = false;
            nt = 0;
          };
          int total = 0;
          for (int ky = 0; ky < p.kernel_h; ++ky) {
            const int ny = iy + p.pad_top - ky * p.dilation_h;
            if (ny < 0 || ny % p.stride_h || ny / p.stride_h >= p.out_h) continue;
            for (int kx = 0; kx < p.kernel_w; ++kx) {
              const int nx = phase + p.pad_left - kx * p.dilation_w;
              if (((nx % p.stride_w) + p.stride_w) % p.stride_w) continue;
              ++total;
            }
          }
          for (int ky = 0; ky < p.kernel_h; ++ky) {
            const int ny = iy + p.pad_top - ky * p.dilation_h;
            if (ny < 0 || ny % p.stride_h || ny / p.stride_h >= p.out_h) continue;
            for (int kx = 0; kx < p.kernel_w; ++kx) {
              const int nx = phase + p.pad_left - kx * p.dilation_w;
              if (((nx % p.stride_w) + p.stride_w) % p.stride_w) continue;
              tap_ky[nt] = ky;
              tap_kx[nt] = kx;
              ++nt;
              ++t;
              if (nt == kMaxTaps) flush(t == total);
            }
          }
          if (nt > 0 || first) flush(true);  // no tap at all: bias + activation only
        }
      }
    }
  });
}

// Depthwise, multiplier 1: for each output row and 16-channel block, the interior pixels (all
// taps inside the image) go XR at a time sharing each weight load; border pixels one by one
// with their valid tap range. Per output value the order is (ky, kx) always.
constexpr int kXR = 4;

inline V dw_in(const float* p, int lanes) { return lanes == kLanes ? vload(p) : vloadn(p, lanes); }

void depthwise_conv2d(const DepthwiseParams& p, const float* input, const float* packed,
                             const float* bias, float* output, ThreadPool* pool) {
  const int C = p.in_c;
  const int CP = round_up16(C);
  const int CB = CP / kLanes;
  const int KH = p.kernel_h, KW = p.kernel_w;
  // Interior x range: every kx inside the image.
  int x_lo = 0;
  while (x_lo < p.out_w && x_lo * p.stride_w - p.pad_left < 0) ++x_lo;
  int x_hi = p.out_w;
  while (x_hi > x_lo && (x_hi - 1) * p.stride_w - p.pad_left + (KW - 1) * p.dilation_w >= p.in_w)
    --x_hi;
  const double fmas = double(p.out_h) * p.out_w * CP * KH * KW;
  // Tasks: bands of BAND output rows x chunks of channel blocks. Within a task the channel block
  // is the outer loop and the band's rows the inner one, so the input rows a block reads (one
  // 16-channel slice of (band-1)*stride + KH rows) stay in L1 while the band reuses them; the
  // band height comes from the layer's shape only (same tasks for any thread count).
  int band = 1;
  while (band < 8 && size_t((2 * band - 1) * p.stride_h + (KH - 1) * p.dilation_h + 1) * size_t(p.in_w) *
                             kLanes * sizeof(float) <= 24576)
    band *= 2;
  int row_tasks = fmas < 65536.0 ? 1 : (p.out_h + band - 1) / band;
  if (row_tasks == 1) band = p.out_h;
  int c_chunks = 1;
  if (row_tasks > 1) while (row_tasks * c_chunks < 16 && CB >= 2 * c_chunks) c_chunks *= 2;
  const int cb_chunk = (CB + c_chunks - 1) / c_chunks;
  c_chunks = (CB + cb_chunk - 1) / cb_chunk;
  run_tasks(pool, row_tasks * c_chunks, [&](int task) {
    const int rt = task / c_chunks, cc = task % c_chunks;
    const int y0 = rt * band, y1 = y0 + band < p.out_h ? y0 + band : p.out_h;
    const int cb0 = cc * cb_chunk, cb1 = cb0 + cb_chunk < CB ? cb0 + cb_chunk : CB;
    for (int cb = cb0; cb < cb1; ++cb)
    for (int oy = y0; oy < y1; ++oy) {
      const int iy0 = oy * p.stride_h - p.pad_top;
      int ky0 = 0, ky1 = KH;
      while (ky0 < KH && iy0 + ky0 * p.dilation_h < 0) ++ky0;
      while (ky1 > ky0 && iy0 + (ky1 - 1) * p.dilation_h >= p.in_h) --ky1;
      float* orow = output + size_t(oy) * p.out_w * C;
      {
        const int c0 = cb * kLanes;
        const int lanes = C - c0 < kLanes ? C - c0 : kLanes;
        const V b = !bias ? vzero() : dw_in(bias + c0, lanes);
        const float* wc = packed + c0;
        auto store = [&](int ox, V acc) {
          const V o = activate_v(acc, p.act, p.prelu_alpha, c0, lanes);
          float* dst = orow + size_t(ox) * C + c0;
          if (lanes == kLanes) vstore(dst, o);
          else vstoren(dst, o, lanes);
        };
        // one output (edges, remainders); full-width blocks without the per-load lane test
        auto one_t = [&](int ox, auto full) {
          constexpr bool kFull = decltype(full)::value;
          const int ix0 = ox * p.stride_w - p.pad_left;
          int kx0 = 0, kx1 = KW;
          while (kx0 < KW && ix0 + kx0 * p.dilation_w < 0) ++kx0;
          while (kx1 > kx0 && ix0 + (kx1 - 1) * p.dilation_w >= p.in_w) --kx1;
          V acc = b;
          for (int ky = ky0; ky < ky1; ++ky) {
            const float* irow = input + size_t(iy0 + ky * p.dilation_h) * p.in_w * C + c0;
            const float* wr = wc + size_t(ky) * KW * CP;
            for (int kx = kx0; kx < kx1; ++kx) {
              const float* ip = irow + size_t(ix0 + kx * p.dilation_w) * C;
              acc = vfma(kFull ? vload(ip) : vloadn(ip, lanes), vload(wr + size_t(kx) * CP), acc);
            }
          }
          store(ox, acc);
        };
        auto one = [&](int ox) {
          if (lanes == kLanes) one_t(ox, std::true_type{});
          else one_t(ox, std::false_type{});
        };
        int ox = 0;
        for (; ox < x_lo && ox < p.out_w; ++ox) one(ox);
        const size_t xstep = size_t(p.stride_w) * C;
        // interior groups of kXR outputs; full-width blocks without the per-load lane test
        auto interior = [&](auto full) {
          constexpr bool kFull = decltype(full)::value;
          for (; ox + kXR <= x_hi; ox += kXR) {
            V acc[kXR];
#pragma GCC unroll 8
            for (int r = 0; r < kXR; ++r) acc[r] = b;
            const int ix0 = ox * p.stride_w - p.pad_left;
            for (int ky = ky0; ky < ky1; ++ky) {
              const float* irow = input + (size_t(iy0 + ky * p.dilation_h) * p.in_w + ix0) * C + c0;
              const float* wr = wc + size_t(ky) * KW * CP;
              for (int kx = 0; kx < KW; ++kx) {
                const V wv = vload(wr + size_t(kx) * CP);
                const float* ip = irow + size_t(kx) * p.dilation_w * C;
#pragma GCC unroll 8
                for (int r = 0; r < kXR; ++r)
                  acc[r] = vfma(kFull ? vload(ip + r * xstep) : vloadn(ip + r * xstep, lanes), wv, acc[r]);
              }
            }
#pragma GCC unroll 8
            for (int r = 0; r < kXR; ++r) store(ox + r, acc[r]);
          }
        };
        if (lanes == kLanes) interior(std::true_type{});
        else interior(std::false_type{});
        for (; ox < p.out_w; ++ox) one(ox);
      }
    }
  });
}


// Elementwise activation (kernels.h nn::activation): rows of CHANNELS values, 16 lanes at a
// time with a masked tail; without PReLU the data is one flat row. Fixed chunks of rows.
void activation(Activation act, const float* alpha, int channels, const float* x, float* y,
                size_t n, ThreadPool* pool) {
  const bool per_channel = act == Activation::Prelu;
  const size_t C = per_channel ? size_t(channels) : (n < 16384 ? n : 16384);
  if (C == 0 || n == 0) return;
  const size_t rows = (n + C - 1) / C;
  const size_t rows_per_task = C >= 16384 ? 1 : 16384 / C;
  const int tasks = int((rows + rows_per_task - 1) / rows_per_task);
  run_tasks(pool, tasks, [&](int task) {
    const size_t r0 = size_t(task) * rows_per_task;
    const size_t r1 = r0 + rows_per_task < rows ? r0 + rows_per_task : rows;
    for (size_t r = r0; r < r1; ++r) {
      const size_t base = r * C;
      const size_t len = n - base < C ? n - base : C;
      for (size_t c = 0; c < len; c += kLanes) {
        const int lanes = len - c < size_t(kLanes) ? int(len - c) : kLanes;
        const V v = lanes == kLanes ? vload(x + base + c) : vloadn(x + base + c, lanes);
        const V o = activate_v(v, act, alpha, int(c), lanes);
        if (lanes == kLanes) vstore(y + base + c, o);
        else vstoren(y + base + c, o, lanes);
      }
    }
  });
}

}  // namespace MTC_NN_NS
}  // namespace nn
}  // namespace mtc
