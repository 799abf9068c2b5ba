// nn/widen_avx2.cpp — f16 -> f32 with F16C (built with -mavx2 -mfma -mf16c; CPUs with AVX2 have
// F16C), 8 values an instruction; the tail through the scalar path. See widen.h.
#include <immintrin.h>

#include "nn/widen.h"

namespace mtc {
namespace nn {
namespace detail {

void widen_f16_f16c(const uint16_t* src, float* dst, size_t n) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8)
    _mm256_storeu_ps(dst + i, _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i))));
  widen_f16_scalar(src + i, dst + i, n - i);
}

}  // namespace detail
}  // namespace nn
}  // namespace mtc
