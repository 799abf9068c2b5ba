// nn/kernels_conv_neon.cpp — the kernels of kernels_impl.h compiled for ARM NEON (ARM builds only:
// mk/cross.mk). Register tile: AArch64 has 32 q registers, so 6 output pixels x 1 block of 16
// output channels (24 accumulators, 4 weight vectors, 1 broadcast); ARMv7 has 16, so 2 pixels
// (8 accumulators).
#define MTC_NN_ISA 3
#define MTC_NN_NS neon
#if defined(__aarch64__)
#define MTC_NN_MR 6
#else
#define MTC_NN_MR 2
#endif
#define MTC_NN_NV 1
#include "nn/kernels_impl.h"
