// io/yuv_rgb.h — one row of BT.601 YCbCr -> RGB8, the Y4M reader's conversion (io/y4m.cpp has the
// formulas): Y (0..255) and chroma already upsampled to the row's W samples, carrying 4
// fractional bits (16 x the sample, 0..4080). Integer arithmetic with 16 fractional bits,
// rounded, clamped to 0..255. Every level gives the scalar loop's bytes for every input
// (tests/test_io.cpp compares them on random rows); AVX2 on x86-64, NEON on ARM, scalar elsewhere.
#pragma once
#include <cstdint>

#include "core/cpu.h"

namespace mtc {
namespace io {

// RGB[3x .. 3x+2] for x < W from Y[x], U16[x], V16[x]; FULL_RANGE: JPEG (full swing), else
// studio swing (Y 16..235). At simd_level(), or at LEVEL capped to what this CPU has.
void ycc_row_to_rgb(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb);
void ycc_row_to_rgb(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb,
                    SimdLevel level);

// One luma row's chroma from two chroma rows A, B of N samples: C[k] = WA A[k] + (4 - WA) B[k]
// (the vertical blend, * 4), then, when R is non-null, the horizontal upsampling to W = 2N or
// 2N - 1 samples (* 16), neighbours clamped at the ends: centred (420jpeg) R[2k] = 3 C[k] + C[k-1],
// R[2k+1] = 3 C[k] + C[k+1]; COSITED (420mpeg2, 422) R[2k] = 4 C[k], R[2k+1] = 2 C[k] + 2 C[k+1].
// The same levels and bytes as ycc_row_to_rgb.
void chroma_row(const uint8_t* a, const uint8_t* b, int wa, int n, int w, bool cosited, int16_t* c, int16_t* r);
void chroma_row(const uint8_t* a, const uint8_t* b, int wa, int n, int w, bool cosited, int16_t* c, int16_t* r,
                SimdLevel level);

namespace detail {
// chroma_row's samples [K0, N) of C and outputs of R from sample K0 on (the reference, and the
// SIMD paths' tail; K0 = 0 or where the SIMD part stopped).
void chroma_row_scalar(const uint8_t* a, const uint8_t* b, int wa, int k0, int n, int w, bool cosited, int16_t* c,
                       int16_t* r);
// Pixels [X0, W) one at a time (the reference, and the SIMD paths' tail).
void ycc_row_scalar(const uint8_t* y, const int16_t* u16, const int16_t* v16, int x0, int w, bool full_range,
                    uint8_t* rgb);
#if defined(MTC_X86)
// Pixels [0, W - W % 16) (yuv_rgb_avx2.cpp, -mavx2); returns where the tail starts.
int ycc_row_avx2(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb);
// The blend of samples [0, K) and R's outputs up to 2 (K - 1) (those whose samples are all
// blended); returns K (a multiple of 16, 0 for short rows).
int chroma_row_avx2(const uint8_t* a, const uint8_t* b, int wa, int n, bool cosited, int16_t* c, int16_t* r);
#elif defined(MTC_ARM_NEON)
int ycc_row_neon(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb);
int chroma_row_neon(const uint8_t* a, const uint8_t* b, int wa, int n, bool cosited, int16_t* c, int16_t* r);
#endif
}  // namespace detail

}  // namespace io
}  // namespace mtc
