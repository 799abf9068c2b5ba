// nn/kernels_simd.h — a 16-float vector type V for the optimized kernels (kernels_impl.h),
// with one definition per instruction set, chosen by MTC_NN_ISA before inclusion:
//   0  portable C++ (float[16] loops, left to the compiler's auto-vectorizer) — kernels_fast.cpp
//   1  AVX2 + FMA: two __m256                                                — kernels_conv_avx2.cpp
//   2  AVX-512F: one __m512                                                  — kernels_conv_avx512.cpp
//   3  ARM NEON (AArch64 Advanced SIMD, or ARMv7 -mfpu=neon): four float32x4_t — kernels_conv_neon.cpp
// Everything here lives in the namespace MTC_NN_NS (portable / avx2 / avx512 / neon), so the
// inline functions of different ISA builds never merge at link time. Included only by those TUs.
#pragma once
#ifndef MTC_NN_ISA
#error "define MTC_NN_ISA (0 portable, 1 avx2, 2 avx512, 3 neon) before including nn/kernels_simd.h"
#endif
#if MTC_NN_ISA == 1 || MTC_NN_ISA == 2
#include <immintrin.h>
#elif MTC_NN_ISA == 3
#include <arm_neon.h>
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

#elif MTC_NN_ISA == 3
// Four q registers. AArch64 (and ARMv7 with VFPv4) fuse the multiply-add (vfmaq_f32, one
// rounding, as FMA on x86); plain ARMv7 NEON multiplies then adds (vmlaq_f32, two roundings).
// ARMv7 NEON also flushes subnormal floats to zero; both differences stay inside the
// optimised-versus-reference tolerances of tests/test_nn_kernels.cpp.
typedef float32x4_t Q;
#if defined(__aarch64__) || defined(__ARM_FEATURE_FMA)
inline Q qfma(Q a, Q b, Q c) { return vfmaq_f32(c, a, b); }  // a * b + c
#else
inline Q qfma(Q a, Q b, Q c) { return vmlaq_f32(c, a, b); }
#endif
struct V {
  Q q[4];
};
inline V vzero() {
  const Q z = vdupq_n_f32(0.f);
  return {{z, z, z, z}};
}
inline V vset1(float x) {
  const Q b = vdupq_n_f32(x);
  return {{b, b, b, b}};
}
inline V vload(const float* p) { return {{vld1q_f32(p), vld1q_f32(p + 4), vld1q_f32(p + 8), vld1q_f32(p + 12)}}; }
// First n lanes from p, the rest zero; reads only p[0..n-1].
inline V vloadn(const float* p, int n) {
  float t[16] = {};
  for (int i = 0; i < n && i < 16; ++i) t[i] = p[i];
  return vload(t);
}
inline void vstore(float* p, V a) {
  vst1q_f32(p, a.q[0]);
  vst1q_f32(p + 4, a.q[1]);
  vst1q_f32(p + 8, a.q[2]);
  vst1q_f32(p + 12, a.q[3]);
}
inline void vstoren(float* p, V a, int n) {
  float t[16];
  vstore(t, a);
  for (int i = 0; i < n && i < 16; ++i) p[i] = t[i];
}
#define MTC_NN_NEON_MAP2(name, op)                                               \
  inline V name(V a, V b) {                                                      \
    return {{op(a.q[0], b.q[0]), op(a.q[1], b.q[1]), op(a.q[2], b.q[2]), op(a.q[3], b.q[3])}}; \
  }
MTC_NN_NEON_MAP2(vadd, vaddq_f32)
MTC_NN_NEON_MAP2(vmul, vmulq_f32)
MTC_NN_NEON_MAP2(vmax, vmaxq_f32)
MTC_NN_NEON_MAP2(vmin, vminq_f32)
#undef MTC_NN_NEON_MAP2
inline V vfma(V a, V b, V c) {
  return {{qfma(a.q[0], b.q[0], c.q[0]), qfma(a.q[1], b.q[1], c.q[1]), qfma(a.q[2], b.q[2], c.q[2]),
           qfma(a.q[3], b.q[3], c.q[3])}};
}
#if defined(__aarch64__)
inline Q qdiv(Q a, Q b) { return vdivq_f32(a, b); }
#else
// ARMv7 NEON has no division: lane by lane in VFP (IEEE, correctly rounded).
inline Q qdiv(Q a, Q b) {
  float x[4], y[4];
  vst1q_f32(x, a);
  vst1q_f32(y, b);
  for (int i = 0; i < 4; ++i) x[i] /= y[i];
  return vld1q_f32(x);
}
#endif
inline V vdiv(V a, V b) {
  return {{qdiv(a.q[0], b.q[0]), qdiv(a.q[1], b.q[1]), qdiv(a.q[2], b.q[2]), qdiv(a.q[3], b.q[3])}};
}
// e^x as in the AVX2 branch (Cephes' degree-7 polynomial on x - n ln2); n = x log2(e) rounded
// half away from zero (vcvtq truncates, so +-0.5 first), 2^n added to the exponent bits.
inline Q qexp(Q v) {
  v = vminq_f32(vmaxq_f32(v, vdupq_n_f32(-87.3f)), vdupq_n_f32(88.3f));
  const Q t = vmulq_f32(v, vdupq_n_f32(1.44269504089f));
  const uint32x4_t neg = vcltq_f32(t, vdupq_n_f32(0.f));
  const Q half = vbslq_f32(neg, vdupq_n_f32(-0.5f), vdupq_n_f32(0.5f));
  const int32x4_t ni = vcvtq_s32_f32(vaddq_f32(t, half));
  const Q n = vcvtq_f32_s32(ni);
  v = vsubq_f32(v, vmulq_f32(n, vdupq_n_f32(0.693359375f)));
  v = vsubq_f32(v, vmulq_f32(n, vdupq_n_f32(-2.12194440e-4f)));
  Q p = vdupq_n_f32(1.9875691500e-4f);
  p = qfma(p, v, vdupq_n_f32(1.3981999507e-3f));
  p = qfma(p, v, vdupq_n_f32(8.3334519073e-3f));
  p = qfma(p, v, vdupq_n_f32(4.1665795894e-2f));
  p = qfma(p, v, vdupq_n_f32(1.6666665459e-1f));
  p = qfma(p, v, vdupq_n_f32(5.0000001201e-1f));
  p = qfma(p, vmulq_f32(v, v), vaddq_f32(v, vdupq_n_f32(1.f)));
  const int32x4_t e = vshlq_n_s32(ni, 23);
  return vreinterpretq_f32_s32(vaddq_s32(vreinterpretq_s32_f32(p), e));
}
inline V vexp(V x) { return {{qexp(x.q[0]), qexp(x.q[1]), qexp(x.q[2]), qexp(x.q[3])}}; }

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
#elif MTC_NN_ISA == 3
using P = Q;
constexpr int kParts = 4;
inline P pload(const float* p) { return vld1q_f32(p); }
inline P pset1(float x) { return vdupq_n_f32(x); }
inline P pfma(P a, P b, P c) { return qfma(a, b, c); }
inline V vjoin(const P* q) { return {{q[0], q[1], q[2], q[3]}}; }
inline void vsplit(V a, P* q) {
  for (int i = 0; i < 4; ++i) q[i] = a.q[i];
}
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
#if MTC_NN_ISA == 1 || MTC_NN_ISA == 2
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
#elif MTC_NN_ISA == 3
inline float vhsum(V a) {
  const Q s4 = vaddq_f32(vaddq_f32(a.q[0], a.q[2]), vaddq_f32(a.q[1], a.q[3]));  // halves, quarters
  const float32x2_t s2 = vadd_f32(vget_low_f32(s4), vget_high_f32(s4));
  return vget_lane_f32(s2, 0) + vget_lane_f32(s2, 1);
}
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
