// tools/bench/peak_avx512.cpp — measured single-core FP32 FMA peak for the bench table: a tight
// loop of 16 independent AVX-512 FMA chains (enough to cover the FMA latency on current cores),
// no memory traffic. FLOPs = 2 per lane per FMA. Built with the AVX-512 flags (file name).
#include <immintrin.h>

namespace mtc_bench {

// Runs ITERS rounds of 16 FMAs on 16 lanes; returns a value depending on all chains so the
// loop cannot be removed. FLOPs performed: iters * 16 * 16 * 2.
float fma_loop_avx512(long iters) {
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(float(i) * 1e-3f);
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  for (long it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_fmadd_ps(acc[i], a, b);
  }
  __m512 s = acc[0];
  for (int i = 1; i < 16; ++i) s = _mm512_add_ps(s, acc[i]);
  alignas(64) float t[16];
  _mm512_store_ps(t, s);
  float r = 0;
  for (int i = 0; i < 16; ++i) r += t[i];
  return r;
}

}  // namespace mtc_bench
