// measure/warp_impl.h — internal to geometry.cpp / geometry_avx2.cpp: one row of the bilinear
// crop warp (warp_to_tensor). The scalar pixel below is the reference; the AVX2 row does the same
// float operations in the same order on 8 crop pixels at a time (their taps gathered), so both
// give the same bytes (both files are compiled without fused multiply-add contraction).
// Crop pixel u of the row samples the image at (px0 + dx * u, py0 + dy * u), pixel-index units
// (the centre of image pixel (i, j) is (i, j)).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace mtc {
namespace measure {
namespace warp_detail {

struct Row {
  const uint8_t* base;  // RGB8, 3 bytes per pixel
  size_t stride;        // bytes per image row
  int W, H;
  bool replicate;       // border: replicate (else zero)
  bool zero_outside;    // Border::kZeroOutside: lo outside the image rectangle, else replicate;
                        // set with replicate = false (the AVX2 row then sends every pixel
                        // with a tap outside the image to pixel())
  float px0, py0, dx, dy;
  float k, lo;          // value = acc * k + lo
};

inline void pixel(const Row& r, int u, float* out) {
  float x = r.px0 + r.dx * float(u), y = r.py0 + r.dy * float(u);
  const bool replicate = r.replicate || r.zero_outside;
  if (r.zero_outside && !(x >= -0.5f && y >= -0.5f && x <= float(r.W) - 0.5f && y <= float(r.H) - 0.5f)) {
    for (int ch = 0; ch < 3; ++ch) out[ch] = 0.f * r.k + r.lo;  // sample point outside the image
    return;
  }
  if (replicate) {
    x = std::min(std::max(x, 0.f), float(r.W - 1));
    y = std::min(std::max(y, 0.f), float(r.H - 1));
  }
  const float fx0 = std::floor(x), fy0 = std::floor(y);
  const int x0 = int(fx0), y0 = int(fy0);
  const float wx = x - fx0, wy = y - fy0;
  float acc[3] = {0, 0, 0};
  if (x0 >= 0 && y0 >= 0 && x0 + 1 < r.W && y0 + 1 < r.H) {
    const uint8_t* p00 = r.base + size_t(y0) * r.stride + size_t(x0) * 3;
    const uint8_t* p10 = p00 + 3;
    const uint8_t* p01 = p00 + r.stride;
    const uint8_t* p11 = p01 + 3;
    const float w00 = (1 - wx) * (1 - wy), w10 = wx * (1 - wy), w01 = (1 - wx) * wy, w11 = wx * wy;
    for (int ch = 0; ch < 3; ++ch)
      acc[ch] = w00 * float(p00[ch]) + w10 * float(p10[ch]) + w01 * float(p01[ch]) + w11 * float(p11[ch]);
  } else {
    // edge: each tap clamped (replicate) or dropped (zero)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) {
        int xi = x0 + i, yj = y0 + j;
        const float w = (i ? wx : 1 - wx) * (j ? wy : 1 - wy);
        if (replicate) {
          xi = std::min(std::max(xi, 0), r.W - 1);
          yj = std::min(std::max(yj, 0), r.H - 1);
        } else if (xi < 0 || yj < 0 || xi >= r.W || yj >= r.H) {
          continue;
        }
        const uint8_t* p = r.base + size_t(yj) * r.stride + size_t(xi) * 3;
        for (int ch = 0; ch < 3; ++ch) acc[ch] += w * float(p[ch]);
      }
  }
  for (int ch = 0; ch < 3; ++ch) out[ch] = acc[ch] * r.k + r.lo;
}

// AVX2 row (geometry_avx2.cpp, x86-64 builds): crop pixels [0, n) into OUT (3 floats each).
void row_avx2(const Row& r, int n, float* out);
// NEON row (geometry_neon.cpp, ARM builds): the same, 4 pixels at a time.
void row_neon(const Row& r, int n, float* out);

}  // namespace warp_detail
}  // namespace measure
}  // namespace mtc
