// measure/geometry_neon.cpp — NEON row of the bilinear crop warp (ARM builds only); see
// warp_impl.h. Groups of 4 crop pixels whose 4 taps all lie inside the image are done 4 lanes at
// a time: the same float operations in the same order as pixel() (multiplies and adds, never
// fused: fp-contract=off), so the bytes equal the scalar reference's. The taps' bytes are read
// lane by lane (NEON has no gather); other pixels go to pixel().
#pragma GCC optimize("fp-contract=off")
#include <arm_neon.h>

#include "measure/warp_impl.h"

namespace mtc {
namespace measure {
namespace warp_detail {

void row_neon(const Row& r, int n, float* out) {
  const float32x4_t lane = {0.f, 1.f, 2.f, 3.f};
  const float32x4_t one = vdupq_n_f32(1.f), zero = vdupq_n_f32(0.f);
  const float32x4_t xmax = vdupq_n_f32(float(r.W - 1)), ymax = vdupq_n_f32(float(r.H - 1));
  // inside: 0 <= x < W - 1 and 0 <= y < H - 1, i.e. floor(x) + 1 < W and floor(y) + 1 < H (NaN fails)
  const float32x4_t xlim = vdupq_n_f32(float(r.W - 1)), ylim = vdupq_n_f32(float(r.H - 1));
  const float32x4_t k = vdupq_n_f32(r.k), lo = vdupq_n_f32(r.lo);
  int u = 0;
  for (; u + 4 <= n; u += 4) {
    const float32x4_t fu = vaddq_f32(vdupq_n_f32(float(u)), lane);
    float32x4_t x = vaddq_f32(vdupq_n_f32(r.px0), vmulq_f32(vdupq_n_f32(r.dx), fu));
    float32x4_t y = vaddq_f32(vdupq_n_f32(r.py0), vmulq_f32(vdupq_n_f32(r.dy), fu));
    if (r.replicate) {
      x = vminq_f32(vmaxq_f32(x, zero), xmax);
      y = vminq_f32(vmaxq_f32(y, zero), ymax);
    }
    const uint32x4_t ok = vandq_u32(vandq_u32(vcgeq_f32(x, zero), vcltq_f32(x, xlim)),
                                    vandq_u32(vcgeq_f32(y, zero), vcltq_f32(y, ylim)));
    uint32_t okl[4];
    vst1q_u32(okl, ok);
    if (!(okl[0] & okl[1] & okl[2] & okl[3])) {
      for (int i = 0; i < 4; ++i) pixel(r, u + i, out + size_t(u + i) * 3);
      continue;
    }
    // x, y >= 0: truncation is floor
    const int32x4_t x0 = vcvtq_s32_f32(x), y0 = vcvtq_s32_f32(y);
    const float32x4_t fx0 = vcvtq_f32_s32(x0), fy0 = vcvtq_f32_s32(y0);
    const float32x4_t wx = vsubq_f32(x, fx0), wy = vsubq_f32(y, fy0);
    const float32x4_t ax = vsubq_f32(one, wx), ay = vsubq_f32(one, wy);
    const float32x4_t w00 = vmulq_f32(ax, ay), w10 = vmulq_f32(wx, ay), w01 = vmulq_f32(ax, wy),
                      w11 = vmulq_f32(wx, wy);
    int32_t xi[4], yi[4];
    vst1q_s32(xi, x0);
    vst1q_s32(yi, y0);
    float t[4][3][4];  // [tap 00 10 01 11][channel][lane]
    for (int i = 0; i < 4; ++i) {
      const uint8_t* p00 = r.base + size_t(yi[i]) * r.stride + size_t(xi[i]) * 3;
      const uint8_t* p01 = p00 + r.stride;
      for (int c = 0; c < 3; ++c) {
        t[0][c][i] = float(p00[c]);
        t[1][c][i] = float(p00[3 + c]);
        t[2][c][i] = float(p01[c]);
        t[3][c][i] = float(p01[3 + c]);
      }
    }
    float ch[3][4];
    for (int c = 0; c < 3; ++c) {
      float32x4_t acc = vmulq_f32(w00, vld1q_f32(t[0][c]));
      acc = vaddq_f32(acc, vmulq_f32(w10, vld1q_f32(t[1][c])));
      acc = vaddq_f32(acc, vmulq_f32(w01, vld1q_f32(t[2][c])));
      acc = vaddq_f32(acc, vmulq_f32(w11, vld1q_f32(t[3][c])));
      vst1q_f32(ch[c], vaddq_f32(vmulq_f32(acc, k), lo));
    }
    float* o = out + size_t(u) * 3;
    for (int i = 0; i < 4; ++i) {
      o[3 * i] = ch[0][i];
      o[3 * i + 1] = ch[1][i];
      o[3 * i + 2] = ch[2][i];
    }
  }
  for (; u < n; ++u) pixel(r, u, out + size_t(u) * 3);
}

}  // namespace warp_detail
}  // namespace measure
}  // namespace mtc
