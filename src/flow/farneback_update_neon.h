// flow/farneback_update_neon.h — Farneback's update_matrices (Farnebäck 2003, Sec. 4) for 4
// pixels at a time with NEON (AArch64 and ARMv7), included by farneback_kernels_impl.h in the
// NEON build (farneback_kernels_neon.cpp). The AVX2 kernel's plan (farneback_update_avx2.h) on
// 4 lanes: each pixel's bilinear read of the next frame's 5 coefficients is two 4-float loads
// per tap weighted across the channel lanes, a 4x4 transpose turns pixels x channels into
// channels x pixels (channel 4 from the second loads), and pixels near the border get their
// certainty as a per-lane factor. Lane by lane the same operations in the same order as
// update_matrices_ref without fused multiply-adds (the including file forbids contraction): bit
// for bit the same floats wherever no value is subnormal (ARMv7 NEON flushes subnormals to zero;
// the flow test compares the builds). Reads up to 3 floats past a pixel's 5 (R is padded).
#pragma once
#include <arm_neon.h>

namespace mtc {
namespace flow {
namespace kernels {
namespace MTC_FLOW_KERNEL_NS {
namespace {

// floor of each lane. AArch64 rounds towards minus infinity in one instruction; ARMv7 has no
// rounding instruction: truncation (saturating outside the int range, where the caller's range
// test fails anyway) minus 1 where it rounded up. NaN lanes are left to the caller's NaN test.
inline float32x4_t floor4(float32x4_t v) {
#if defined(__aarch64__)
  return vrndmq_f32(v);
#else
  const float32x4_t t = vcvtq_f32_s32(vcvtq_s32_f32(v));
  return vsubq_f32(t, vreinterpretq_f32_u32(vandq_u32(vcgtq_f32(t, v), vreinterpretq_u32_f32(vdupq_n_f32(1.f)))));
#endif
}

// Rows a, b, c, d of a 4x4 block into its columns.
inline void transpose4(float32x4_t& a, float32x4_t& b, float32x4_t& c, float32x4_t& d) {
  const float32x4x2_t ab = vtrnq_f32(a, b), cd = vtrnq_f32(c, d);  // (a0 b0 a2 b2), (a1 b1 a3 b3); same for c, d
  a = vcombine_f32(vget_low_f32(ab.val[0]), vget_low_f32(cd.val[0]));
  b = vcombine_f32(vget_low_f32(ab.val[1]), vget_low_f32(cd.val[1]));
  c = vcombine_f32(vget_high_f32(ab.val[0]), vget_high_f32(cd.val[0]));
  d = vcombine_f32(vget_high_f32(ab.val[1]), vget_high_f32(cd.val[1]));
}
// Lane 0 of each of a, b, c, d.
inline float32x4_t first_lanes(float32x4_t a, float32x4_t b, float32x4_t c, float32x4_t d) {
  return vcombine_f32(vget_low_f32(vtrnq_f32(a, b).val[0]), vget_low_f32(vtrnq_f32(c, d).val[0]));
}
inline float32x4_t select4(uint32x4_t m, float32x4_t a, float32x4_t b) { return vbslq_f32(m, a, b); }
inline float32x4_t and4(float32x4_t a, uint32x4_t m) { return vreinterpretq_f32_u32(vandq_u32(vreinterpretq_u32_f32(a), m)); }

// Pixels x .. x + 3 of row y (0 <= x, x + 4 <= w) into M_ROW (row y of M: 5 planes of w floats).
// SCALE: null for pixels at least kBorder from every edge, else the 4 pixels' certainties
// (border_scale; 1 inside, and a product by 1 is exact).
inline void update_matrices_4(const float* R0, const float* R1, const float* flow, int w, int h, int y, int x,
                              float* m_row, const float* scale) {
  const float32x4x2_t f = vld2q_f32(flow + (size_t(y) * w + x) * 2);  // (dx, dy) pairs apart
  const float32x4_t dx = f.val[0], dy = f.val[1];
  static const float kLane[4] = {0.f, 1.f, 2.f, 3.f};
  const float32x4_t xf = vaddq_f32(vdupq_n_f32(float(x)), vld1q_f32(kLane));  // exact
  const float32x4_t fx = vaddq_f32(xf, dx), fy = vaddq_f32(vdupq_n_f32(float(y)), dy);
  const float32x4_t flx = floor4(fx), fly = floor4(fy);
  // floor(fx) in [0, w - 1) and floor(fy) in [0, h - 1), and neither NaN (as the int test is).
  const float32x4_t zero = vdupq_n_f32(0.f);
  const uint32x4_t in = vandq_u32(
      vandq_u32(vandq_u32(vcgeq_f32(flx, zero), vcgeq_f32(fly, zero)), vandq_u32(vceqq_f32(fx, fx), vceqq_f32(fy, fy))),
      vandq_u32(vcltq_f32(flx, vdupq_n_f32(float(w - 1))), vcltq_f32(fly, vdupq_n_f32(float(h - 1)))));
  const int32x4_t inm = vreinterpretq_s32_u32(in);
  const int32x4_t x1 = vandq_s32(vcvtq_s32_f32(flx), inm);  // lanes outside read pixel 0
  const int32x4_t y1 = vandq_s32(vcvtq_s32_f32(fly), inm);
  int off[4];
  vst1q_s32(off, vmulq_n_s32(vaddq_s32(vmulq_n_s32(y1, w), x1), 5));
  const float32x4_t tx = vsubq_f32(fx, flx), ty = vsubq_f32(fy, fly);
  const float32x4_t one = vdupq_n_f32(1.f);
  const float32x4_t ux = vsubq_f32(one, tx), uy = vsubq_f32(one, ty);
  float wt[4][4];
  vst1q_f32(wt[0], vmulq_f32(ux, uy));  // w00
  vst1q_f32(wt[1], vmulq_f32(tx, uy));  // w01
  vst1q_f32(wt[2], vmulq_f32(ux, ty));  // w10
  vst1q_f32(wt[3], vmulq_f32(tx, ty));  // w11
  const size_t row = size_t(w) * 5;
  float32x4_t lo[4], hi[4], alo[4], ahi[4];
  const float* r0 = R0 + (size_t(y) * w + x) * 5;
  for (int i = 0; i < 4; ++i) {  // lanes: r[c] = w00 p[c] + w01 p[5 + c] + w10 q[c] + w11 q[5 + c], c = 0..3 and 4..7
    const float* p = R1 + off[i];
    const float32x4_t w00 = vdupq_n_f32(wt[0][i]), w01 = vdupq_n_f32(wt[1][i]);
    const float32x4_t w10 = vdupq_n_f32(wt[2][i]), w11 = vdupq_n_f32(wt[3][i]);
    lo[i] = vaddq_f32(vaddq_f32(vaddq_f32(vmulq_f32(w00, vld1q_f32(p)), vmulq_f32(w01, vld1q_f32(p + 5))),
                                vmulq_f32(w10, vld1q_f32(p + row))),
                      vmulq_f32(w11, vld1q_f32(p + row + 5)));
    hi[i] = vaddq_f32(vaddq_f32(vaddq_f32(vmulq_f32(w00, vld1q_f32(p + 4)), vmulq_f32(w01, vld1q_f32(p + 9))),
                                vmulq_f32(w10, vld1q_f32(p + row + 4))),
                      vmulq_f32(w11, vld1q_f32(p + row + 9)));
    alo[i] = vld1q_f32(r0 + 5 * i);      // this frame's coefficients 0..3
    ahi[i] = vld1q_dup_f32(r0 + 5 * i + 4);  // and 4
  }
  transpose4(lo[0], lo[1], lo[2], lo[3]);  // lo[c]: channel c of the 4 pixels
  transpose4(alo[0], alo[1], alo[2], alo[3]);
  const float32x4_t r4 = first_lanes(hi[0], hi[1], hi[2], hi[3]);
  const float32x4_t a4 = first_lanes(ahi[0], ahi[1], ahi[2], ahi[3]);
  const float32x4_t half = vdupq_n_f32(0.5f), quarter = vdupq_n_f32(0.25f);
  // Inside: A = (A1 + A2) / 2 and b2 sampled; outside: A1 alone, no b2.
  const float32x4_t bx1 = and4(lo[0], in), by1 = and4(lo[1], in);
  float32x4_t a11 = select4(in, vmulq_f32(half, vaddq_f32(alo[2], lo[2])), alo[2]);
  float32x4_t a22 = select4(in, vmulq_f32(half, vaddq_f32(alo[3], lo[3])), alo[3]);
  float32x4_t a12 = select4(in, vmulq_f32(quarter, vaddq_f32(a4, r4)), vmulq_f32(half, a4));
  // delta_b = -(b2 - b1) / 2 + A d
  float32x4_t h1 = vaddq_f32(vaddq_f32(vmulq_f32(half, vsubq_f32(alo[0], bx1)), vmulq_f32(a11, dx)), vmulq_f32(a12, dy));
  float32x4_t h2 = vaddq_f32(vaddq_f32(vmulq_f32(half, vsubq_f32(alo[1], by1)), vmulq_f32(a12, dx)), vmulq_f32(a22, dy));
  if (scale) {  // certainty at the border (update_matrices_ref: after delta_b, before the products)
    const float32x4_t sc = vld1q_f32(scale);
    a11 = vmulq_f32(a11, sc);
    a22 = vmulq_f32(a22, sc);
    a12 = vmulq_f32(a12, sc);
    h1 = vmulq_f32(h1, sc);
    h2 = vmulq_f32(h2, sc);
  }
  float* out = m_row + x;  // plane c at out + c w
  vst1q_f32(out, vaddq_f32(vmulq_f32(a11, a11), vmulq_f32(a12, a12)));                      // G11
  vst1q_f32(out + w, vmulq_f32(a12, vaddq_f32(a11, a22)));                                  // G12
  vst1q_f32(out + 2 * size_t(w), vaddq_f32(vmulq_f32(a22, a22), vmulq_f32(a12, a12)));      // G22
  vst1q_f32(out + 3 * size_t(w), vaddq_f32(vmulq_f32(a11, h1), vmulq_f32(a12, h2)));        // h1
  vst1q_f32(out + 4 * size_t(w), vaddq_f32(vmulq_f32(a12, h1), vmulq_f32(a22, h2)));        // h2
}

}  // namespace
}  // namespace MTC_FLOW_KERNEL_NS
}  // namespace kernels
}  // namespace flow
}  // namespace mtc
