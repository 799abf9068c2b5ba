// flow/farneback_kernels.cpp — farneback_kernels_impl.h built for the baseline of the target
// (x86-64: SSE2; AArch64: Advanced SIMD; ARMv7: the -mfpu of the build).
// fp-contract=off: no fused multiply-adds, so every build rounds as the baseline does.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("tree-vectorize", "vect-cost-model=dynamic", "fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif
#define MTC_FLOW_KERNEL_NS scalar
#include "flow/farneback_kernels_impl.h"

namespace mtc {
namespace flow {
namespace kernels {

const Kernels& kernels_for(SimdLevel level) {
  static const Kernels k_scalar{scalar::poly_expand_row, scalar::blur_h_row, scalar::blur_v_row,
                                scalar::update_matrices_span, scalar::update_flow_gauss_span, scalar::upsample_span, scalar::grey_row};
#if defined(MTC_X86)
  static const Kernels k_avx2{avx2::poly_expand_row, avx2::blur_h_row, avx2::blur_v_row, avx2::update_matrices_span,
                              avx2::update_flow_gauss_span, avx2::upsample_span, avx2::grey_row};
  static const Kernels k_avx512{avx512::poly_expand_row, avx512::blur_h_row, avx512::blur_v_row,
                                avx512::update_matrices_span, avx512::update_flow_gauss_span, avx512::upsample_span, avx512::grey_row};
  switch (level) {
    case SimdLevel::Avx512: return k_avx512;
    case SimdLevel::Avx2: return k_avx2;
    default: return k_scalar;
  }
#elif defined(MTC_ARM_NEON)
  // The portable build vectorises element-wise where the compiler can (AArch64); the NEON build
  // adds the intrinsics paths.
  static const Kernels k_neon{neon::poly_expand_row, neon::blur_h_row, neon::blur_v_row, neon::update_matrices_span,
                              neon::update_flow_gauss_span, neon::upsample_span, neon::grey_row};
  return level == SimdLevel::Neon ? k_neon : k_scalar;
#else
  (void)level;
  return k_scalar;
#endif
}

}  // namespace kernels
}  // namespace flow
}  // namespace mtc
