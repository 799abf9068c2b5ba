// core/cpu.h — which SIMD instruction sets this processor has, asked once at run time, so
// optimized kernels (files *_avx2.cpp, *_avx512.cpp) are chosen without -march=native and one
// binary runs on any x86-64. MTC_SIMD=scalar|avx2|avx512 in the environment caps the choice
// (tests use it to compare paths).
#pragma once

namespace mtc {

enum class SimdLevel { Scalar = 0, Avx2 = 1, Avx512 = 2 };

// The best level both the CPU and the MTC_SIMD cap allow. Cached after the first call.
SimdLevel simd_level();
const char* simd_level_name(SimdLevel level);

}  // namespace mtc
