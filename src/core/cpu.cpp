#include "core/cpu.h"

#include <cstdlib>
#include <cstring>

namespace mtc {

namespace {
SimdLevel detect() {
  SimdLevel best = SimdLevel::Scalar;
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) best = SimdLevel::Avx2;
  if (best == SimdLevel::Avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq"))
    best = SimdLevel::Avx512;
#endif
  if (const char* cap = std::getenv("MTC_SIMD")) {
    SimdLevel c = best;
    if (!std::strcmp(cap, "scalar")) c = SimdLevel::Scalar;
    else if (!std::strcmp(cap, "avx2")) c = SimdLevel::Avx2;
    else if (!std::strcmp(cap, "avx512")) c = SimdLevel::Avx512;
    if (int(c) < int(best)) best = c;
  }
  return best;
}
}  // namespace

SimdLevel simd_level() {
  static const SimdLevel level = detect();
  return level;
}

const char* simd_level_name(SimdLevel level) {
  switch (level) {
    case SimdLevel::Scalar: return "scalar";
    case SimdLevel::Avx2: return "avx2";
    case SimdLevel::Avx512: return "avx512";
  }
  return "?";
}

}  // namespace mtc
