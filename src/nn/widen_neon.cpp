// nn/widen_neon.cpp — f16 -> f32 with NEON's vcvt_f32_f16 on AArch64, 4 values an instruction;
// the tail through the scalar path. 32-bit ARM returns false (the caller then runs the scalar
// path): ARMv7 NEON flushes subnormals to zero, so its vcvt turns subnormal halves into zeros
// (1023 of the 65536 values differed under qemu-arm with -mfpu=neon-fp16 -mfp16-format=ieee),
// which would change the nets' bytes. See widen.h.
#include <arm_neon.h>

#include "nn/widen.h"

namespace mtc {
namespace nn {
namespace detail {

bool widen_f16_neon(const uint16_t* src, float* dst, size_t n) {
#if defined(__aarch64__)
  size_t i = 0;
  for (; i + 4 <= n; i += 4) vst1q_f32(dst + i, vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(src + i))));
  widen_f16_scalar(src + i, dst + i, n - i);
  return true;
#else
  (void)src, (void)dst, (void)n;
  return false;
#endif
}

}  // namespace detail
}  // namespace nn
}  // namespace mtc
