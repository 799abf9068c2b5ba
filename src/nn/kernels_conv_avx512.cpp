// nn/kernels_conv_avx512.cpp — the kernels of kernels_impl.h compiled for AVX-512F (built with the AVX-512 flags).
// Register tile: 8 output pixels x 2 block(s) of 16 output channels.
// GCC 12 warns falsely about _mm512_undefined_ps() inside its own _mm512_max_ps/_mm512_min_ps.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define MTC_NN_ISA 2
#define MTC_NN_NS avx512
#define MTC_NN_MR 8
#define MTC_NN_NV 2
#include "nn/kernels_impl.h"
