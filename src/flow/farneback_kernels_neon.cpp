// flow/farneback_kernels_neon.cpp — farneback_kernels_impl.h built with its NEON paths (ARM
// builds only: mk/cross.mk): update_matrices 4 pixels at a time (farneback_update_neon.h) and the
// RGB to grey conversion 8 pixels at a time, the rest as the portable build. fp-contract=off: no
// fused multiply-adds, so it rounds as the baseline does.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("tree-vectorize", "vect-cost-model=dynamic", "fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif
#define MTC_FLOW_KERNEL_NS neon
#define MTC_FLOW_NEON 1
#include "flow/farneback_kernels_impl.h"
