// flow/farneback_kernels_impl.h — the loops of farneback_kernels.h, included once by each of
// farneback_kernels.cpp (the target's baseline), farneback_kernels_avx2.cpp and _avx512.cpp (x86-64)
// or farneback_kernels_neon.cpp (ARM, MTC_FLOW_NEON) inside
// namespace mtc::flow::kernels::MTC_FLOW_KERNEL_NS. Plain C++: the compiler vectorises the pixel
// loops element-wise for the file's instruction set; nothing here reassociates a sum, and the
// including files forbid FMA contraction, so the three builds agree bit for bit.
// Farnebäck 2003: polynomial expansion (Sec. 2), displacement estimation (Sec. 4-7).
#if !defined(MTC_FLOW_KERNEL_NS)
#error "farneback_kernels_impl.h is included by farneback_kernels*.cpp only"
#endif
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <utility>

#include "flow/farneback_kernels.h"
#if defined(__AVX2__)
#include "flow/farneback_update_avx2.h"  // update_matrices_8: 8 interior pixels at a time
#elif defined(MTC_FLOW_NEON)
#include "flow/farneback_update_neon.h"  // update_matrices_4: 4 pixels at a time
#endif

namespace mtc {
namespace flow {
namespace kernels {
namespace MTC_FLOW_KERNEL_NS {
namespace {

constexpr int kBorder = 5;  // certainty ramp at the image border (update_matrices)
constexpr float kBorderWeight[kBorder] = {0.14f, 0.14f, 0.4472f, 0.4472f, 0.4472f};
constexpr double kDetRegulariser = 1e-3;  // d = G^-1 h with det(G) + this

// 8 floats as one value (GCC/Clang vector extension): element-wise + - * only, each lane the
// same float operation the scalar loop does (no FMA: fp-contract=off), so every build and the
// scalar tails agree bit for bit. Lowered to two SSE2 registers in the baseline build, one AVX
// register in the others. Loads and stores go through memcpy (unaligned, no aliasing issue).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"  // the baseline build passes V8 in memory: inline helpers only
#endif
typedef float V8 __attribute__((vector_size(32)));
inline V8 ld8(const float* p) {
  V8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void st8(float* p, V8 v) { std::memcpy(p, &v, sizeof v); }
inline V8 bc8(float a) { return V8{a, a, a, a, a, a, a, a}; }

inline int reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
  return i;
}

}  // namespace

// Polynomial expansion (Farnebäck 2003, Sec. 2): f ~ x^T A x + b^T x + c per pixel, by
// separable correlation with g, x g, x^2 g. R per pixel: [rx, ry, rxx, ryy, rxy] where
// b = (rx, ry), A = [[rxx, rxy / 2], [rxy / 2, ryy]].
void poly_expand_row(const float* src, int w, int h, int y, const PolyTaps& t, float* scratch, float* out) {
  const int n = t.n;
  const float *g = t.g, *xg = t.xg, *xxg = t.xxg;
  const int pw = w + 2 * n;
  float* v0 = scratch + n;           // sum g(k) f(y + k)
  float* v1 = scratch + pw + n;      // sum k g(k) f(y + k)
  float* v2 = scratch + 2 * pw + n;  // sum k^2 g(k) f(y + k)
  const float* s0 = src + size_t(y) * w;
  // Vertical pass, 8 columns at a time with the sums in registers over k = 1..n (each sum adds
  // its terms in the order k = 1, 2, ..., n, as the scalar tail does).
  const float* ups[16];
  const float* dns[16];
  for (int k = 1; k <= n; ++k) {
    ups[k] = src + size_t(std::max(y - k, 0)) * w;
    dns[k] = src + size_t(std::min(y + k, h - 1)) * w;
  }
  auto vert8 = [&](int x) {
    V8 a0 = bc8(g[0]) * ld8(s0 + x), a1 = bc8(0.f), a2 = bc8(0.f);
    for (int k = 1; k <= n; ++k) {
      const V8 up = ld8(ups[k] + x), dn = ld8(dns[k] + x), sum = up + dn;
      a0 = a0 + bc8(g[k]) * sum;
      a1 = a1 + bc8(xg[k]) * (dn - up);
      a2 = a2 + bc8(xxg[k]) * sum;
    }
    st8(v0 + x, a0);
    st8(v1 + x, a1);
    st8(v2 + x, a2);
  };
  int x = 0;
  for (; x + 8 <= w; x += 8) vert8(x);
  if (x < w && w >= 8) vert8(w - 8);  // overlaps the last block: rewrites the same values
  for (; w < 8 && x < w; ++x) {
    float a0 = g[0] * s0[x], a1 = 0, a2 = 0;
    for (int k = 1; k <= n; ++k) {
      const float up = ups[k][x], dn = dns[k][x];
      a0 += g[k] * (up + dn);
      a1 += xg[k] * (dn - up);
      a2 += xxg[k] * (up + dn);
    }
    v0[x] = a0;
    v1[x] = a1;
    v2[x] = a2;
  }
  for (int k = 1; k <= n; ++k) {  // replicated border for the horizontal pass
    v0[-k] = v0[0];
    v1[-k] = v1[0];
    v2[-k] = v2[0];
    v0[w - 1 + k] = v0[w - 1];
    v1[w - 1 + k] = v1[w - 1];
    v2[w - 1 + k] = v2[w - 1];
  }
  // Horizontal pass, k outermost so the x loops vectorise (each sum adds its terms in the order
  // k = 0, 1, ..., n, as a per-pixel loop would).
  float* b1 = scratch + 3 * pw;  // sums of g, x g, x^2 g times v0, v1, v2 (6 rows of w)
  float* bx = b1 + w;
  float* bxx = bx + w;
  float* by = bxx + w;
  float* bxy = by + w;
  float* byy = bxy + w;
  auto horz8 = [&](int x) {
    V8 s1 = bc8(g[0]) * ld8(v0 + x), sx = bc8(0.f), sxx = bc8(0.f);
    V8 sy = bc8(g[0]) * ld8(v1 + x), sxy = bc8(0.f), syy = bc8(g[0]) * ld8(v2 + x);
    for (int k = 1; k <= n; ++k) {
      const V8 gk = bc8(g[k]), xgk = bc8(xg[k]);
      const V8 a0 = ld8(v0 + x + k), c0 = ld8(v0 + x - k), a1 = ld8(v1 + x + k), c1 = ld8(v1 + x - k);
      const V8 a2 = ld8(v2 + x + k), c2 = ld8(v2 + x - k), e0 = a0 + c0;
      s1 = s1 + gk * e0;
      sx = sx + xgk * (a0 - c0);
      sxx = sxx + bc8(xxg[k]) * e0;
      sy = sy + gk * (a1 + c1);
      sxy = sxy + xgk * (a1 - c1);
      syy = syy + gk * (a2 + c2);
    }
    st8(b1 + x, s1);
    st8(bx + x, sx);
    st8(bxx + x, sxx);
    st8(by + x, sy);
    st8(bxy + x, sxy);
    st8(byy + x, syy);
  };
  for (x = 0; x + 8 <= w; x += 8) horz8(x);
  if (x < w && w >= 8) horz8(w - 8);  // overlapping, as above
  for (; w < 8 && x < w; ++x) {
    float s1 = g[0] * v0[x], sx = 0, sxx = 0, sy = g[0] * v1[x], sxy = 0, syy = g[0] * v2[x];
    for (int k = 1; k <= n; ++k) {
      const float a0 = v0[x + k], c0 = v0[x - k], a1 = v1[x + k], c1 = v1[x - k], a2 = v2[x + k], c2 = v2[x - k];
      s1 += g[k] * (a0 + c0);
      sx += xg[k] * (a0 - c0);
      sxx += xxg[k] * (a0 + c0);
      sy += g[k] * (a1 + c1);
      sxy += xg[k] * (a1 - c1);
      syy += g[k] * (a2 + c2);
    }
    b1[x] = s1;
    bx[x] = sx;
    bxx[x] = sxx;
    by[x] = sy;
    bxy[x] = sxy;
    byy[x] = syy;
  }
  int xs = 0;  // the scalar loop's first pixel
#if defined(__AVX2__)
  if (w >= 8) {  // 8 pixels at a time: the 5 coefficients as vectors, then transposed to pixels
    const __m256 il = _mm256_set1_ps(t.ig_lin), ic = _mm256_set1_ps(t.ig_c), isq = _mm256_set1_ps(t.ig_sq);
    const __m256 ixy = _mm256_set1_ps(t.ig_xy), zero = _mm256_setzero_ps();
    auto block = [&](int x) {
      const __m256 c1 = _mm256_mul_ps(_mm256_loadu_ps(b1 + x), ic);
      __m256 r[8] = {_mm256_mul_ps(_mm256_loadu_ps(bx + x), il), _mm256_mul_ps(_mm256_loadu_ps(by + x), il),
                     _mm256_add_ps(c1, _mm256_mul_ps(_mm256_loadu_ps(bxx + x), isq)),
                     _mm256_add_ps(c1, _mm256_mul_ps(_mm256_loadu_ps(byy + x), isq)),
                     _mm256_mul_ps(_mm256_loadu_ps(bxy + x), ixy), zero, zero, zero};
      transpose8(r);  // r[i]: pixel x + i's 5 values, then 3 zeros
      float* o = out + 5 * size_t(x);
      // Each 8-float store spills 3 floats into the next pixel, which the next store rewrites; the
      // last pixel is stored as 4 + 1 floats, so nothing past the block is touched.
#pragma GCC unroll 8
      for (int i = 0; i < 7; ++i) _mm256_storeu_ps(o + 5 * i, r[i]);
      _mm_storeu_ps(o + 35, _mm256_castps256_ps128(r[7]));
      _mm_store_ss(o + 39, _mm256_extractf128_ps(r[7], 1));
    };
    for (x = 0; x + 8 <= w; x += 8) block(x);
    if (x < w) block(w - 8);  // overlaps: rewrites the same values
    xs = w;
  }
#endif
  for (int x = xs; x < w; ++x) {
    out[5 * x + 0] = bx[x] * t.ig_lin;                    // rx
    out[5 * x + 1] = by[x] * t.ig_lin;                    // ry
    out[5 * x + 2] = b1[x] * t.ig_c + bxx[x] * t.ig_sq;   // rxx
    out[5 * x + 3] = b1[x] * t.ig_c + byy[x] * t.ig_sq;   // ryy
    out[5 * x + 4] = bxy[x] * t.ig_xy;                    // rxy
  }
}

namespace {
// D[x] = 0 + k[0] ROW(0)[x] + k[1] ROW(1)[x] + ... + k[ksize - 1] ROW(ksize - 1)[x] for x in [XA, XB),
// added in that order (as a loop over the taps outermost did), 32 or 8 columns at a time with
// the sums in registers; the last 8 may overlap (rewritten with the same values).
template <class Row>
inline void tap_sums(Row row, const float* k, int ksize, int xa, int xb, float* d) {
  if (xb - xa < 8) {
    for (int x = xa; x < xb; ++x) {
      float acc = 0;
      for (int i = 0; i < ksize; ++i) acc += k[i] * row(i)[x];
      d[x] = acc;
    }
    return;
  }
  auto block8 = [&](int x) {
    V8 acc = bc8(0.f);
    for (int i = 0; i < ksize; ++i) acc = acc + bc8(k[i]) * ld8(row(i) + x);
    st8(d + x, acc);
  };
  int x = xa;
  for (; x + 32 <= xb; x += 32) {
    V8 a0 = bc8(0.f), a1 = a0, a2 = a0, a3 = a0;
    for (int i = 0; i < ksize; ++i) {
      const float* r = row(i) + x;
      const V8 ki = bc8(k[i]);
      a0 = a0 + ki * ld8(r);
      a1 = a1 + ki * ld8(r + 8);
      a2 = a2 + ki * ld8(r + 16);
      a3 = a3 + ki * ld8(r + 24);
    }
    st8(d + x, a0);
    st8(d + x + 8, a1);
    st8(d + x + 16, a2);
    st8(d + x + 24, a3);
  }
  for (; x + 8 <= xb; x += 8) block8(x);
  if (x < xb) block8(xb - 8);
}
}  // namespace

void blur_h_row(const float* s, int w, const float* k, int ksize, float* pad, float* d) {
  const int r = ksize / 2;
  // The row with its reflect-101 border in PAD, then every column's taps from there (the border
  // columns add the same reflected values in the same order as a per-pixel loop would).
  std::memcpy(pad + r, s, sizeof(float) * size_t(w));
  for (int i = 1; i <= r; ++i) {
    pad[r - i] = s[reflect101(-i, w)];
    pad[r + w - 1 + i] = s[reflect101(w - 1 + i, w)];
  }
  tap_sums([&](int i) { return pad + i; }, k, ksize, 0, w, d);
}

void blur_v_row(const float* tmp, int w, int h, int y, const float* k, int ksize, float* d) {
  const int r = ksize / 2;
  if (y - r >= 0 && y + r < h) {  // rows y - r .. y + r all inside
    const float* top = tmp + size_t(y - r) * w;
    tap_sums([&](int i) { return top + size_t(i) * w; }, k, ksize, 0, w, d);
  } else {
    tap_sums([&](int i) { return tmp + size_t(reflect101(y - r + i, h)) * w; }, k, ksize, 0, w, d);
  }
}

namespace {
// The certainty of pixel (x, y) of a w x h level: 1 inside, ramped over the kBorder pixels next
// to each edge (the product of the applicable ramps, multiplied left to right).
inline float border_scale(int x, int y, int w, int h) {
  return (x < kBorder ? kBorderWeight[x] : 1.f) * (x >= w - kBorder ? kBorderWeight[w - 1 - x] : 1.f) *
         (y < kBorder ? kBorderWeight[y] : 1.f) * (y >= h - kBorder ? kBorderWeight[h - 1 - y] : 1.f);
}

// Per-pixel G = A^T A and h = A^T delta_b (Farnebäck 2003, Sec. 4, Eqs. for A(x), delta_b(x)).
// M's row: 5 planes of w floats, [G11, G12, G22, h1, h2] (1 = x, 2 = y). The reference loop.
void update_matrices_ref(const float* R0, const float* R1, const float* flow, int w, int h, int y, int xa, int xb,
                         float* m) {
  const float* r0 = R0 + size_t(y) * w * 5;
  const float* fl = flow + size_t(y) * w * 2;
  for (int x = xa; x < xb; ++x) {
    const float dx = fl[2 * x], dy = fl[2 * x + 1];
    float fx = x + dx, fy = y + dy;
    const int x1 = int(std::floor(fx)), y1i = int(std::floor(fy));
    float bx1, by1, a11, a22, a12;
    if (x1 >= 0 && y1i >= 0 && x1 < w - 1 && y1i < h - 1) {
      fx -= x1;
      fy -= y1i;
      const float w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
      const float* p = R1 + (size_t(y1i) * w + x1) * 5;
      const float* q = p + size_t(w) * 5;
      float r[5];
      for (int c = 0; c < 5; ++c) r[c] = w00 * p[c] + w01 * p[5 + c] + w10 * q[c] + w11 * q[5 + c];
      bx1 = r[0];
      by1 = r[1];
      a11 = 0.5f * (r0[5 * x + 2] + r[2]);   // A = (A1 + A2) / 2
      a22 = 0.5f * (r0[5 * x + 3] + r[3]);
      a12 = 0.25f * (r0[5 * x + 4] + r[4]);  // off-diagonal is rxy / 2
    } else {  // displaced outside: keep A1, no b2
      bx1 = by1 = 0;
      a11 = r0[5 * x + 2];
      a22 = r0[5 * x + 3];
      a12 = 0.5f * r0[5 * x + 4];
    }
    // delta_b = -(b2 - b1) / 2 + A d
    float h1 = 0.5f * (r0[5 * x] - bx1) + a11 * dx + a12 * dy;
    float h2 = 0.5f * (r0[5 * x + 1] - by1) + a12 * dx + a22 * dy;
    if (x < kBorder || y < kBorder || x >= w - kBorder || y >= h - kBorder) {
      const float s = border_scale(x, y, w, h);
      a11 *= s;
      a22 *= s;
      a12 *= s;
      h1 *= s;
      h2 *= s;
    }
    m[x] = a11 * a11 + a12 * a12;              // G11
    m[w + x] = a12 * (a11 + a22);              // G12 = G21
    m[2 * w + x] = a22 * a22 + a12 * a12;      // G22
    m[3 * w + x] = a11 * h1 + a12 * h2;        // h1
    m[4 * w + x] = a12 * h1 + a22 * h2;        // h2
  }
}
}  // namespace

void update_matrices_span(const float* R0, const float* R1, const float* flow, int w, int h, int y, int xa, int xb,
                          float* M) {  // M: row y's first pixel
#if defined(__AVX2__)
  if (xb - xa >= 8) {  // 8 pixels at a time, the same floats (the last 8 may overlap: rewritten alike)
    const bool rows_in = y >= kBorder && y < h - kBorder;
    alignas(32) float s[8];
    auto block = [&](int x) {
      if (rows_in && x >= kBorder && x + 8 <= w - kBorder) {
        update_matrices_8(R0, R1, flow, w, h, y, x, M, nullptr);
        return;
      }
      for (int i = 0; i < 8; ++i) s[i] = border_scale(x + i, y, w, h);  // 1 inside: a product by 1 is exact
      update_matrices_8(R0, R1, flow, w, h, y, x, M, s);
    };
    int x = xa;
    for (; x + 8 <= xb; x += 8) block(x);
    if (x < xb) block(xb - 8);
    return;
  }
#elif defined(MTC_FLOW_NEON)
  if (xb - xa >= 4) {  // 4 pixels at a time, the same floats (the last 4 may overlap: rewritten alike)
    const bool rows_in = y >= kBorder && y < h - kBorder;
    float s[4];
    auto block = [&](int x) {
      if (rows_in && x >= kBorder && x + 4 <= w - kBorder) {
        update_matrices_4(R0, R1, flow, w, h, y, x, M, nullptr);
        return;
      }
      for (int i = 0; i < 4; ++i) s[i] = border_scale(x + i, y, w, h);  // 1 inside: a product by 1 is exact
      update_matrices_4(R0, R1, flow, w, h, y, x, M, s);
    };
    int x = xa;
    for (; x + 4 <= xb; x += 4) block(x);
    if (x < xb) block(xb - 4);
    return;
  }
#endif
  update_matrices_ref(R0, R1, flow, w, h, y, xa, xb, M);
}

namespace {
typedef double V8d __attribute__((vector_size(64)));
inline V8d cvt8d(V8 v) { return __builtin_convertvector(v, V8d); }
inline V8d bc8d(double a) { return V8d{a, a, a, a, a, a, a, a}; }

// The Gaussian window's sums for the 5 planes of M at once: plane c of D at x gets
//   K[0] S_c(x) + K[1] (S_c(x + o_1) + S_c(x - o_1)) + ... + K[m] (S_c(x + o_m) + S_c(x - o_m))
// (the terms added in that order whatever the path), where S_c = SRC + c SSTRIDE and o_k = k ROW
// (ROW = 1: along the row; else the M rows are given by pointer, UP[k] / DN[k] = rows y -/+ k).
// 8 or 16 pixels of all 5 planes at a time with the sums in registers (the last 8 may overlap the
// block before; rewritten alike); spans under 8 pixels one by one.
template <int NB, class Ptr>
inline void window_block(Ptr ptr, size_t sstride, const float* K, int m, int x, float* d, size_t dstride) {
  V8 acc[5][NB];
  const V8 w0 = bc8(K[0]);
  const size_t s1 = sstride, s2 = 2 * sstride, s3 = 3 * sstride, s4 = 4 * sstride;
  {
    const float* c = ptr(0, 0) + x;
#pragma GCC unroll 4
    for (int b = 0; b < NB; ++b) {
      acc[0][b] = w0 * ld8(c + 8 * b);
      acc[1][b] = w0 * ld8(c + s1 + 8 * b);
      acc[2][b] = w0 * ld8(c + s2 + 8 * b);
      acc[3][b] = w0 * ld8(c + s3 + 8 * b);
      acc[4][b] = w0 * ld8(c + s4 + 8 * b);
    }
  }
  for (int k = 1; k <= m; ++k) {
    const V8 wt = bc8(K[k]);
    const float* u = ptr(k, 0) + x;
    const float* v = ptr(k, 1) + x;
#pragma GCC unroll 4
    for (int b = 0; b < NB; ++b) {
      acc[0][b] = acc[0][b] + wt * (ld8(u + 8 * b) + ld8(v + 8 * b));
      acc[1][b] = acc[1][b] + wt * (ld8(u + s1 + 8 * b) + ld8(v + s1 + 8 * b));
      acc[2][b] = acc[2][b] + wt * (ld8(u + s2 + 8 * b) + ld8(v + s2 + 8 * b));
      acc[3][b] = acc[3][b] + wt * (ld8(u + s3 + 8 * b) + ld8(v + s3 + 8 * b));
      acc[4][b] = acc[4][b] + wt * (ld8(u + s4 + 8 * b) + ld8(v + s4 + 8 * b));
    }
  }
  float* o = d + x;
#pragma GCC unroll 4
  for (int b = 0; b < NB; ++b) {
    st8(o + 8 * b, acc[0][b]);
    st8(o + dstride + 8 * b, acc[1][b]);
    st8(o + 2 * dstride + 8 * b, acc[2][b]);
    st8(o + 3 * dstride + 8 * b, acc[3][b]);
    st8(o + 4 * dstride + 8 * b, acc[4][b]);
  }
}

// PTR(k, 0) / PTR(k, 1): plane 0 of the two rows (or shifted rows) of tap k (k = 0: the centre).
template <class Ptr>
inline void window_sums5(Ptr ptr, size_t sstride, const float* K, int m, int xa, int xb, float* d, size_t dstride) {
  if (xb - xa < 8) {
    for (int c = 0; c < 5; ++c)
      for (int x = xa; x < xb; ++x) {
        const size_t o = c * sstride + x;
        float acc = K[0] * ptr(0, 0)[o];
        for (int k = 1; k <= m; ++k) acc += K[k] * (ptr(k, 0)[o] + ptr(k, 1)[o]);
        d[c * dstride + x] = acc;
      }
    return;
  }
  int x = xa;
  for (; x + 16 <= xb; x += 16) window_block<2>(ptr, sstride, K, m, x, d, dstride);
  for (; x + 8 <= xb; x += 8) window_block<1>(ptr, sstride, K, m, x, d, dstride);
  if (x < xb) window_block<1>(ptr, sstride, K, m, xb - 8, d, dstride);
}
}  // namespace

void update_flow_gauss_span(const float* const* rows, int w, int m, const float* wk, int xa, int xb, float* vbuf,
                            float* hs, float* fl) {
  const int pad = m + 1, vstride = w + 2 * pad;
  const int va = std::max(xa - m, 0), vb = std::min(xb + m, w);  // vertical sums needed
  // Vertical sums over M's rows y - m .. y + m, then the replicated border, then horizontal sums.
  float* vs = vbuf + pad;  // plane c at vs + c vstride
  window_sums5([&](int k, int side) { return side ? rows[m + k] : rows[m - k]; }, size_t(w), wk, m, va, vb, vs,
               size_t(vstride));
  for (int c = 0; c < 5; ++c) {
    float* v = vs + size_t(c) * vstride;
    if (va == 0)
      for (int k = 1; k <= m; ++k) v[-k] = v[0];
    if (vb == w)
      for (int k = 1; k <= m; ++k) v[w - 1 + k] = v[w - 1];
  }
  window_sums5([&](int k, int side) { return side ? vs - k : vs + k; }, size_t(vstride), wk, m, xa, xb, hs, size_t(w));
  // d = G^-1 h, det regularised (OpenCV's constant), in double; 8 pixels at a time (the last 8 may
  // overlap) or one by one, the same operations.
  const float *g11p = hs, *g12p = hs + w, *g22p = hs + 2 * w, *h1p = hs + 3 * w, *h2p = hs + 4 * w;
  if (xb - xa >= 8) {
    auto solve8 = [&](int x) {
      const V8d g11 = cvt8d(ld8(g11p + x)), g12 = cvt8d(ld8(g12p + x)), g22 = cvt8d(ld8(g22p + x));
      const V8d h1 = cvt8d(ld8(h1p + x)), h2 = cvt8d(ld8(h2p + x));
      const V8d idet = bc8d(1.0) / (g11 * g22 - g12 * g12 + bc8d(kDetRegulariser));
      const V8 dx = __builtin_convertvector((g22 * h1 - g12 * h2) * idet, V8);
      const V8 dy = __builtin_convertvector((g11 * h2 - g12 * h1) * idet, V8);
      st8(fl + 2 * x, __builtin_shufflevector(dx, dy, 0, 8, 1, 9, 2, 10, 3, 11));
      st8(fl + 2 * x + 8, __builtin_shufflevector(dx, dy, 4, 12, 5, 13, 6, 14, 7, 15));
    };
    int x = xa;
    for (; x + 8 <= xb; x += 8) solve8(x);
    if (x < xb) solve8(xb - 8);
    return;
  }
  for (int x = xa; x < xb; ++x) {
    const double g11 = g11p[x], g12 = g12p[x], g22 = g22p[x], h1 = h1p[x], h2 = h2p[x];
    const double idet = 1.0 / (g11 * g22 - g12 * g12 + kDetRegulariser);
    fl[2 * x] = float((g22 * h1 - g12 * h2) * idet);
    fl[2 * x + 1] = float((g11 * h2 - g12 * h1) * idet);
  }
}

void upsample_span(const float* a, const float* b, float ay, float up, const int* col0, const int* col1,
                   const float* colw, int xa, int xb, float* dst) {
  // Per channel: top = a0 + ax (a1 - a0), bot = b0 + ax (b1 - b0), (top + ay (bot - top)) up.
  int x = xa;
#if defined(__AVX2__)
  // 4 pixels at a time: each (dx, dy) pair is one 64-bit load, so 4 of them fill a vector in the
  // output's own interleaved order; every lane does the scalar loop's operations.
  auto pairs = [](const float* src, const int* c) {
    const __m128 lo = _mm_castpd_ps(_mm_loadh_pd(_mm_load_sd(reinterpret_cast<const double*>(src + 2 * c[0])),
                                                 reinterpret_cast<const double*>(src + 2 * c[1])));
    const __m128 hi = _mm_castpd_ps(_mm_loadh_pd(_mm_load_sd(reinterpret_cast<const double*>(src + 2 * c[2])),
                                                 reinterpret_cast<const double*>(src + 2 * c[3])));
    return _mm256_set_m128(hi, lo);
  };
  const __m256 vay = _mm256_set1_ps(ay), vup = _mm256_set1_ps(up);
  for (; x + 4 <= xb; x += 4) {
    const __m128 w4 = _mm_loadu_ps(colw + x);
    const __m256 ax = _mm256_set_m128(_mm_unpackhi_ps(w4, w4), _mm_unpacklo_ps(w4, w4));  // each weight twice
    const __m256 a0 = pairs(a, col0 + x), a1 = pairs(a, col1 + x), b0 = pairs(b, col0 + x), b1 = pairs(b, col1 + x);
    const __m256 top = _mm256_add_ps(a0, _mm256_mul_ps(ax, _mm256_sub_ps(a1, a0)));
    const __m256 bot = _mm256_add_ps(b0, _mm256_mul_ps(ax, _mm256_sub_ps(b1, b0)));
    _mm256_storeu_ps(dst + 2 * x, _mm256_mul_ps(_mm256_add_ps(top, _mm256_mul_ps(vay, _mm256_sub_ps(bot, top))), vup));
  }
#endif
  for (; x < xb; ++x) {
    const int c0 = col0[x], c1 = col1[x];
    const float ax = colw[x];
    for (int c = 0; c < 2; ++c) {
      const float a0 = a[2 * c0 + c], a1 = a[2 * c1 + c], b0 = b[2 * c0 + c], b1 = b[2 * c1 + c];
      const float top = a0 + ax * (a1 - a0), bot = b0 + ax * (b1 - b0);
      dst[2 * x + c] = (top + ay * (bot - top)) * up;
    }
  }
}

void grey_row(const unsigned char* s, int channels, int w, float* d) {
  if (channels == 1) {
    for (int x = 0; x < w; ++x) d[x] = s[x];
    return;
  }
  int xs = 0;
#if defined(__AVX2__)
  if (w >= 8) {  // 8 pixels (24 bytes) at a time: bytes to channels, widened, then as the scalar loop
    // Byte c + 3 i of the 24 for pixels i = 0..4 from the first 16 bytes, i = 5..7 from bytes 8..23.
    const __m128i lo_idx[3] = {_mm_setr_epi8(0, 3, 6, 9, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
                               _mm_setr_epi8(1, 4, 7, 10, 13, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
                               _mm_setr_epi8(2, 5, 8, 11, 14, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1)};
    const __m128i hi_idx[3] = {_mm_setr_epi8(-1, -1, -1, -1, -1, 7, 10, 13, -1, -1, -1, -1, -1, -1, -1, -1),
                               _mm_setr_epi8(-1, -1, -1, -1, -1, 8, 11, 14, -1, -1, -1, -1, -1, -1, -1, -1),
                               _mm_setr_epi8(-1, -1, -1, -1, -1, 9, 12, 15, -1, -1, -1, -1, -1, -1, -1, -1)};
    const __m256 kr = _mm256_set1_ps(0.299f), kg = _mm256_set1_ps(0.587f), kb = _mm256_set1_ps(0.114f);
    auto block = [&](int x) {
      const __m128i lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 3 * x));      // bytes 0..15
      const __m128i hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 3 * x + 8));  // bytes 8..23
      __m256 ch[3];
      for (int c = 0; c < 3; ++c) {
        const __m128i b8 = _mm_or_si128(_mm_shuffle_epi8(lo, lo_idx[c]), _mm_shuffle_epi8(hi, hi_idx[c]));
        ch[c] = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(b8));  // exact
      }
      _mm256_storeu_ps(d + x, _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(kr, ch[0]), _mm256_mul_ps(kg, ch[1])),
                                            _mm256_mul_ps(kb, ch[2])));
    };
    int x = 0;
    for (; x + 8 <= w; x += 8) block(x);
    if (x < w) block(w - 8);  // overlaps: rewrites the same values
    xs = w;
  }
#elif defined(MTC_FLOW_NEON)
  if (w >= 8) {  // 8 pixels (24 bytes) at a time: de-interleaved by the load, widened exactly, then as the scalar loop
    const float32x4_t kr = vdupq_n_f32(0.299f), kg = vdupq_n_f32(0.587f), kb = vdupq_n_f32(0.114f);
    auto block = [&](int x) {
      const uint8x8x3_t px = vld3_u8(s + 3 * x);
      float32x4_t ch[3][2];
      for (int c = 0; c < 3; ++c) {
        const uint16x8_t v = vmovl_u8(px.val[c]);
        ch[c][0] = vcvtq_f32_u32(vmovl_u16(vget_low_u16(v)));
        ch[c][1] = vcvtq_f32_u32(vmovl_u16(vget_high_u16(v)));
      }
      for (int k = 0; k < 2; ++k)
        vst1q_f32(d + x + 4 * k, vaddq_f32(vaddq_f32(vmulq_f32(kr, ch[0][k]), vmulq_f32(kg, ch[1][k])),
                                           vmulq_f32(kb, ch[2][k])));
    };
    int x = 0;
    for (; x + 8 <= w; x += 8) block(x);
    if (x < w) block(w - 8);  // overlaps: rewrites the same values
    xs = w;
  }
#endif
  for (int x = xs; x < w; ++x) d[x] = 0.299f * s[3 * x] + 0.587f * s[3 * x + 1] + 0.114f * s[3 * x + 2];
}

}  // namespace MTC_FLOW_KERNEL_NS
}  // namespace kernels
}  // namespace flow
}  // namespace mtc
