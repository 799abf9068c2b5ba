#include "nn/ops.h"

#include <algorithm>
#include <cmath>
#include <cstring>

// The elementwise loops below are written for the auto-vectoriser; GCC's default -O2 cost model
// ("very cheap") refuses loops that need a remainder, so ask for the dynamic one here.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("tree-vectorize", "vect-cost-model=dynamic")
#endif

namespace mtc {
namespace nn {
namespace ops {

namespace {
template <class F>
void run(ThreadPool* pool, int tasks, F&& f) {
  if (pool) {
    pool->parallel_for(tasks, f);
  } else {
    for (int t = 0; t < tasks; ++t) f(t);
  }
}
int chunks(size_t n) { return int((n + kChunk - 1) / kChunk); }
inline float act1(Activation a, float v, float alpha) {
  switch (a) {
    case Activation::None: return v;
    case Activation::Relu: return v > 0.f ? v : 0.f;
    case Activation::Relu6: return std::min(std::max(v, 0.f), 6.f);
    case Activation::Prelu: return v >= 0.f ? v : alpha * v;
    case Activation::Sigmoid: return float(1.0 / (1.0 + std::exp(-double(v))));
    case Activation::Tanh: return float(std::tanh(double(v)));
  }
  return v;
}
}  // namespace

// Applies ACT to y[lo, hi) in place; channel of element i is i % C.
void apply_act(Activation act, const float* alpha, size_t C, float* y, size_t lo, size_t hi) {
  if (act == Activation::None) return;
  if (act == Activation::Relu6) {
    for (size_t i = lo; i < hi; ++i) y[i] = std::min(std::max(y[i], 0.f), 6.f);
  } else if (act == Activation::Relu) {
    for (size_t i = lo; i < hi; ++i) y[i] = y[i] > 0.f ? y[i] : 0.f;
  } else if (act == Activation::Prelu) {
    size_t i = lo;
    size_t c0 = lo % C;
    if (c0) {  // finish the first partial pixel
      for (; i < hi && c0 < C; ++i, ++c0) y[i] = y[i] >= 0.f ? y[i] : alpha[c0] * y[i];
    }
    // Branch-free form (vectorises): max(v,0) + alpha*min(v,0) equals v >= 0 ? v : alpha*v.
    for (; i + C <= hi; i += C) {
      float* __restrict p = y + i;
      const float* __restrict al = alpha;
      for (size_t c = 0; c < C; ++c) p[c] = std::max(p[c], 0.f) + al[c] * std::min(p[c], 0.f);
    }
    for (size_t c = 0; i < hi; ++i, ++c) y[i] = y[i] >= 0.f ? y[i] : alpha[c] * y[i];
  } else {
    for (size_t i = lo; i < hi; ++i) y[i] = act1(act, y[i], 0.f);
  }
}

void binary(bool mul, Activation act, const float* alpha, int channels, const float* a, const float* b, float* y,
            size_t n, ThreadPool* pool) {
  const size_t C = size_t(std::max(channels, 1));
  run(pool, chunks(n), [&](int t) {
    const size_t lo = size_t(t) * kChunk, hi = std::min(n, lo + kChunk);
    if (mul) {
      for (size_t i = lo; i < hi; ++i) y[i] = a[i] * b[i];
    } else {
      for (size_t i = lo; i < hi; ++i) y[i] = a[i] + b[i];
    }
    apply_act(act, alpha, C, y, lo, hi);
  });
}

void binary_const(bool mul, Activation act, const float* alpha, int channels, const float* a, const float* c,
                  size_t cn, float* y, size_t n, ThreadPool* pool) {
  const size_t C = size_t(std::max(channels, 1));
  run(pool, chunks(n), [&](int t) {
    const size_t lo = size_t(t) * kChunk, hi = std::min(n, lo + kChunk);
    if (cn == 1) {
      const float v = c[0];
      if (mul) {
        for (size_t i = lo; i < hi; ++i) y[i] = a[i] * v;
      } else {
        for (size_t i = lo; i < hi; ++i) y[i] = a[i] + v;
      }
    } else if (cn == n) {
      if (mul) {
        for (size_t i = lo; i < hi; ++i) y[i] = a[i] * c[i];
      } else {
        for (size_t i = lo; i < hi; ++i) y[i] = a[i] + c[i];
      }
    } else {
      // c over the last dimension: head of a partial row, whole rows, tail.
      size_t i = lo, k = lo % cn;
      for (; i < hi && k != 0 && k < cn; ++i, ++k) y[i] = mul ? a[i] * c[k] : a[i] + c[k];
      for (; i + cn <= hi; i += cn) {
        const float* __restrict ar = a + i;
        float* __restrict yr = y + i;
        if (mul) {
          for (size_t q = 0; q < cn; ++q) yr[q] = ar[q] * c[q];
        } else {
          for (size_t q = 0; q < cn; ++q) yr[q] = ar[q] + c[q];
        }
      }
      for (size_t q = 0; i < hi; ++i, ++q) y[i] = mul ? a[i] * c[q] : a[i] + c[q];
    }
    apply_act(act, alpha, C, y, lo, hi);
  });
}

void add_n(Activation act, const float* alpha, int channels, const float* const* srcs, int k, float* y, size_t n,
           ThreadPool* pool) {
  const size_t C = size_t(std::max(channels, 1));
  run(pool, chunks(n), [&](int t) {
    const size_t lo = size_t(t) * kChunk, hi = std::min(n, lo + kChunk);
    // Left to right per element: ((s0 + s1) + s2) + ...
    const float* s0 = srcs[0];
    const float* s1 = srcs[1];
    for (size_t i = lo; i < hi; ++i) y[i] = s0[i] + s1[i];
    for (int j = 2; j < k; ++j) {
      const float* sj = srcs[j];
      for (size_t i = lo; i < hi; ++i) y[i] += sj[i];
    }
    apply_act(act, alpha, C, y, lo, hi);
  });
}

void activation(Activation act, const float* alpha, int channels, const float* x, float* y, size_t n,
                ThreadPool* pool) {
  // Vectorized kernel (nn/kernels.h); the per-element i % C loop cost ~30% of some nets.
  nn::activation(act, alpha, channels, x, y, n, pool);
}

void pad(const std::vector<int>& xs, const int* pads, const float* x, const std::vector<int>& ys, float* y,
         ThreadPool* pool) {
  const int r = int(xs.size());
  // Rows = all dims but the last; each task fills one output row (zeros, then the copied span).
  size_t rows = 1;
  for (int d = 0; d + 1 < r; ++d) rows *= size_t(ys[d]);
  const int last_y = ys[r - 1], last_x = xs[r - 1];
  const int before_last = pads[2 * (r - 1)];
  const int tasks = int(std::min<size_t>(rows, 4096));
  run(pool, tasks, [&](int t) {
    const size_t lo = rows * size_t(t) / size_t(tasks), hi = rows * size_t(t + 1) / size_t(tasks);
    for (size_t row = lo; row < hi; ++row) {
      float* dst = y + row * size_t(last_y);
      // Decompose the row index into output coordinates (dims 0..r-2), map to input.
      size_t rem = row, src_row = 0, mult = 1;
      bool inside = true;
      int coord[8];
      for (int d = r - 2; d >= 0; --d) {
        coord[d] = int(rem % size_t(ys[d]));
        rem /= size_t(ys[d]);
      }
      for (int d = 0; d + 1 < r; ++d) {
        const int c = coord[d] - pads[2 * d];
        if (c < 0 || c >= xs[d]) inside = false;
      }
      std::memset(dst, 0, sizeof(float) * size_t(last_y));
      if (!inside) continue;
      src_row = 0;
      mult = 1;
      for (int d = r - 2; d >= 0; --d) {
        src_row += size_t(coord[d] - pads[2 * d]) * mult;
        mult *= size_t(xs[d]);
      }
      std::memcpy(dst + before_last, x + src_row * size_t(last_x), sizeof(float) * size_t(last_x));
    }
  });
}

void mean(const std::vector<int>& xs, const std::vector<int>& axes, const float* x, float* y, ThreadPool* pool) {
  const int r = int(xs.size());
  if (r == 4 && xs[0] == 1 && axes.size() == 2 && axes[0] == 1 && axes[1] == 2) {
    // Global average pooling: per channel, sum the pixels in order (double), 16 channels a task.
    const size_t P = size_t(xs[1]) * size_t(xs[2]), C = size_t(xs[3]);
    const int tasks = int((C + 15) / 16);
    run(pool, tasks, [&](int t) {
      const size_t c0 = size_t(t) * 16, c1 = std::min(C, c0 + 16);
      double acc[16] = {0};
      for (size_t p = 0; p < P; ++p)
        for (size_t c = c0; c < c1; ++c) acc[c - c0] += double(x[p * C + c]);
      for (size_t c = c0; c < c1; ++c) y[c] = float(acc[c - c0] / double(P));
    });
    return;
  }
  bool red[8] = {false, false, false, false, false, false, false, false};
  for (int a : axes) red[a] = true;
  // Output index space = kept dims in order; reduced index space = reduced dims in order.
  int kept[8], kdims = 0, rdim[8], rdims = 0;
  size_t stride[8];
  size_t s = 1;
  for (int d = r - 1; d >= 0; --d) {
    stride[d] = s;
    s *= size_t(xs[d]);
  }
  size_t nout = 1, nred = 1;
  for (int d = 0; d < r; ++d) {
    if (red[d]) {
      rdim[rdims++] = d;
      nred *= size_t(xs[d]);
    } else {
      kept[kdims++] = d;
      nout *= size_t(xs[d]);
    }
  }
  const double inv = 1.0 / double(nred);
  const int tasks = int(std::min<size_t>(nout, 256));
  run(pool, tasks, [&](int t) {
    const size_t lo = nout * size_t(t) / size_t(tasks), hi = nout * size_t(t + 1) / size_t(tasks);
    for (size_t o = lo; o < hi; ++o) {
      size_t base = 0, rem = o;
      for (int i = kdims - 1; i >= 0; --i) {
        const int d = kept[i];
        base += (rem % size_t(xs[d])) * stride[d];
        rem /= size_t(xs[d]);
      }
      // Sum in double, in index order (fixed), then scale.
      double acc = 0;
      for (size_t q = 0; q < nred; ++q) {
        size_t off = base, rq = q;
        for (int i = rdims - 1; i >= 0; --i) {
          const int d = rdim[i];
          off += (rq % size_t(xs[d])) * stride[d];
          rq /= size_t(xs[d]);
        }
        acc += double(x[off]);
      }
      y[o] = float(acc * inv);
    }
  });
}

void concat(const float* const* srcs, const std::vector<int>* const* shapes, int k, int axis, float* y,
            ThreadPool* pool) {
  const std::vector<int>& s0 = *shapes[0];
  size_t outer = 1, inner = 1;
  for (int d = 0; d < axis; ++d) outer *= size_t(s0[d]);
  for (size_t d = size_t(axis) + 1; d < s0.size(); ++d) inner *= size_t(s0[d]);
  size_t out_row = 0;
  for (int i = 0; i < k; ++i) out_row += size_t((*shapes[i])[axis]) * inner;
  const int tasks = int(std::min<size_t>(outer, 256));
  run(pool, tasks, [&](int t) {
    const size_t lo = outer * size_t(t) / size_t(tasks), hi = outer * size_t(t + 1) / size_t(tasks);
    for (size_t o = lo; o < hi; ++o) {
      float* dst = y + o * out_row;
      for (int i = 0; i < k; ++i) {
        const size_t len = size_t((*shapes[i])[axis]) * inner;
        std::memcpy(dst, srcs[i] + o * len, len * sizeof(float));
        dst += len;
      }
    }
  });
}

void depth_to_space(const std::vector<int>& xs, int b, const float* x, float* y, ThreadPool* pool) {
  const int H = xs[1], W = xs[2], C = xs[3], Co = C / (b * b);
  const int OH = H * b, OW = W * b;
  run(pool, OH, [&](int oy) {
    const int h = oy / b, i = oy % b;
    for (int ox = 0; ox < OW; ++ox) {
      const int w = ox / b, j = ox % b;
      const float* src = x + (size_t(h) * W + w) * C + size_t(i * b + j) * Co;
      std::memcpy(y + (size_t(oy) * OW + ox) * Co, src, sizeof(float) * size_t(Co));
    }
  });
}

}  // namespace ops
}  // namespace nn
}  // namespace mtc
