// flow/farneback_kernels_avx2.cpp — farneback_kernels_impl.h built for avx2 (Makefile ISA_avx2).
// fp-contract=off: no fused multiply-adds, so every build rounds as the baseline does.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("tree-vectorize", "vect-cost-model=dynamic", "fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif
#define MTC_FLOW_KERNEL_NS avx2
#include "flow/farneback_kernels_impl.h"
