#include "core/cpu.h"

#include <cstdlib>
#include <cstring>

namespace mtc {

namespace {
bool is_x86_level(SimdLevel l) { return l == SimdLevel::Avx2 || l == SimdLevel::Avx512; }

SimdLevel detect() {
  SimdLevel best = SimdLevel::Scalar;
#if defined(MTC_X86)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) best = SimdLevel::Avx2;
  if (best == SimdLevel::Avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq"))
    best = SimdLevel::Avx512;
#elif defined(MTC_ARM_NEON)
  best = SimdLevel::Neon;
#endif
  if (const char* cap = std::getenv("MTC_SIMD")) {
    SimdLevel c = best;
    if (!std::strcmp(cap, "scalar")) c = SimdLevel::Scalar;
    else if (!std::strcmp(cap, "avx2")) c = SimdLevel::Avx2;
    else if (!std::strcmp(cap, "avx512")) c = SimdLevel::Avx512;
    else if (!std::strcmp(cap, "neon")) c = SimdLevel::Neon;
    best = cap_simd_level(c, best);
  }
  return best;
}
}  // namespace

SimdLevel cap_simd_level(SimdLevel requested, SimdLevel best) {
  if (requested == SimdLevel::Scalar || best == SimdLevel::Scalar) return SimdLevel::Scalar;
  if (requested == SimdLevel::Neon || best == SimdLevel::Neon)
    return requested == best ? best : SimdLevel::Scalar;
  // both x86 levels: the lower of the two
  return (is_x86_level(requested) && int(requested) < int(best)) ? requested : best;
}

SimdLevel simd_level() {
  static const SimdLevel level = detect();
  return level;
}

const char* simd_level_name(SimdLevel level) {
  switch (level) {
    case SimdLevel::Scalar: return "scalar";
    case SimdLevel::Avx2: return "avx2";
    case SimdLevel::Avx512: return "avx512";
    case SimdLevel::Neon: return "neon";
  }
  return "?";
}

}  // namespace mtc
