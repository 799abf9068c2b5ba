// io/yuv_rgb_rows.h — the row loops io/yuv_rgb.h's SIMD levels share: yuv_rgb_avx2.cpp and
// yuv_rgb_neon.cpp each pass only their vector steps (lambdas) and get the loop bounds and the
// scalar remainder from here. Included by those files only: the templates sit in an unnamed
// namespace, so each file's instantiations are its own, compiled with its ISA flags (no copy
// built with -mavx2 can stand in for a baseline one at link time).
#pragma once
#include <cstdint>

namespace mtc {
namespace io {
namespace detail {
namespace {

// ycc_row's pixels [0, W - W % 16): STEP16(x) converts pixels [x, x + 16). Returns where the
// scalar tail (ycc_row_scalar) starts.
template <class Step16>
inline int ycc_row_simd(int w, Step16 step16) {
  int x = 0;
  for (; x + 16 <= w; x += 16) step16(x);
  return x;
}

// chroma_row's SIMD part for N chroma samples: BLEND16(k) writes C[k, k + 16) for k < K =
// N - N % 16; then, when R is non-null and K > 0, R's outputs 2k, 2k + 1 for k in [1, K - 1)
// (those whose neighbours C[k - 1], C[k + 1] are both blended, none clamped): UPSAMPLE8(k) writes
// R[2k, 2k + 16) from C[k - 1, k + 9) while eight fit, the rest one by one here with the scalar
// formulas (COSITED as in io/yuv_rgb.h). Returns K, where chroma_row_scalar takes over.
template <class Blend16, class Upsample8>
inline int chroma_row_simd(int n, bool cosited, const int16_t* c, int16_t* r, Blend16 blend16, Upsample8 upsample8) {
  const int K = n & ~15;
  for (int k = 0; k < K; k += 16) blend16(k);
  if (!r || K == 0) return K;
  int k = 1;
  for (; k + 8 <= K - 1; k += 8) upsample8(k);
  for (; k < K - 1; ++k) {
    r[2 * k] = int16_t(cosited ? 4 * c[k] : 3 * c[k] + c[k - 1]);
    r[2 * k + 1] = int16_t(cosited ? 2 * c[k] + 2 * c[k + 1] : 3 * c[k] + c[k + 1]);
  }
  return K;
}

}  // namespace
}  // namespace detail
}  // namespace io
}  // namespace mtc
