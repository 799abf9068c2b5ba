// measure/pof.cpp — see pof.h.
#include "measure/pof.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace measure {

void render_pof(Vec2 a, Vec2 b, const Orientation& dir, float half_width, int w, int h, float* L) {
  std::fill(L, L + size_t(w) * size_t(h) * 3, 0.f);
  const float dx = b.x - a.x, dy = b.y - a.y;
  const float len = std::sqrt(dx * dx + dy * dy);
  if (!(len > 0)) return;
  const float ux = dx / len, uy = dy / len;
  // only the rectangle's bounding box needs visiting
  const float pad = half_width + 1.f;
  const int x0 = std::max(0, int(std::floor(std::min(a.x, b.x) - pad)));
  const int x1 = std::min(w - 1, int(std::ceil(std::max(a.x, b.x) + pad)));
  const int y0 = std::max(0, int(std::floor(std::min(a.y, b.y) - pad)));
  const int y1 = std::min(h - 1, int(std::ceil(std::max(a.y, b.y) + pad)));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const float px = float(x) + 0.5f - a.x, py = float(y) + 0.5f - a.y;
      const float along = px * ux + py * uy;          // distance along J_m -> J_n
      const float across = std::fabs(-px * uy + py * ux);  // distance from the segment's line
      if (along < 0 || along > len || across > half_width) continue;
      float* o = L + (size_t(y) * size_t(w) + size_t(x)) * 3;  // Eq. 3.2
      o[0] = dir.x;
      o[1] = dir.y;
      o[2] = dir.z;
    }
}

Orientation decode_pof(const float* L, int w, int h, Vec2 a, Vec2 b, int samples) {
  double sx = 0, sy = 0, sz = 0;
  int n = 0;
  for (int k = 0; k < samples; ++k) {
    const float t = (float(k) + 0.5f) / float(samples);
    // pixel-index coordinates of the sample (pixel centres at integer + 0.5)
    const float x = a.x + t * (b.x - a.x) - 0.5f, y = a.y + t * (b.y - a.y) - 0.5f;
    const float fx = std::floor(x), fy = std::floor(y);
    const int ix = int(fx), iy = int(fy);
    const float wx = x - fx, wy = y - fy;
    float v[3] = {0, 0, 0};
    bool any = false;
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) {
        const int xi = ix + i, yj = iy + j;
        if (xi < 0 || yj < 0 || xi >= w || yj >= h) continue;
        const float wt = (i ? wx : 1 - wx) * (j ? wy : 1 - wy);
        const float* p = L + (size_t(yj) * size_t(w) + size_t(xi)) * 3;
        for (int c = 0; c < 3; ++c) v[c] += wt * p[c];
        any = true;
      }
    if (!any) continue;  // samples outside the grid do not count
    sx += v[0];
    sy += v[1];
    sz += v[2];
    ++n;
  }
  Orientation o;
  if (n == 0) return o;
  sx /= n;
  sy /= n;
  sz /= n;
  const double norm = std::sqrt(sx * sx + sy * sy + sz * sz);
  if (!(norm > 1e-9)) return o;
  o.x = float(sx / norm);
  o.y = float(sy / norm);
  o.z = float(sz / norm);
  o.conf = float(std::min(1.0, norm));
  return o;
}

}  // namespace measure
}  // namespace mtc
