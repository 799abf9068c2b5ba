// nn/kernels_conv_avx2.cpp — the kernels of kernels_impl.h compiled for AVX2 + FMA (built with -mavx2 -mfma).
// Register tile: 6 output pixels x 1 block(s) of 16 output channels.
#define MTC_NN_ISA 1
#define MTC_NN_NS avx2
#define MTC_NN_MR 6
#define MTC_NN_NV 1
#include "nn/kernels_impl.h"
