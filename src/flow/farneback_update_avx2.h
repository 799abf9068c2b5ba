// flow/farneback_update_avx2.h — Farneback's update_matrices (Farnebäck 2003, Sec. 4) for 8
// pixels at a time with AVX2, included by farneback_kernels_impl.h in the AVX2 and AVX-512
// builds. Each pixel's bilinear read of the next frame's 5 coefficients is 4 contiguous loads
// weighted across the channel lanes (as the scalar loop's SLP code does), then an 8x8 transpose
// turns pixels x channels into channels x pixels for the rest; the 5 results are stored as the 5
// planes of M's row, and pixels near the border get their certainty as a per-lane factor. Lane by
// lane the same operations in the same order as update_matrices_ref without FMA: bit for bit the
// same floats (the flow test compares the builds). Reads up to 3 floats past a pixel's 5 (R is
// padded).
#pragma once
#include <immintrin.h>

namespace mtc {
namespace flow {
namespace kernels {
namespace MTC_FLOW_KERNEL_NS {
namespace {

inline void transpose8(__m256 r[8]) {
  const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
  const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
  const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
  const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
  const __m256 s0 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0)), s1 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 s2 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0)), s3 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 s4 = _mm256_shuffle_ps(t4, t6, _MM_SHUFFLE(1, 0, 1, 0)), s5 = _mm256_shuffle_ps(t4, t6, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 s6 = _mm256_shuffle_ps(t5, t7, _MM_SHUFFLE(1, 0, 1, 0)), s7 = _mm256_shuffle_ps(t5, t7, _MM_SHUFFLE(3, 2, 3, 2));
  r[0] = _mm256_permute2f128_ps(s0, s4, 0x20);
  r[1] = _mm256_permute2f128_ps(s1, s5, 0x20);
  r[2] = _mm256_permute2f128_ps(s2, s6, 0x20);
  r[3] = _mm256_permute2f128_ps(s3, s7, 0x20);
  r[4] = _mm256_permute2f128_ps(s0, s4, 0x31);
  r[5] = _mm256_permute2f128_ps(s1, s5, 0x31);
  r[6] = _mm256_permute2f128_ps(s2, s6, 0x31);
  r[7] = _mm256_permute2f128_ps(s3, s7, 0x31);
}

// Pixels x .. x + 7 of row y (0 <= x, x + 8 <= w) into M_ROW (row y of M: 5 planes of w floats).
// SCALE: null for pixels at least kBorder from every edge, else the 8 pixels' certainties
// (border_scale; 1 inside, and a product by 1 is exact).
inline void update_matrices_8(const float* R0, const float* R1, const float* flow, int w, int h, int y, int x,
                              float* m_row, const float* scale) {
  const float* fl = flow + (size_t(y) * w + x) * 2;
  const __m256 f0 = _mm256_loadu_ps(fl), f1 = _mm256_loadu_ps(fl + 8);
  // (dx, dy) pairs apart: shuffle within the 128-bit lanes, then order the 64-bit quarters.
  const __m256 dx = _mm256_castpd_ps(_mm256_permute4x64_pd(
      _mm256_castps_pd(_mm256_shuffle_ps(f0, f1, _MM_SHUFFLE(2, 0, 2, 0))), _MM_SHUFFLE(3, 1, 2, 0)));
  const __m256 dy = _mm256_castpd_ps(_mm256_permute4x64_pd(
      _mm256_castps_pd(_mm256_shuffle_ps(f0, f1, _MM_SHUFFLE(3, 1, 3, 1))), _MM_SHUFFLE(3, 1, 2, 0)));
  const __m256 xf = _mm256_add_ps(_mm256_set1_ps(float(x)), _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7));  // exact
  const __m256 fx = _mm256_add_ps(xf, dx), fy = _mm256_add_ps(_mm256_set1_ps(float(y)), dy);
  const __m256 flx = _mm256_floor_ps(fx), fly = _mm256_floor_ps(fy);
  // floor(fx) in [0, w - 1) and floor(fy) in [0, h - 1); false for NaN, as the int test is.
  const __m256 zero = _mm256_setzero_ps();
  const __m256 in = _mm256_and_ps(
      _mm256_and_ps(_mm256_cmp_ps(flx, zero, _CMP_GE_OQ), _mm256_cmp_ps(fly, zero, _CMP_GE_OQ)),
      _mm256_and_ps(_mm256_cmp_ps(flx, _mm256_set1_ps(float(w - 1)), _CMP_LT_OQ),
                    _mm256_cmp_ps(fly, _mm256_set1_ps(float(h - 1)), _CMP_LT_OQ)));
  const __m256i inm = _mm256_castps_si256(in);
  const __m256i x1 = _mm256_and_si256(_mm256_cvttps_epi32(flx), inm);  // lanes outside read pixel 0
  const __m256i y1 = _mm256_and_si256(_mm256_cvttps_epi32(fly), inm);
  alignas(32) int off[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(off),
                     _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y1, _mm256_set1_epi32(w)), x1),
                                        _mm256_set1_epi32(5)));
  const __m256 tx = _mm256_sub_ps(fx, flx), ty = _mm256_sub_ps(fy, fly);
  const __m256 one = _mm256_set1_ps(1.f);
  const __m256 ux = _mm256_sub_ps(one, tx), uy = _mm256_sub_ps(one, ty);
  alignas(32) float wt[4][8];
  _mm256_store_ps(wt[0], _mm256_mul_ps(ux, uy));  // w00
  _mm256_store_ps(wt[1], _mm256_mul_ps(tx, uy));  // w01
  _mm256_store_ps(wt[2], _mm256_mul_ps(ux, ty));  // w10
  _mm256_store_ps(wt[3], _mm256_mul_ps(tx, ty));  // w11
  // Read the weights and offsets back from memory (one broadcast or load each) rather than let
  // the compiler shuffle them out of registers (two instructions each, and spills).
  __asm__ __volatile__("" : : "r"(wt), "r"(off) : "memory");
  const size_t row = size_t(w) * 5;
  __m256 r[8], a[8];
  const float* r0 = R0 + (size_t(y) * w + x) * 5;
#pragma GCC unroll 8
  for (int i = 0; i < 8; ++i) {  // per pixel: lanes 0..4 = r[c] = w00 p[c] + w01 p[5 + c] + w10 q[c] + w11 q[5 + c]
    const float* p = R1 + off[i];
    const __m256 s = _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(wt[0][i]), _mm256_loadu_ps(p)),
                                   _mm256_mul_ps(_mm256_set1_ps(wt[1][i]), _mm256_loadu_ps(p + 5)));
    const __m256 t = _mm256_add_ps(s, _mm256_mul_ps(_mm256_set1_ps(wt[2][i]), _mm256_loadu_ps(p + row)));
    r[i] = _mm256_add_ps(t, _mm256_mul_ps(_mm256_set1_ps(wt[3][i]), _mm256_loadu_ps(p + row + 5)));
    a[i] = _mm256_loadu_ps(r0 + 5 * i);  // this frame's coefficients, lanes 0..4
  }
  transpose8(r);  // r[c]: channel c of the 8 pixels
  transpose8(a);
  const __m256 half = _mm256_set1_ps(0.5f), quarter = _mm256_set1_ps(0.25f);
  // Inside: A = (A1 + A2) / 2 and b2 sampled; outside: A1 alone, no b2.
  const __m256 bx1 = _mm256_and_ps(r[0], in), by1 = _mm256_and_ps(r[1], in);
  __m256 a11 = _mm256_blendv_ps(a[2], _mm256_mul_ps(half, _mm256_add_ps(a[2], r[2])), in);
  __m256 a22 = _mm256_blendv_ps(a[3], _mm256_mul_ps(half, _mm256_add_ps(a[3], r[3])), in);
  __m256 a12 = _mm256_blendv_ps(_mm256_mul_ps(half, a[4]), _mm256_mul_ps(quarter, _mm256_add_ps(a[4], r[4])), in);
  // delta_b = -(b2 - b1) / 2 + A d
  __m256 h1 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(half, _mm256_sub_ps(a[0], bx1)), _mm256_mul_ps(a11, dx)),
                                  _mm256_mul_ps(a12, dy));
  __m256 h2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(half, _mm256_sub_ps(a[1], by1)), _mm256_mul_ps(a12, dx)),
                                  _mm256_mul_ps(a22, dy));
  if (scale) {  // certainty at the border (update_matrices_ref: after delta_b, before the products)
    const __m256 sc = _mm256_loadu_ps(scale);
    a11 = _mm256_mul_ps(a11, sc);
    a22 = _mm256_mul_ps(a22, sc);
    a12 = _mm256_mul_ps(a12, sc);
    h1 = _mm256_mul_ps(h1, sc);
    h2 = _mm256_mul_ps(h2, sc);
  }
  float* out = m_row + x;  // plane c at out + c w
  _mm256_storeu_ps(out, _mm256_add_ps(_mm256_mul_ps(a11, a11), _mm256_mul_ps(a12, a12)));          // G11
  _mm256_storeu_ps(out + w, _mm256_mul_ps(a12, _mm256_add_ps(a11, a22)));                          // G12
  _mm256_storeu_ps(out + 2 * size_t(w), _mm256_add_ps(_mm256_mul_ps(a22, a22), _mm256_mul_ps(a12, a12)));  // G22
  _mm256_storeu_ps(out + 3 * size_t(w), _mm256_add_ps(_mm256_mul_ps(a11, h1), _mm256_mul_ps(a12, h2)));    // h1
  _mm256_storeu_ps(out + 4 * size_t(w), _mm256_add_ps(_mm256_mul_ps(a12, h1), _mm256_mul_ps(a22, h2)));    // h2
}

}  // namespace
}  // namespace MTC_FLOW_KERNEL_NS
}  // namespace kernels
}  // namespace flow
}  // namespace mtc
