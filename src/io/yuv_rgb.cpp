// io/yuv_rgb.cpp — the scalar row conversion and the choice of level (io/yuv_rgb.h).
#include "io/yuv_rgb.h"

#include <algorithm>

namespace mtc {
namespace io {
namespace detail {

void ycc_row_scalar(const uint8_t* y, const int16_t* u16, const int16_t* v16, int x0, int w, bool full_range,
                    uint8_t* rgb) {
  auto clamp8 = [](int v) -> uint8_t {
    v = (v + (1 << 15)) >> 16;
    return uint8_t(v < 0 ? 0 : v > 255 ? 255 : v);
  };
  for (int x = x0; x < w; ++x) {
    // Coefficients * 2^16; chroma already * 16, so chroma products use 2^12.
    const int U = u16[x] - 128 * 16, V = v16[x] - 128 * 16;
    int r, g, b;
    if (full_range) {
      const int Y = y[x] << 16;
      r = Y + 5743 * V;             // 1.402    * 2^12
      g = Y - 1410 * U - 2925 * V;  // 0.344136, 0.714136
      b = Y + 7258 * U;             // 1.772
    } else {
      const int Y = 76309 * (y[x] - 16);  // 1.164383 * 2^16
      r = Y + 6537 * V;                   // 1.596027 * 2^12
      g = Y - 1605 * U - 3330 * V;        // 0.391762, 0.812968
      b = Y + 8263 * U;                   // 2.017232
    }
    rgb[3 * x] = clamp8(r);
    rgb[3 * x + 1] = clamp8(g);
    rgb[3 * x + 2] = clamp8(b);
  }
}

void chroma_row_scalar(const uint8_t* a, const uint8_t* b, int wa, int k0, int n, int w, bool cosited, int16_t* c,
                       int16_t* r) {
  for (int k = k0; k < n; ++k) c[k] = int16_t(wa * a[k] + (4 - wa) * b[k]);
  if (!r) return;
  auto out = [&](int k) {
    const int kl = k > 0 ? k - 1 : 0, kr = k + 1 < n ? k + 1 : n - 1;
    r[2 * k] = int16_t(cosited ? 4 * c[k] : 3 * c[k] + c[kl]);
    if (2 * k + 1 < w) r[2 * k + 1] = int16_t(cosited ? 2 * c[k] + 2 * c[kr] : 3 * c[k] + c[kr]);
  };
  if (n > 0) out(0);
  for (int k = std::max(k0 - 1, 1); k < n; ++k) out(k);
}

}  // namespace detail

void chroma_row(const uint8_t* a, const uint8_t* b, int wa, int n, int w, bool cosited, int16_t* c, int16_t* r,
                SimdLevel level) {
  int k0 = 0;
  switch (cap_simd_level(level, simd_level())) {
#if defined(MTC_X86)
    case SimdLevel::Avx512:
    case SimdLevel::Avx2: k0 = detail::chroma_row_avx2(a, b, wa, n, cosited, c, r); break;
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: k0 = detail::chroma_row_neon(a, b, wa, n, cosited, c, r); break;
#endif
    default: break;
  }
  detail::chroma_row_scalar(a, b, wa, k0, n, w, cosited, c, r);
}

void chroma_row(const uint8_t* a, const uint8_t* b, int wa, int n, int w, bool cosited, int16_t* c, int16_t* r) {
  chroma_row(a, b, wa, n, w, cosited, c, r, simd_level());
}

void ycc_row_to_rgb(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb,
                    SimdLevel level) {
  int x0 = 0;
  switch (cap_simd_level(level, simd_level())) {
#if defined(MTC_X86)
    case SimdLevel::Avx512:
    case SimdLevel::Avx2: x0 = detail::ycc_row_avx2(y, u16, v16, w, full_range, rgb); break;
#elif defined(MTC_ARM_NEON)
    case SimdLevel::Neon: x0 = detail::ycc_row_neon(y, u16, v16, w, full_range, rgb); break;
#endif
    default: break;
  }
  detail::ycc_row_scalar(y, u16, v16, x0, w, full_range, rgb);
}

void ycc_row_to_rgb(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb) {
  ycc_row_to_rgb(y, u16, v16, w, full_range, rgb, simd_level());
}

}  // namespace io
}  // namespace mtc
