// nn/widen_neon.cpp — f16 -> f32 with NEON's vcvt_f32_f16 (AArch64 always; 32-bit ARM when the
// FPU has half precision, __ARM_FP bit 1, e.g. -mfpu=neon-fp16), 4 values an instruction; the
// tail through the scalar path. Without the fp16 unit it returns false (the caller then runs
// the scalar path). See widen.h.
#include <arm_neon.h>

#include "nn/widen.h"

namespace mtc {
namespace nn {
namespace detail {

bool widen_f16_neon(const uint16_t* src, float* dst, size_t n) {
#if defined(__aarch64__) || (defined(__ARM_FP) && (__ARM_FP & 2))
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
