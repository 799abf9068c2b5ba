// nn/widen.cpp — see widen.h. The scalar path is branch-free (it vectorises): the half's
// exponent and mantissa moved into a float's place, scaled by 2^112 (exact, also for the
// subnormals, which become normal floats), inf and NaN given the float's all-ones exponent.
#include "nn/widen.h"

#include <cstring>

#include "nn/kernels.h"

namespace mtc {
namespace nn {

namespace detail {
void widen_f16_scalar(const uint16_t* src, float* dst, size_t n) {
  const float scale = 0x1p112f;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t h = src[i];
    const uint32_t mag = (h & 0x7FFFu) << 13;  // exponent and mantissa, in a float's position
    float f;
    std::memcpy(&f, &mag, 4);
    f *= scale;  // exponent bias 15 -> 127
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    if ((h & 0x7C00u) == 0x7C00u) bits = mag | 0x7F800000u;  // inf, NaN (payload kept)
    bits |= (h & 0x8000u) << 16;
    std::memcpy(dst + i, &bits, 4);
  }
}
}  // namespace detail

bool float_to_half_exact(float f, uint16_t* h) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  const uint32_t sign = (x >> 16) & 0x8000u, e = (x >> 23) & 0xFFu, m = x & 0x7FFFFFu;
  if (e == 0xFFu) {  // inf, NaN: the half's mantissa in the top 10 bits
    if (m & 0x1FFFu) return false;
    *h = uint16_t(sign | 0x7C00u | (m >> 13));
  } else if (e == 0 && m == 0) {
    *h = uint16_t(sign);
  } else if (e >= 113 && e <= 142) {  // a normal half
    if (m & 0x1FFFu) return false;
    *h = uint16_t(sign | ((e - 112) << 10) | (m >> 13));
  } else if (e >= 103 && e <= 112) {  // a subnormal half: (m | 2^23) 2^(e - 150) = k 2^-24
    const uint32_t full = m | 0x800000u, shift = 126 - e;
    if (full & ((1u << shift) - 1)) return false;
    *h = uint16_t(sign | (full >> shift));
  } else {
    return false;
  }
  return true;
}

void widen_f16(const uint16_t* src, float* dst, size_t n, SimdLevel level) {
  switch (clamp_simd_level(level)) {
#if defined(MTC_X86)
    case SimdLevel::Avx512:
    case SimdLevel::Avx2: return detail::widen_f16_f16c(src, dst, n);
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon:
      if (detail::widen_f16_neon(src, dst, n)) return;
      break;
#endif
    default: break;
  }
  detail::widen_f16_scalar(src, dst, n);
}

void widen_f16(const uint16_t* src, float* dst, size_t n) { widen_f16(src, dst, n, simd_level()); }

}  // namespace nn
}  // namespace mtc
