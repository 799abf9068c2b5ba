// measure/geometry.cpp — see geometry.h for frames and conventions.
#include "measure/geometry.h"

#include "core/cpu.h"
#include "measure/warp_impl.h"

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
  warp_detail::Row r;
  r.base = src.data();
  r.stride = src.stride();
  r.W = src.width();
  r.H = src.height();
  r.replicate = border == Border::kReplicate;
  r.zero_outside = border == Border::kZeroOutside;
  r.k = (range.hi - range.lo) / 255.f;
  r.lo = range.lo;
  r.dx = A.a;
  r.dy = A.d;
  // the AVX2 row gathers taps with 32-bit byte offsets (images are far below 2 GB: core/image.h)
#if defined(MTC_X86)
  const bool simd = (simd_level() == SimdLevel::Avx2 || simd_level() == SimdLevel::Avx512) &&
                    r.stride * size_t(r.H) < (size_t(1) << 31);
#elif defined(MTC_ARM_NEON)
  const bool simd = simd_level() == SimdLevel::Neon;
#else
  const bool simd = false;
#endif
  for (int v = 0; v < dst_h; ++v) {
    float* out = dst + size_t(v) * size_t(dst_w) * 3;
    // image position of crop pixel centre (u + 1/2, v + 1/2), in pixel-index units (minus 1/2)
    r.px0 = A.a * 0.5f + A.b * (float(v) + 0.5f) + A.c - 0.5f;
    r.py0 = A.d * 0.5f + A.e * (float(v) + 0.5f) + A.f - 0.5f;
    if (simd) {
#if defined(MTC_X86)
      warp_detail::row_avx2(r, dst_w, out);
#elif defined(MTC_ARM_NEON)
      warp_detail::row_neon(r, dst_w, out);
#endif
    } else {
      for (int u = 0; u < dst_w; ++u) warp_detail::pixel(r, u, out + size_t(u) * 3);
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
