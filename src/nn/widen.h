// nn/widen.h — IEEE binary16 -> binary32 for whole weight blocks: a net keeps its packed f16
// weights as f16 in memory and widens one op's block just before the op runs (nn/net.h).
// Every level gives the same bits as core/fp16.h's half_to_float for every input (zeros,
// subnormals, normals, inf, quiet NaNs), except that F16C and NEON return a signaling NaN
// quieted (its float's quiet bit set): tests/test_mem.cpp compares all 65536 values.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/cpu.h"

namespace mtc {
namespace nn {

// DST[i] = half_to_float(SRC[i]) for i < N, at simd_level() (x86: F16C with AVX2; AArch64: NEON
// vcvt; ARMv7: the scalar loop), or at LEVEL clamped to what this CPU has.
void widen_f16(const uint16_t* src, float* dst, size_t n);
void widen_f16(const uint16_t* src, float* dst, size_t n, SimdLevel level);

// *H = the half whose half_to_float is F; false when there is none (the repacking at load
// keeps f16 only where this inverse is exact).
bool float_to_half_exact(float f, uint16_t* h);

namespace detail {
void widen_f16_scalar(const uint16_t* src, float* dst, size_t n);
#if defined(MTC_X86)
void widen_f16_f16c(const uint16_t* src, float* dst, size_t n);  // widen_avx2.cpp (-mf16c)
#elif defined(MTC_ARM_NEON)
bool widen_f16_neon(const uint16_t* src, float* dst, size_t n);  // widen_neon.cpp; false: not AArch64
#endif
}  // namespace detail

}  // namespace nn
}  // namespace mtc
