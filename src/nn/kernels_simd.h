// nn/kernels_simd.h — a 16-float vector type V for the optimized kernels (kernels_impl.h),
// with one definition per instruction set, chosen by MTC_NN_ISA before inclusion:
//   0  portable C++ (float[16] loops, left to the compiler's auto-vectorizer) — kernels_fast.cpp
//   1  AVX2 + FMA: two __m256                                                — kernels_conv_avx2.cpp
//   2  AVX-512F: one __m512                                                  — kernels_conv_avx512.cpp
// Everything here lives in the namespace MTC_NN_NS (portable / avx2 / avx512), so the inline
// functions of different ISA builds never merge at link time. Included only by those three TUs.
#pragma once
#ifndef MTC_NN_ISA
#error "define MTC_NN_ISA (0 portable, 1 avx2, 2 avx512) before including nn/kernels_simd.h"
#endif
#if MTC_NN_ISA > 0
#include <immintrin.h>
#endif
#include <cmath>

namespace mtc {
namespace nn {
namespace MTC_NN_NS {

constexpr int kLanes = 16;  // floats per V, for every ISA (the packed weight block width)

#if MTC_NN_ISA == 2
struct V {
  __m512 v;
};
inline V vzero() { return {_mm512_setzero_ps()}; }
inline V vset1(float x) { return {_mm512_set1_ps(x)}; }
inline V vload(const float* p) { return {_mm512_loadu_ps(p)}; }
inline __mmask16 lane_mask(int n) { return __mmask16((1u << n) - 1u); }
inline V vloadn(const float* p, int n) { return {_mm512_maskz_loadu_ps(lane_mask(n), p)}; }
inline void vstore(float* p, V a) { _mm512_storeu_ps(p, a.v); }
inline void vstoren(float* p, V a, int n) { _mm512_mask_storeu_ps(p, lane_mask(n), a.v); }
inline V vfma(V a, V b, V c) { return {_mm512_fmadd_ps(a.v, b.v, c.v)}; }  // a * b + c
inline V vadd(V a, V b) { return {_mm512_add_ps(a.v, b.v)}; }
inline V vmul(V a, V b) { return {_mm512_mul_ps(a.v, b.v)}; }
inline V vmax(V a, V b) { return {_mm512_max_ps(a.v, b.v)}; }
inline V vmin(V a, V b) { return {_mm512_min_ps(a.v, b.v)}; }
inline V vdiv(V a, V b) { return {_mm512_div_ps(a.v, b.v)}; }
// e^x for x in [-87.3, 88.3] (clamped): x = n ln2 + r, |r| <= ln2/2; e^r by the degree-7
// minimax polynomial of Cephes' expf (error ~1 ulp); times 2^n by scalef.
inline V vexp(V x) {
  __m512 v = _mm512_min_ps(_mm512_max_ps(x.v, _mm512_set1_ps(-87.3f)), _mm512_set1_ps(88.3f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(v, _mm512_set1_ps(1.44269504089f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  v = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), v);
  v = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), v);
  __m512 p = _mm512_set1_ps(1.9875691500e-4f);
  p = _mm512_fmadd_ps(p, v, _mm512_set1_ps(1.3981999507e-3f));
  p = _mm512_fmadd_ps(p, v, _mm512_set1_ps(8.3334519073e-3f));
  p = _mm512_fmadd_ps(p, v, _mm512_set1_ps(4.1665795894e-2f));
  p = _mm512_fmadd_ps(p, v, _mm512_set1_ps(1.6666665459e-1f));
  p = _mm512_fmadd_ps(p, v, _mm512_set1_ps(5.0000001201e-1f));
  p = _mm512_fmadd_ps(p, _mm512_mul_ps(v, v), _mm512_add_ps(v, _mm512_set1_ps(1.f)));
  return {_mm512_scalef_ps(p, n)};
}

#elif MTC_NN_ISA == 1
struct V {
  __m256 lo, hi;
};
inline V vzero() { return {_mm256_setzero_ps(), _mm256_setzero_ps()}; }
inline V vset1(float x) { return {_mm256_set1_ps(x), _mm256_set1_ps(x)}; }
inline V vload(const float* p) { return {_mm256_loadu_ps(p), _mm256_loadu_ps(p + 8)}; }
// Lane i of the mask is all-ones when i < n (i = 0..7 for the low half, 8..15 the high half).
inline __m256i half_mask(int n) {
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), idx);
}
inline V vloadn(const float* p, int n) {
  return {_mm256_maskload_ps(p, half_mask(n)), _mm256_maskload_ps(p + 8, half_mask(n - 8))};
}
inline void vstore(float* p, V a) {
  _mm256_storeu_ps(p, a.lo);
  _mm256_storeu_ps(p + 8, a.hi);
}
inline void vstoren(float* p, V a, int n) {
  _mm256_maskstore_ps(p, half_mask(n), a.lo);
  _mm256_maskstore_ps(p + 8, half_mask(n - 8), a.hi);
}
inline V vfma(V a, V b, V c) {
  return {_mm256_fmadd_ps(a.lo, b.lo, c.lo), _mm256_fmadd_ps(a.hi, b.hi, c.hi)};
}
inline V vadd(V a, V b) { return {_mm256_add_ps(a.lo, b.lo), _mm256_add_ps(a.hi, b.hi)}; }
inline V vmul(V a, V b) { return {_mm256_mul_ps(a.lo, b.lo), _mm256_mul_ps(a.hi, b.hi)}; }
inline V vmax(V a, V b) { return {_mm256_max_ps(a.lo, b.lo), _mm256_max_ps(a.hi, b.hi)}; }
inline V vmin(V a, V b) { return {_mm256_min_ps(a.lo, b.lo), _mm256_min_ps(a.hi, b.hi)}; }
inline V vdiv(V a, V b) { return {_mm256_div_ps(a.lo, b.lo), _mm256_div_ps(a.hi, b.hi)}; }
// e^x as in the AVX-512 branch; 2^n is added to the exponent bits (n in [-126, 127]).
inline __m256 exp8(__m256 v) {
  v = _mm256_min_ps(_mm256_max_ps(v, _mm256_set1_ps(-87.3f)), _mm256_set1_ps(88.3f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(v, _mm256_set1_ps(1.44269504089f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  v = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), v);
  v = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), v);
  __m256 p = _mm256_set1_ps(1.9875691500e-4f);
  p = _mm256_fmadd_ps(p, v, _mm256_set1_ps(1.3981999507e-3f));
  p = _mm256_fmadd_ps(p, v, _mm256_set1_ps(8.3334519073e-3f));
  p = _mm256_fmadd_ps(p, v, _mm256_set1_ps(4.1665795894e-2f));
  p = _mm256_fmadd_ps(p, v, _mm256_set1_ps(1.6666665459e-1f));
  p = _mm256_fmadd_ps(p, v, _mm256_set1_ps(5.0000001201e-1f));
  p = _mm256_fmadd_ps(p, _mm256_mul_ps(v, v), _mm256_add_ps(v, _mm256_set1_ps(1.f)));
  const __m256i e = _mm256_slli_epi32(_mm256_cvtps_epi32(n), 23);
  return _mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(p), e));
}
inline V vexp(V x) { return {exp8(x.lo), exp8(x.hi)}; }

#else
struct V {
  float f[16];
};
inline V vzero() {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = 0.f;
  return r;
}
inline V vset1(float x) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = x;
  return r;
}
inline V vload(const float* p) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = p[i];
  return r;
}
inline V vloadn(const float* p, int n) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = i < n ? p[i] : 0.f;
  return r;
}
inline void vstore(float* p, V a) {
  for (int i = 0; i < 16; ++i) p[i] = a.f[i];
}
inline void vstoren(float* p, V a, int n) {
  for (int i = 0; i < n; ++i) p[i] = a.f[i];
}
inline V vfma(V a, V b, V c) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] * b.f[i] + c.f[i];
  return r;
}
inline V vadd(V a, V b) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] + b.f[i];
  return r;
}
inline V vmul(V a, V b) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] * b.f[i];
  return r;
}
inline V vmax(V a, V b) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] > b.f[i] ? a.f[i] : b.f[i];
  return r;
}
inline V vmin(V a, V b) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] < b.f[i] ? a.f[i] : b.f[i];
  return r;
}
inline V vdiv(V a, V b) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = a.f[i] / b.f[i];
  return r;
}
inline V vexp(V a) {
  V r;
  for (int i = 0; i < 16; ++i) r.f[i] = std::exp(a.f[i]);
  return r;
}
#endif

// Native parts of V, for the GEMM register tile (kernels_impl.h tile()): arrays of a native
// vector type stay in registers where arrays of the two-register AVX2 V did not (GCC spilled
// one half of every accumulator).
#if MTC_NN_ISA == 2
using P = __m512;
constexpr int kParts = 1;
inline P pload(const float* p) { return _mm512_loadu_ps(p); }
inline P pset1(float x) { return _mm512_set1_ps(x); }
inline P pfma(P a, P b, P c) { return _mm512_fmadd_ps(a, b, c); }
inline V vjoin(const P* q) { return {q[0]}; }
inline void vsplit(V a, P* q) { q[0] = a.v; }
#elif MTC_NN_ISA == 1
using P = __m256;
constexpr int kParts = 2;
inline P pload(const float* p) { return _mm256_loadu_ps(p); }
inline P pset1(float x) { return _mm256_set1_ps(x); }
inline P pfma(P a, P b, P c) { return _mm256_fmadd_ps(a, b, c); }
inline V vjoin(const P* q) { return {q[0], q[1]}; }
inline void vsplit(V a, P* q) { q[0] = a.lo; q[1] = a.hi; }
#else
using P = V;
constexpr int kParts = 1;
inline P pload(const float* p) { return vload(p); }
inline P pset1(float x) { return vset1(x); }
inline P pfma(P a, P b, P c) { return vfma(a, b, c); }
inline V vjoin(const P* q) { return q[0]; }
inline void vsplit(V a, P* q) { q[0] = a; }
#endif
constexpr int kPartLanes = kLanes / kParts;

// Horizontal sum in a fixed order (halves, then quarters, ...).
#if MTC_NN_ISA >= 1
inline float hsum8(__m256 s8) {
  __m128 s4 = _mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps(s8, 1));
  s4 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
  s4 = _mm_add_ss(s4, _mm_shuffle_ps(s4, s4, 1));
  return _mm_cvtss_f32(s4);
}
#endif
#if MTC_NN_ISA == 2
inline float vhsum(V a) {
  return hsum8(_mm256_add_ps(_mm512_castps512_ps256(a.v), _mm512_extractf32x8_ps(a.v, 1)));
}
#elif MTC_NN_ISA == 1
inline float vhsum(V a) { return hsum8(_mm256_add_ps(a.lo, a.hi)); }
#else
inline float vhsum(V a) {
  float s = 0.f;
  for (int i = 0; i < 16; ++i) s += a.f[i];
  return s;
}
#endif

// sigmoid(x) = 1 / (1 + e^-x); tanh(x) = (e^2x - 1) / (e^2x + 1), |x| clamped to 9 where
// tanh is 1 to float precision (absolute error of this form near 0: ~1e-7).
inline V vsigmoid(V a) { return vdiv(vset1(1.f), vadd(vset1(1.f), vexp(vmul(a, vset1(-1.f))))); }
inline V vtanh(V a) {
  const V t = vexp(vmul(vmin(vmax(a, vset1(-9.f)), vset1(9.f)), vset1(2.f)));
  return vdiv(vadd(t, vset1(-1.f)), vadd(t, vset1(1.f)));
}

}  // namespace MTC_NN_NS
}  // namespace nn
}  // namespace mtc
