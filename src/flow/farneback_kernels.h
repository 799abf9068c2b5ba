// flow/farneback_kernels.h — the per-row loops of flow::Farneback (Farnebäck, SCIA 2003), one
// portable C++ source (farneback_kernels_impl.h) compiled once per instruction set: the x86-64
// baseline (farneback_kernels.cpp), AVX2 (_avx2.cpp) and AVX-512 (_avx512.cpp) on x86-64; the
// ARM baseline (farneback_kernels.cpp) and NEON (_neon.cpp) on ARM; chosen at run time
// (core/cpu.h). Every build adds and multiplies the same floats in the same order (element-wise
// vectorisation only, no FMA contraction: fp-contract=off), so all give the same bytes (ARMv7
// NEON flushes subnormals to zero, which the flow never meets in practice; the flow test
// compares the builds). The AVX builds also run update_matrices 8 pixels at a time, border
// pixels included (their certainty as a per-lane factor; farneback_update_avx2.h), the flow's
// upsampling 4 pixels and the RGB to grey conversion 8 pixels at a time, and poly_expand's
// coefficients go to pixels by an 8x8 transpose; the NEON build runs update_matrices 4 pixels
// at a time (farneback_update_neon.h) and the grey conversion 8; all with the same floats as the
// scalar loops. The tap sums (pyramid blur, polynomial
// expansion) keep 8 or 32 columns' sums in registers over the taps (a GCC/Clang vector type, 8
// floats), the Gaussian window average 8 or 16 pixels of all 5 planes of M (M's rows are 5 planes
// of w floats), adding the taps in the order a loop over the taps outermost did; d = G^-1 h is
// solved 8 pixels at a time in double (IEEE operations, the same in every lane). Internal to
// src/flow.
#pragma once
#include "core/cpu.h"

namespace mtc {
namespace flow {
namespace kernels {

// Polynomial expansion taps (Farneback::init): g, x g, x^2 g indexed -n..n (pointers to the
// centre tap) and the inverse-moment entries.
struct PolyTaps {
  int n = 0;
  const float *g = nullptr, *xg = nullptr, *xxg = nullptr;
  float ig_lin = 0, ig_c = 0, ig_sq = 0, ig_xy = 0;
};

#define MTC_FLOW_KERNEL_DECLS                                                                                         \
  /* Row Y of the polynomial expansion of SRC (w x h) into R_ROW (5 per pixel); SCRATCH holds */                    \
  /* 3 (w + 2 n) + 6 w floats. */                                                                                   \
  void poly_expand_row(const float* src, int w, int h, int y, const PolyTaps& t, float* scratch, float* r_row);      \
  /* Horizontal pass of the pyramid blur (KSIZE taps, reflect-101 border), one row; PAD: w + ksize floats. */     \
  void blur_h_row(const float* s, int w, const float* k, int ksize, float* pad, float* d);                         \
  /* Vertical pass, row Y of TMP (w x h) into D. */                                                                 \
  void blur_v_row(const float* tmp, int w, int h, int y, const float* k, int ksize, float* d);                     \
  /* G = A^T A, h = A^T delta_b for pixels XA..XB-1 of row Y into M_ROW (row Y of M: 5 planes of w). */      \
  void update_matrices_span(const float* R0, const float* R1, const float* flow, int w, int h, int y, int xa, int xb, \
                            float* m_row);                                                                          \
  /* Gaussian-window average of M (radius m, taps WK[0..m]) and d = G^-1 h for pixels XA..XB-1 of one row into */    \
  /* FL_ROW; M_ROWS[0..2m] are M's rows y - m .. y + m (replicated at the level's top and bottom, 5 planes of w */  \
  /* each); VS: 5 planes of w + 2 (m + 1) floats (padded m + 1 each side), HS: 5 planes of w. */                  \
  void update_flow_gauss_span(const float* const* m_rows, int w, int m, const float* wk, int xa, int xb, float* vs,  \
                              float* hs, float* fl_row);                                                      \
  /* Bilinear upsampling of a 2-channel flow, pixels XA..XB-1 of one row: from the coarser rows A and B (pw x 2 */ \
  /* each) with row weight AY, columns COL0[x], COL1[x] with weight COLW[x], times UP, into DST (the row). */        \
  void upsample_span(const float* a, const float* b, float ay, float up, const int* col0, const int* col1,            \
                     const float* colw, int xa, int xb, float* dst);                                               \
  /* One row of W pixels of 1 (grey) or 3 (RGB, 0.299 R + 0.587 G + 0.114 B) channels as floats. */                 \
  void grey_row(const unsigned char* s, int channels, int w, float* d);

namespace scalar {
MTC_FLOW_KERNEL_DECLS
}
namespace avx2 {
MTC_FLOW_KERNEL_DECLS
}
namespace avx512 {
MTC_FLOW_KERNEL_DECLS
}
namespace neon {
MTC_FLOW_KERNEL_DECLS
}
#undef MTC_FLOW_KERNEL_DECLS

struct Kernels {
  decltype(&scalar::poly_expand_row) poly_expand_row;
  decltype(&scalar::blur_h_row) blur_h_row;
  decltype(&scalar::blur_v_row) blur_v_row;
  decltype(&scalar::update_matrices_span) update_matrices_span;
  decltype(&scalar::update_flow_gauss_span) update_flow_gauss_span;
  decltype(&scalar::upsample_span) upsample_span;
  decltype(&scalar::grey_row) grey_row;
};
const Kernels& kernels_for(SimdLevel level);

}  // namespace kernels
}  // namespace flow
}  // namespace mtc
