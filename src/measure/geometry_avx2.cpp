// measure/geometry_avx2.cpp — AVX2 row of the bilinear crop warp; see warp_impl.h. Groups of 8
// crop pixels whose 4 taps all lie inside the image (and 1 px from its right edge, so that the
// 4-byte tap gathers stay inside the row) are done with gathers. With the replicate border every
// group is: the clamped taps (as pixel()'s edge path clamps them) are gathered, a tap in the last
// column from one byte earlier and shifted, so no gather reads past the image. Other groups go
// pixel by pixel.
#pragma GCC optimize("fp-contract=off")
#include <immintrin.h>

#include "measure/warp_impl.h"

namespace mtc {
namespace measure {
namespace warp_detail {

void row_avx2(const Row& r, int n, float* out) {
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 one = _mm256_set1_ps(1.f), zero = _mm256_setzero_ps();
  const __m256 xmax = _mm256_set1_ps(float(r.W - 1)), ymax = _mm256_set1_ps(float(r.H - 1));
  const __m256i mask8 = _mm256_set1_epi32(0xff);
  const __m256i three = _mm256_set1_epi32(3), strd = _mm256_set1_epi32(int(r.stride));
  const __m256i xlim = _mm256_set1_epi32(r.W - 3), ylim = _mm256_set1_epi32(r.H - 2);
  const __m256 k = _mm256_set1_ps(r.k), lo = _mm256_set1_ps(r.lo);
  const int* base = reinterpret_cast<const int*>(r.base);
  const int stride_i = int(r.stride);
  // Replicate border: clamped taps in the SIMD path too (W >= 2, so a tap gathered from one byte
  // before column W-1 stays inside the image).
  const bool clamp_taps = r.replicate && r.W >= 2;
  const __m256i one_i = _mm256_set1_epi32(1), wm1 = _mm256_set1_epi32(r.W - 1), hm1 = _mm256_set1_epi32(r.H - 1);
  alignas(32) float ch[3][8];
  int u = 0;
  for (; u + 8 <= n; u += 8) {
    const __m256 fu = _mm256_add_ps(_mm256_set1_ps(float(u)), lane);
    __m256 x = _mm256_add_ps(_mm256_set1_ps(r.px0), _mm256_mul_ps(_mm256_set1_ps(r.dx), fu));
    __m256 y = _mm256_add_ps(_mm256_set1_ps(r.py0), _mm256_mul_ps(_mm256_set1_ps(r.dy), fu));
    if (r.replicate) {
      x = _mm256_min_ps(_mm256_max_ps(x, zero), xmax);
      y = _mm256_min_ps(_mm256_max_ps(y, zero), ymax);
    }
    const __m256 fx0 = _mm256_floor_ps(x), fy0 = _mm256_floor_ps(y);
    const __m256i x0 = _mm256_cvttps_epi32(fx0), y0 = _mm256_cvttps_epi32(fy0);
    // all 8 inside: 0 <= x0 <= W-3, 0 <= y0 <= H-2 (NaN coordinates convert to INT_MIN: outside)
    const __m256i bad = _mm256_or_si256(
        _mm256_or_si256(_mm256_cmpgt_epi32(_mm256_setzero_si256(), x0), _mm256_cmpgt_epi32(x0, xlim)),
        _mm256_or_si256(_mm256_cmpgt_epi32(_mm256_setzero_si256(), y0), _mm256_cmpgt_epi32(y0, ylim)));
    const __m256 wx = _mm256_sub_ps(x, fx0), wy = _mm256_sub_ps(y, fy0);
    const __m256 ax = _mm256_sub_ps(one, wx), ay = _mm256_sub_ps(one, wy);
    const __m256 w00 = _mm256_mul_ps(ax, ay), w10 = _mm256_mul_ps(wx, ay), w01 = _mm256_mul_ps(ax, wy),
                 w11 = _mm256_mul_ps(wx, wy);
    __m256i g00, g10, g01, g11;
    if (!_mm256_testz_si256(bad, bad)) {
      if (!clamp_taps) {
        for (int i = 0; i < 8; ++i) pixel(r, u + i, out + size_t(u + i) * 3);
        continue;
      }
      // Replicate border, a tap on the last row or column (x, y clamped: 0 <= x0 <= W-1, 0 <= y0
      // <= H-1): pixel()'s edge path, whose clamped taps are x1 = min(x0 + 1, W-1), y1 = min(y0 + 1,
      // H-1) with the same weights in the same order (its sum starts at +0 and every product is
      // >= +0, so the first addition is exact). Taps in column W-1 are gathered from one byte
      // earlier and shifted down by 8 bits.
      const __m256i x1 = _mm256_min_epi32(_mm256_add_epi32(x0, one_i), wm1);
      const __m256i y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one_i), hm1);
      const __m256i s0 = _mm256_and_si256(_mm256_cmpeq_epi32(x0, wm1), one_i);  // 1 in column W-1
      const __m256i s1 = _mm256_and_si256(_mm256_cmpeq_epi32(x1, wm1), one_i);
      const __m256i c0 = _mm256_sub_epi32(_mm256_mullo_epi32(x0, three), s0);
      const __m256i c1 = _mm256_sub_epi32(_mm256_mullo_epi32(x1, three), s1);
      const __m256i r0 = _mm256_mullo_epi32(y0, strd), r1 = _mm256_mullo_epi32(y1, strd);
      const __m256i sh0 = _mm256_slli_epi32(s0, 3), sh1 = _mm256_slli_epi32(s1, 3);
      g00 = _mm256_srlv_epi32(_mm256_i32gather_epi32(base, _mm256_add_epi32(r0, c0), 1), sh0);
      g10 = _mm256_srlv_epi32(_mm256_i32gather_epi32(base, _mm256_add_epi32(r0, c1), 1), sh1);
      g01 = _mm256_srlv_epi32(_mm256_i32gather_epi32(base, _mm256_add_epi32(r1, c0), 1), sh0);
      g11 = _mm256_srlv_epi32(_mm256_i32gather_epi32(base, _mm256_add_epi32(r1, c1), 1), sh1);
    } else {
      const __m256i o00 = _mm256_add_epi32(_mm256_mullo_epi32(y0, strd), _mm256_mullo_epi32(x0, three));
      const __m256i o10 = _mm256_add_epi32(o00, three);
      const __m256i o01 = _mm256_add_epi32(o00, _mm256_set1_epi32(stride_i));
      const __m256i o11 = _mm256_add_epi32(o01, three);
      g00 = _mm256_i32gather_epi32(base, o00, 1), g10 = _mm256_i32gather_epi32(base, o10, 1);
      g01 = _mm256_i32gather_epi32(base, o01, 1), g11 = _mm256_i32gather_epi32(base, o11, 1);
    }
    for (int c = 0; c < 3; ++c) {
      const int sh = 8 * c;
      auto tap = [&](__m256i g) {
        return _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(g, sh), mask8));
      };
      __m256 acc = _mm256_mul_ps(w00, tap(g00));
      acc = _mm256_add_ps(acc, _mm256_mul_ps(w10, tap(g10)));
      acc = _mm256_add_ps(acc, _mm256_mul_ps(w01, tap(g01)));
      acc = _mm256_add_ps(acc, _mm256_mul_ps(w11, tap(g11)));
      _mm256_store_ps(ch[c], _mm256_add_ps(_mm256_mul_ps(acc, k), lo));
    }
    float* o = out + size_t(u) * 3;
    for (int i = 0; i < 8; ++i) {
      o[3 * i] = ch[0][i];
      o[3 * i + 1] = ch[1][i];
      o[3 * i + 2] = ch[2][i];
    }
  }
  for (; u < n; ++u) pixel(r, u, out + size_t(u) * 3);
}

}  // namespace warp_detail
}  // namespace measure
}  // namespace mtc
