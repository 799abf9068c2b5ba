// measure/geometry.cpp — see geometry.h for frames and conventions.
#include "measure/geometry.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace measure {

Affine2 Affine2::inverse() const {
  const float det = a * e - b * d;
  const float id = det != 0.f ? 1.f / det : 0.f;
  Affine2 r;
  r.a = e * id;
  r.b = -b * id;
  r.d = -d * id;
  r.e = a * id;
  r.c = -(r.a * c + r.b * f);
  r.f = -(r.d * c + r.e * f);
  return r;
}

Affine2 Affine2::compose(const Affine2& o) const {
  Affine2 r;
  r.a = a * o.a + b * o.d;
  r.b = a * o.b + b * o.e;
  r.c = a * o.c + b * o.f + c;
  r.d = d * o.a + e * o.d;
  r.e = d * o.b + e * o.e;
  r.f = d * o.c + e * o.f + f;
  return r;
}

float Affine2::scale() const { return std::sqrt(std::fabs(a * e - b * d)); }

float normalize_radians(float x) {
  const float two_pi = 6.28318530717958647692f;
  return x - two_pi * std::floor((x + 3.14159265358979323846f) / two_pi);
}

Affine2 roi_to_affine(const RotatedRect& roi, int crop_w, int crop_h) {
  // crop (u,v) -> normalised (s,t) = (u/W - 1/2, v/H - 1/2) -> centre + s*w*X + t*h*Y with the
  // ROI axes X = (cos r, sin r), Y = (-sin r, cos r) in the image.
  const float cr = std::cos(roi.rotation), sr = std::sin(roi.rotation);
  Affine2 A;
  A.a = roi.w * cr / float(crop_w);
  A.b = -roi.h * sr / float(crop_h);
  A.d = roi.w * sr / float(crop_w);
  A.e = roi.h * cr / float(crop_h);
  A.c = roi.cx - 0.5f * roi.w * cr + 0.5f * roi.h * sr;
  A.f = roi.cy - 0.5f * roi.w * sr - 0.5f * roi.h * cr;
  return A;
}

Affine2 letterbox_affine(int img_w, int img_h, int dst_w, int dst_h) {
  const float s = std::min(float(dst_w) / float(img_w), float(dst_h) / float(img_h));
  const float ox = 0.5f * (float(dst_w) - float(img_w) * s), oy = 0.5f * (float(dst_h) - float(img_h) * s);
  Affine2 A;  // p_img = (p_crop - o) / s
  A.a = 1.f / s;
  A.e = 1.f / s;
  A.c = -ox / s;
  A.f = -oy / s;
  return A;
}

Status warp_to_tensor(const ImageU8& src, const Affine2& A, int dst_w, int dst_h, ValueRange range, Border border,
                      float* dst) {
  if (src.channels() != 3 || src.empty())
    return Status::Errorf("warp_to_tensor: source image must be RGB8 with pixels (got %dx%dx%d)", src.width(),
                          src.height(), src.channels());
  if (dst_w <= 0 || dst_h <= 0 || !dst) return Status::Error("warp_to_tensor: empty destination");
  const int W = src.width(), H = src.height();
  const float k = (range.hi - range.lo) / 255.f;
  const size_t stride = src.stride();
  const uint8_t* base = src.data();
  for (int v = 0; v < dst_h; ++v) {
    float* out = dst + size_t(v) * size_t(dst_w) * 3;
    // image position of crop pixel centre (u + 1/2, v + 1/2), in pixel-index units (minus 1/2)
    float px = A.a * 0.5f + A.b * (float(v) + 0.5f) + A.c - 0.5f;
    float py = A.d * 0.5f + A.e * (float(v) + 0.5f) + A.f - 0.5f;
    for (int u = 0; u < dst_w; ++u, px += A.a, py += A.d, out += 3) {
      float x = px, y = py;
      if (border == Border::kReplicate) {
        x = std::min(std::max(x, 0.f), float(W - 1));
        y = std::min(std::max(y, 0.f), float(H - 1));
      }
      const float fx0 = std::floor(x), fy0 = std::floor(y);
      const int x0 = int(fx0), y0 = int(fy0);
      const float wx = x - fx0, wy = y - fy0;
      float acc[3] = {0, 0, 0};
      if (x0 >= 0 && y0 >= 0 && x0 + 1 < W && y0 + 1 < H) {
        const uint8_t* p00 = base + size_t(y0) * stride + size_t(x0) * 3;
        const uint8_t* p10 = p00 + 3;
        const uint8_t* p01 = p00 + stride;
        const uint8_t* p11 = p01 + 3;
        const float w00 = (1 - wx) * (1 - wy), w10 = wx * (1 - wy), w01 = (1 - wx) * wy, w11 = wx * wy;
        for (int ch = 0; ch < 3; ++ch) acc[ch] = w00 * p00[ch] + w10 * p10[ch] + w01 * p01[ch] + w11 * p11[ch];
      } else {
        // edge: each tap clamped (replicate) or dropped (zero)
        for (int j = 0; j < 2; ++j)
          for (int i = 0; i < 2; ++i) {
            int xi = x0 + i, yj = y0 + j;
            const float w = (i ? wx : 1 - wx) * (j ? wy : 1 - wy);
            if (border == Border::kReplicate) {
              xi = std::min(std::max(xi, 0), W - 1);
              yj = std::min(std::max(yj, 0), H - 1);
            } else if (xi < 0 || yj < 0 || xi >= W || yj >= H) {
              continue;
            }
            const uint8_t* p = base + size_t(yj) * stride + size_t(xi) * 3;
            for (int ch = 0; ch < 3; ++ch) acc[ch] += w * p[ch];
          }
      }
      for (int ch = 0; ch < 3; ++ch) out[ch] = acc[ch] * k + range.lo;
    }
  }
  return Status::Ok();
}

bool roi_in_frame(const RotatedRect& roi, int img_w, int img_h, float min_frac) {
  if (!(roi.w > 0 && roi.h > 0)) return false;
  constexpr int kGrid = 32;
  const Affine2 A = roi_to_affine(roi, kGrid, kGrid);
  int inside = 0;
  for (int v = 0; v < kGrid; ++v)
    for (int u = 0; u < kGrid; ++u) {
      const Vec2 p = A.apply({float(u) + 0.5f, float(v) + 0.5f});
      inside += (p.x >= 0 && p.y >= 0 && p.x < float(img_w) && p.y < float(img_h)) ? 1 : 0;
    }
  const double roi_area = double(roi.w) * double(roi.h), img_area = double(img_w) * double(img_h);
  const double overlap = roi_area * double(inside) / double(kGrid * kGrid);
  return overlap >= double(min_frac) * std::min(roi_area, img_area);
}

}  // namespace measure
}  // namespace mtc
