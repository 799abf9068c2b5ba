// io/yuv_rgb_neon.cpp — io/yuv_rgb.h's row conversion on NEON, 16 pixels a step: the scalar
// loop's integer expressions in 32-bit lanes (exact), the clamp by saturating narrows (int32 ->
// int16 keeps the shifted values, -222..481; int16 -> uint8 clamps to 0..255), and vst3q's
// interleaving store for RGB8; chroma_row's blend and upsampling in 16-bit lanes (at most
// 4 x 1020, exact; vst2q interleaves the even and odd outputs). The row loops and the scalar
// remainder are io/yuv_rgb_rows.h's.
#include <arm_neon.h>

#include "io/yuv_rgb.h"
#include "io/yuv_rgb_rows.h"

namespace mtc {
namespace io {
namespace detail {
namespace {

inline int16x4_t round_narrow(int32x4_t v) { return vqmovn_s32(vshrq_n_s32(vaddq_s32(v, vdupq_n_s32(1 << 15)), 16)); }

}  // namespace

int ycc_row_neon(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb) {
  const int32_t kr = full_range ? 5743 : 6537, kgu = full_range ? 1410 : 1605;
  const int32_t kgv = full_range ? 2925 : 3330, kb = full_range ? 7258 : 8263;
  return ycc_row_simd(w, [&](int x) {
    const uint8x16_t y8 = vld1q_u8(y + x);
    const uint16x8_t yh[2] = {vmovl_u8(vget_low_u8(y8)), vmovl_u8(vget_high_u8(y8))};
    int16x8_t r16[2], g16[2], b16[2];
    for (int h = 0; h < 2; ++h) {
      const int16x8_t u8v = vsubq_s16(vld1q_s16(u16 + x + 8 * h), vdupq_n_s16(128 * 16));
      const int16x8_t v8v = vsubq_s16(vld1q_s16(v16 + x + 8 * h), vdupq_n_s16(128 * 16));
      int16x4_t rq[2], gq[2], bq[2];
      for (int q = 0; q < 2; ++q) {
        const int32x4_t yi = vreinterpretq_s32_u32(vmovl_u16(q ? vget_high_u16(yh[h]) : vget_low_u16(yh[h])));
        const int32x4_t U = vmovl_s16(q ? vget_high_s16(u8v) : vget_low_s16(u8v));
        const int32x4_t V = vmovl_s16(q ? vget_high_s16(v8v) : vget_low_s16(v8v));
        const int32x4_t Y = full_range ? vshlq_n_s32(yi, 16) : vmulq_n_s32(vsubq_s32(yi, vdupq_n_s32(16)), 76309);
        rq[q] = round_narrow(vmlaq_n_s32(Y, V, kr));
        gq[q] = round_narrow(vmlsq_n_s32(vmlsq_n_s32(Y, U, kgu), V, kgv));
        bq[q] = round_narrow(vmlaq_n_s32(Y, U, kb));
      }
      r16[h] = vcombine_s16(rq[0], rq[1]);
      g16[h] = vcombine_s16(gq[0], gq[1]);
      b16[h] = vcombine_s16(bq[0], bq[1]);
    }
    uint8x16x3_t o;
    o.val[0] = vcombine_u8(vqmovun_s16(r16[0]), vqmovun_s16(r16[1]));
    o.val[1] = vcombine_u8(vqmovun_s16(g16[0]), vqmovun_s16(g16[1]));
    o.val[2] = vcombine_u8(vqmovun_s16(b16[0]), vqmovun_s16(b16[1]));
    vst3q_u8(rgb + 3 * x, o);
  });
}

int chroma_row_neon(const uint8_t* a, const uint8_t* b, int wa, int n, bool cosited, int16_t* c, int16_t* r) {
  const int16_t ka = int16_t(wa), kb = int16_t(4 - wa);
  auto blend16 = [&](int k) {
    const uint8x16_t A = vld1q_u8(a + k), B = vld1q_u8(b + k);
    const int16x8_t al = vreinterpretq_s16_u16(vmovl_u8(vget_low_u8(A))), ah = vreinterpretq_s16_u16(vmovl_u8(vget_high_u8(A)));
    const int16x8_t bl = vreinterpretq_s16_u16(vmovl_u8(vget_low_u8(B))), bh = vreinterpretq_s16_u16(vmovl_u8(vget_high_u8(B)));
    vst1q_s16(c + k, vmlaq_n_s16(vmulq_n_s16(al, ka), bl, kb));
    vst1q_s16(c + k + 8, vmlaq_n_s16(vmulq_n_s16(ah, ka), bh, kb));
  };
  auto upsample8 = [&](int k) {
    const int16x8_t prev = vld1q_s16(c + k - 1), cur = vld1q_s16(c + k), next = vld1q_s16(c + k + 1);
    int16x8x2_t eo;
    if (cosited) {
      eo.val[0] = vshlq_n_s16(cur, 2);
      eo.val[1] = vshlq_n_s16(vaddq_s16(cur, next), 1);
    } else {
      const int16x8_t three = vaddq_s16(vaddq_s16(cur, cur), cur);
      eo.val[0] = vaddq_s16(three, prev);
      eo.val[1] = vaddq_s16(three, next);
    }
    vst2q_s16(r + 2 * k, eo);
  };
  return chroma_row_simd(n, cosited, c, r, blend16, upsample8);
}

}  // namespace detail
}  // namespace io
}  // namespace mtc
