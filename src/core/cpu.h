// core/cpu.h — which SIMD instruction sets this processor has, asked once at run time, so
// optimized kernels (files *_avx2.cpp, *_avx512.cpp on x86-64; *_neon.cpp on ARM) are chosen
// without -march=native and one binary runs on any x86-64. MTC_SIMD=scalar|avx2|avx512|neon in
// the environment caps the choice (tests use it to compare paths).
//
// The levels form one chain per architecture: x86-64 Scalar < Avx2 < Avx512, ARM Scalar < Neon.
// An ARM build (MTC_ARM_NEON) compiles no x86 file and an x86 build no NEON file; a level of the
// other architecture is never reported, and asking for it (cap_simd_level) gives Scalar.
// NEON is part of every AArch64 CPU; for 32-bit ARM it is a compile-time choice (-mfpu=neon).
#pragma once

#if defined(__x86_64__) || defined(__i386__)
#define MTC_X86 1
#endif
#if defined(__aarch64__) || (defined(__arm__) && defined(__ARM_NEON))
#define MTC_ARM_NEON 1
#endif

namespace mtc {

enum class SimdLevel { Scalar = 0, Avx2 = 1, Avx512 = 2, Neon = 3 };

// The best level both the CPU and the MTC_SIMD cap allow. Cached after the first call.
SimdLevel simd_level();
const char* simd_level_name(SimdLevel level);

// The level to run when REQUESTED is asked for on a CPU whose best is BEST: REQUESTED itself when
// BEST reaches it in the same chain, else the best below it (x86: Avx512 -> Avx2 -> Scalar), and
// Scalar for a level of the other architecture.
SimdLevel cap_simd_level(SimdLevel requested, SimdLevel best);

}  // namespace mtc
