// nn/kernels_fast.cpp — the kernels of kernels_impl.h compiled for portable C++ (auto-vectorized; baseline x86-64 or any other CPU).
// Register tile: 4 output pixels x 1 block(s) of 16 output channels.
#define MTC_NN_ISA 0
#define MTC_NN_NS portable
#define MTC_NN_MR 4
#define MTC_NN_NV 1
#include "nn/kernels_impl.h"
