// render/raster.cpp — see raster.h for frames, fill rule and depth rule.
#include "render/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace mtc {
namespace render {
namespace {

constexpr double kMaxAbsPixel = 1e6;  // projections beyond this (|u| or |v|) skip the triangle

// Edge function of the directed edge a->b at point p (all fixed point). With the triangle
// oriented so that E(v0, v1, v2) > 0, interior points have E > 0 on all three edges.
inline int64_t edge(const int64_t a[2], const int64_t b[2], int64_t px, int64_t py) {
  return (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]);
}
// Top-left rule for edge a->b of a triangle with positive E orientation (y down): a top edge is
// horizontal with the triangle below it (dy == 0, dx > 0); a left edge goes up (dy < 0).
inline bool top_left(const int64_t a[2], const int64_t b[2]) {
  const int64_t dx = b[0] - a[0], dy = b[1] - a[1];
  return dy < 0 || (dy == 0 && dx > 0);
}
// std::llround(u * kSubpixel) (round half away from zero) without the libm call; |u| < kMaxAbsPixel.
inline int64_t snap(double u) {
  const double x = u * kSubpixel;
  const int64_t i = int64_t(x);  // towards zero; x - i is exact here
  const double f = x - double(i);
  return f >= 0.5 ? i + 1 : f <= -0.5 ? i - 1 : i;
}

// Pixel index range [lo, hi] whose centres c = i*S + S/2 satisfy lo_f <= c <= hi_f.
inline void centre_range(int64_t lo_f, int64_t hi_f, int n, int* lo, int* hi) {
  const int64_t h = kSubpixel / 2;
  // ceil((lo_f - h) / S) and floor((hi_f - h) / S) with floor division for negatives.
  auto floor_div = [](int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  int64_t a = -floor_div(-(lo_f - h), kSubpixel);
  int64_t b = floor_div(hi_f - h, kSubpixel);
  if (a < 0) a = 0;
  if (b > n - 1) b = n - 1;
  *lo = int(a);
  *hi = int(b);
}

// The fixed-point coordinate of pixel index I's centre (I S + S/2).
inline int64_t pixel_centre(int i) { return int64_t(i) * kSubpixel + kSubpixel / 2; }

// A triangle of image positions (pixels; |u|, |v| < kMaxAbsPixel) snapped to the fixed-point
// grid (snap) and oriented so that E(a, b, c) > 0: AREA is its doubled area in fixed point (0 when
// degenerate), SWAPPED that corners 1 and 2 were exchanged (then so are the caller's weights 1
// and 2). rasterize_2d and barycentrics_2d start from it, so both see the same corners.
struct SnappedTriangle {
  int64_t a[2], b[2], c[2];
  int64_t area;
  bool swapped;
  SnappedTriangle(const double p0[2], const double p1[2], const double p2[2])
      : a{snap(p0[0]), snap(p0[1])}, b{snap(p1[0]), snap(p1[1])}, c{snap(p2[0]), snap(p2[1])} {
    area = edge(a, b, c[0], c[1]);
    swapped = area < 0;
    if (swapped) {
      std::swap(b[0], c[0]);
      std::swap(b[1], c[1]);
      area = -area;
    }
  }
  // The edge functions opposite corners a, b, c at pixel (px, py)'s centre.
  void edges_at(int px, int py, int64_t* w0, int64_t* w1, int64_t* w2) const {
    const int64_t fx = pixel_centre(px), fy = pixel_centre(py);
    *w0 = edge(b, c, fx, fy);
    *w1 = edge(c, a, fx, fy);
    *w2 = edge(a, b, fx, fy);
  }
};

}  // namespace

Status Rasterizer::init(int max_width, int max_height, int max_vertices, bool depth_only, bool mesh_viewport) {
  MTC_TRY(check_image_size("rasterizer plan", max_width, max_height));
  if (max_vertices < 0) return Status::Errorf("rasterizer plan: %d vertices", max_vertices);
  max_w_ = max_width;
  max_h_ = max_height;
  max_v_ = max_vertices;
  const size_t np = size_t(max_width) * size_t(max_height);
  if (!tri_id_.allocate(depth_only ? 0 : np) || !bary_.allocate(depth_only ? 0 : np * 3) || !depth_.allocate(np))
    return Status::Errorf("rasterizer plan: out of memory for %dx%d pixels", max_width, max_height);
  // The whole-image plan starts "uncovered" everywhere (rasterize() then resets only what it
  // wrote); the mesh-viewport plan resets each viewport as it draws, so its pages stay untouched.
  if (!mesh_viewport) {
    std::fill(tri_id_.begin(), tri_id_.end(), -1);
    std::fill(depth_.begin(), depth_.end(), std::numeric_limits<float>::infinity());
  }
  depth_only_plan_ = depth_only;
  mesh_viewport_ = mesh_viewport;
  vp_ = Viewport();
  visible_.assign(size_t(max_vertices), 0);
  proj_.assign(size_t(max_vertices) * 2, 0.0);
  fixed_.assign(size_t(max_vertices) * 2, 0);
  front_.assign(size_t(max_vertices), 0);
  outcode_.assign(size_t(max_vertices), 0);
  width_ = height_ = clear_w_ = 0;  // buffers clean
  ids_clean_ = true;
  bx0_ = by0_ = bx1_ = by1_ = 0;
  return Status::Ok();
}

Status Rasterizer::rasterize(const PinholeCamera& cam, const MeshView& mesh, const RasterOptions& opt,
                             ThreadPool* pool) {
  if (cam.width <= 0 || cam.height <= 0 || cam.width > max_w_ || cam.height > max_h_)
    return Status::Errorf("rasterizer: camera image %dx%d outside the planned %dx%d", cam.width, cam.height, max_w_,
                          max_h_);
  if (mesh.num_vertices < 0 || mesh.num_vertices > max_v_)
    return Status::Errorf("rasterizer: mesh has %d vertices, planned for at most %d", mesh.num_vertices, max_v_);
  if (mesh.num_triangles < 0 || (mesh.num_triangles > 0 && (!mesh.triangles || !mesh.vertices)))
    return Status::Error("rasterizer: mesh arrays missing");
  {
    // Every index in [0, num_vertices): one branch-free pass (unsigned compare, GCC vectorizes it),
    // then, only when one is out of range, the first of them for the message.
    const size_t ni = 3 * size_t(mesh.num_triangles);
    const uint32_t nv = uint32_t(mesh.num_vertices);
    uint32_t bad = 0;
    size_t i0 = 0;
#if defined(__SSE2__)
    {  // 4 at a time: unsigned a >= nv as signed (a ^ 2^31) >= (nv ^ 2^31)
      const __m128i flip = _mm_set1_epi32(int32_t(0x80000000u)), lim = _mm_set1_epi32(int32_t(nv ^ 0x80000000u));
      __m128i ok = _mm_set1_epi32(-1);
      for (; i0 + 4 <= ni; i0 += 4) {
        const __m128i a = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(mesh.triangles + i0)), flip);
        ok = _mm_and_si128(ok, _mm_cmplt_epi32(a, lim));
      }
      bad = uint32_t(_mm_movemask_epi8(ok) != 0xffff);
    }
#endif
    for (size_t i = i0; i < ni; ++i) bad |= uint32_t(uint32_t(mesh.triangles[i]) >= nv);
    if (bad)
      for (size_t i = 0; i < ni; ++i)
        if (uint32_t(mesh.triangles[i]) >= nv)
          return Status::Errorf("rasterizer: triangle %d refers to vertex %d of %d", int(i / 3), int(mesh.triangles[i]),
                                mesh.num_vertices);
  }
  // Reset the buffers to "uncovered": only the rectangle the last call wrote, when the layout is
  // the same (init() leaves them clean); everything else still holds the cleared values.
  if (depth_only_plan_ && !opt.depth_only)
    return Status::Error("rasterizer: planned for the depth alone (init depth_only), asked for triangle ids");
  const float inf = std::numeric_limits<float>::infinity();
  const bool ids = !depth_only_plan_;  // triangle ids and barycentrics planned
  const bool rect_clear = !mesh_viewport_ && clear_w_ == cam.width && cam.height == height_;
  if (!mesh_viewport_ && !rect_clear && (clear_w_ != 0 || height_ != 0)) {
    const size_t np = size_t(max_w_) * size_t(max_h_);
    if (ids) {
      std::fill(tri_id_.begin(), tri_id_.begin() + np, -1);
      std::fill(bary_.begin(), bary_.begin() + np * 3, 0.f);
    }
    std::fill(depth_.begin(), depth_.begin() + np, inf);
    ids_clean_ = true;
  }
  // A depth-only pass writes neither ids nor barycentrics: when they are still clean (-1 and 0
  // everywhere), the rectangle's reset leaves them alone; a depth-only plan has none to reset.
  const bool clear_ids = ids && !ids_clean_;
  const int cy0 = by0_, cy1 = by1_, cx0 = bx0_, cw = bx1_ - bx0_, cstride = clear_w_;
  // The first and last pixel centres, snapped (outcode_).
  const int64_t h = kSubpixel / 2, last_x = int64_t(cam.width - 1) * kSubpixel + h,
                last_y = int64_t(cam.height - 1) * kSubpixel + h;
  // Reset the last call's rectangle (when the layout is the same) and project the vertices: with
  // a pool two fixed tasks, each half of the rectangle's rows and half of the vertices (every
  // value the same as in one pass).
  const auto prepare = [&](int k, int parts) {
    if (rect_clear) {
      const int y_lo = cy0 + int(int64_t(cy1 - cy0) * k / parts), y_hi = cy0 + int(int64_t(cy1 - cy0) * (k + 1) / parts);
      for (int y = y_lo; y < y_hi; ++y) {
        const size_t p0 = size_t(y) * cstride + cx0, n = size_t(cw);
        if (clear_ids) {
          std::fill(tri_id_.begin() + p0, tri_id_.begin() + p0 + n, -1);
          std::fill(bary_.begin() + 3 * p0, bary_.begin() + 3 * (p0 + n), 0.f);
        }
        std::fill(depth_.begin() + p0, depth_.begin() + p0 + n, inf);
      }
    }
    const int n_lo = int(int64_t(mesh.num_vertices) * k / parts), n_hi = int(int64_t(mesh.num_vertices) * (k + 1) / parts);
    for (int n = n_lo; n < n_hi; ++n) {
      const double* X = mesh.vertices + 3 * n;
      front_[n] = 0;
      proj_[2 * n] = proj_[2 * n + 1] = 0;
      if (!(X[2] > opt.near_z)) continue;
      double uv[2];
      cam.project(X, uv);
      proj_[2 * n] = uv[0];
      proj_[2 * n + 1] = uv[1];
      if (!(std::fabs(uv[0]) < kMaxAbsPixel && std::fabs(uv[1]) < kMaxAbsPixel)) continue;
      const int64_t fx = snap(uv[0]), fy = snap(uv[1]);
      fixed_[2 * n] = fx;
      fixed_[2 * n + 1] = fy;
      front_[n] = 1;
      outcode_[n] = uint8_t((fx < h ? 1 : 0) | (fx > last_x ? 2 : 0) | (fy < h ? 4 : 0) | (fy > last_y ? 8 : 0));
    }
  };
  if (pool && (pool->size() > 1 || pool->guests_allowed()))
    pool->parallel_for(2, [&](int k) { prepare(k, 2); });
  else
    prepare(0, 1);
  width_ = cam.width;
  height_ = cam.height;
  clear_w_ = width_;
  if (rect_clear) ids_clean_ = true;  // the last rectangle, the only one written, is reset now
  if (!opt.depth_only) ids_clean_ = false;
  covered_ = 0;
  bx0_ = width_, by0_ = height_, bx1_ = 0, by1_ = 0;
  verts_ = mesh.vertices;
  // The rows and columns whose pixel centres lie within the front vertices' snapped extent.
  int64_t lo_x = std::numeric_limits<int64_t>::max(), hi_x = std::numeric_limits<int64_t>::min();
  int64_t lo_y = lo_x, hi_y = hi_x;
  const bool banded = pool && (pool->size() > 1 || pool->guests_allowed()) && mesh.num_triangles > 0;
  if (mesh_viewport_ || banded)
    for (int n = 0; n < mesh.num_vertices; ++n)
      if (front_[n]) {
        lo_x = std::min(lo_x, fixed_[2 * n]), hi_x = std::max(hi_x, fixed_[2 * n]);
        lo_y = std::min(lo_y, fixed_[2 * n + 1]), hi_y = std::max(hi_y, fixed_[2 * n + 1]);
      }
  int r0 = 0, r1 = -1;  // rows of the mesh (when computed)
  if (lo_y <= hi_y) centre_range(lo_y, hi_y, height_, &r0, &r1);
  if (mesh_viewport_) {
    int c0 = 0, c1 = -1;
    if (lo_x <= hi_x) centre_range(lo_x, hi_x, width_, &c0, &c1);
    vp_ = Viewport();
    if (c0 <= c1 && r0 <= r1) vp_.x0 = c0, vp_.y0 = r0, vp_.width = c1 - c0 + 1, vp_.height = r1 - r0 + 1;
  } else {
    vp_ = Viewport{0, 0, width_, height_};
  }
  const bool clear_viewport_ids = mesh_viewport_ && ids;  // every pass resets its viewport's ids too

  // Draw: one band of rows, or with a pool kPoolBands bands splitting the rows the mesh projects
  // to, each band drawing every triangle clipped to its rows. Every pixel still sees the triangles
  // in index order, so the buffers, the count and the bounds do not depend on the split.
  Band bands[kPoolBands];
  int nb = 1;
  bands[0].y0 = 0, bands[0].y1 = height_;
  if (banded) {
    if (r1 - r0 + 1 >= 2 * kPoolBands) {
      nb = kPoolBands;
      for (int k = 0; k < nb; ++k) {
        bands[k].y0 = k == 0 ? 0 : r0 + int(int64_t(r1 - r0 + 1) * k / nb);
        bands[k].y1 = k == nb - 1 ? height_ : r0 + int(int64_t(r1 - r0 + 1) * (k + 1) / nb);
      }
    }
  }
  auto draw_band = [&](int k) {
    Band& b = bands[k];
    b.covered = 0, b.bx0 = width_, b.by0 = height_, b.bx1 = 0, b.by1 = 0;
    if (mesh_viewport_) {  // reset this band's rows of the viewport (contiguous in the buffers)
      const int y_lo = std::max(b.y0, vp_.y0), y_hi = std::min(b.y1, vp_.y0 + vp_.height);
      if (y_lo < y_hi) {
        const size_t p0 = vp_.index(vp_.x0, y_lo), p1 = p0 + size_t(y_hi - y_lo) * size_t(vp_.width);
        std::fill(depth_.begin() + p0, depth_.begin() + p1, inf);
        if (clear_viewport_ids) {
          std::fill(tri_id_.begin() + p0, tri_id_.begin() + p1, -1);
          std::fill(bary_.begin() + 3 * p0, bary_.begin() + 3 * p1, 0.f);
        }
      }
    }
    if (opt.depth_only)
      for (int t = 0; t < mesh.num_triangles; ++t) draw_triangle<true>(t, mesh.triangles + 3 * t, opt.cull_back_faces, &b);
    else
      for (int t = 0; t < mesh.num_triangles; ++t) draw_triangle<false>(t, mesh.triangles + 3 * t, opt.cull_back_faces, &b);
  };
  if (nb > 1)
    pool->parallel_for(nb, draw_band);
  else
    draw_band(0);
  for (int k = 0; k < nb; ++k) {
    const Band& b = bands[k];
    covered_ += b.covered;
    bx0_ = std::min(bx0_, b.bx0), by0_ = std::min(by0_, b.by0), bx1_ = std::max(bx1_, b.bx1), by1_ = std::max(by1_, b.by1);
  }

  if (opt.depth_only) {
    std::fill(visible_.begin(), visible_.begin() + mesh.num_vertices, uint8_t(0));
    return Status::Ok();
  }
  // Per vertex (with a pool two fixed tasks, each half of the vertices).
  const auto visibility = [&](int k, int parts) {
    const int n_lo = int(int64_t(mesh.num_vertices) * k / parts), n_hi = int(int64_t(mesh.num_vertices) * (k + 1) / parts);
    for (int n = n_lo; n < n_hi; ++n) {
      visible_[n] = 0;
      if (!front_[n]) continue;
      const double u = proj_[2 * n], v = proj_[2 * n + 1];
      if (!(u >= 0 && v >= 0 && u < width_ && v < height_)) continue;
      const int px = std::min(int(u), width_ - 1), py = std::min(int(v), height_ - 1);
      const double z = mesh.vertices[3 * n + 2];
      const double zb = depth_at(px, py);
      visible_[n] = z <= zb + opt.depth_epsilon_abs + opt.depth_epsilon_rel * z ? 1 : 0;
    }
  };
  if (pool && (pool->size() > 1 || pool->guests_allowed()))
    pool->parallel_for(2, [&](int k) { visibility(k, 2); });
  else
    visibility(0, 1);
  return Status::Ok();
}

// Per triangle, cheapest rejections first (most of a body mesh's triangles cover zero or one
// pixel centre at 640x480): vertices behind the camera, all three vertices beyond one side of the
// image, zero area, back faces (when culled) from the sign of the snapped screen area, then an
// empty pixel-centre bounding box. These tests are
// inlined in the caller's loop over the triangles; fill_triangle (out of line) draws the rest.
template <bool kDepthOnly>
__attribute__((always_inline)) inline void Rasterizer::draw_triangle(int t, const int32_t* tri, bool cull_back_faces, Band* band) {
  const int i0 = tri[0], i1 = tri[1], i2 = tri[2];
  if (!(front_[i0] & front_[i1] & front_[i2])) return;
  // All three beyond the same side of the pixel-centre grid: no pixel centre (centre_range below
  // would find none on that axis), decided without the triangle's area and ranges.
  if (outcode_[i0] & outcode_[i1] & outcode_[i2]) return;
  const int64_t* a = &fixed_[2 * i0];
  const int64_t* b = &fixed_[2 * i1];
  const int64_t* c = &fixed_[2 * i2];
  // E(v0, v1, v2) = det[X0 X1 X2] fx fy / (z0 z1 z2) up to snapping, and det[X0 X1 X2] = n . X0 with
  // n = (X1 - X0) x (X2 - X0): E >= 0 is a back face (normal away from the camera) or edge-on.
  const int64_t area = edge(a, b, c[0], c[1]);
  if (area == 0 || (cull_back_faces && area > 0)) return;
  int x0, x1, y0, y1;
  centre_range(std::min({a[1], b[1], c[1]}), std::max({a[1], b[1], c[1]}), height_, &y0, &y1);
  if (y0 > y1) return;  // no pixel centre at all: not drawn in any band
  const bool drawn_here = y1 >= band->y0 && y0 < band->y1;
  y0 = std::max(y0, band->y0), y1 = std::min(y1, band->y1 - 1);
  centre_range(std::min({a[0], b[0], c[0]}), std::max({a[0], b[0], c[0]}), width_, &x0, &x1);
  if (x0 > x1 || !drawn_here) return;
  fill_triangle<kDepthOnly>(t, tri, area, x0, x1, y0, y1, band);
}

// Rows y0..y1, columns x0..x1 (clipped pixel-centre box, non-empty) of triangle T with snapped
// screen area AREA (non-zero) as computed by draw_triangle. kDepthOnly: the depth test and depth
// alone (a pixel is newly covered when its depth is still +inf, which every fragment's finite z
// replaces), the same depths as the full path.
template <bool kDepthOnly>
void Rasterizer::fill_triangle(int t, const int32_t* tri, int64_t area, int x0, int x1, int y0, int y1, Band* band) {
  const int i0 = tri[0], i1 = tri[1], i2 = tri[2];
  const int64_t* a = &fixed_[2 * i0];
  const int64_t* b = &fixed_[2 * i1];
  const int64_t* c = &fixed_[2 * i2];
  // Inverse depths in the caller's vertex order (0, 1, 2); swapped below with the edges.
  double iz[3] = {1.0 / verts_[3 * size_t(i0) + 2], 1.0 / verts_[3 * size_t(i1) + 2], 1.0 / verts_[3 * size_t(i2) + 2]};
  const bool swapped = area < 0;
  if (swapped) {  // orient so that E(a, b, c) > 0 (as SnappedTriangle); iz[k] then belongs to oriented vertex k
    std::swap(b, c);
    area = -area;
    std::swap(iz[1], iz[2]);
  }
  band->bx0 = std::min(band->bx0, x0), band->bx1 = std::max(band->bx1, x1 + 1);
  band->by0 = std::min(band->by0, y0), band->by1 = std::max(band->by1, y1 + 1);
  const int64_t bias0 = top_left(b, c) ? 0 : -1;
  const int64_t bias1 = top_left(c, a) ? 0 : -1;
  const int64_t bias2 = top_left(a, b) ? 0 : -1;
  // Per-pixel steps of the edge functions: dE/dpx = -(dy) * S.
  const int64_t sx0 = -(c[1] - b[1]) * kSubpixel, sx1 = -(a[1] - c[1]) * kSubpixel, sx2 = -(b[1] - a[1]) * kSubpixel;
  const double inv_area = 1.0 / double(area);
  // The edge functions at the first pixel centre of row y0, stepped by their exact integer
  // per-row increments dE/dpy = dx * S (the values edge() gives at every row).
  const int64_t fx = pixel_centre(x0), fy0 = pixel_centre(y0);
  int64_t e0 = edge(b, c, fx, fy0), e1 = edge(c, a, fx, fy0), e2 = edge(a, b, fx, fy0);
  const int64_t sy0 = (c[0] - b[0]) * kSubpixel, sy1 = (a[0] - c[0]) * kSubpixel, sy2 = (b[0] - a[0]) * kSubpixel;
  for (int py = y0; py <= y1; ++py, e0 += sy0, e1 += sy1, e2 += sy2) {
    int64_t w0 = e0, w1 = e1, w2 = e2;
    // element of pixel (px, py): row + px (unsigned arithmetic, wraps back into the viewport)
    const size_t row = size_t(py - vp_.y0) * size_t(vp_.width) - size_t(vp_.x0);
    for (int px = x0; px <= x1; ++px, w0 += sx0, w1 += sx1, w2 += sx2) {
      if ((w0 + bias0) < 0 || (w1 + bias1) < 0 || (w2 + bias2) < 0) continue;
      const double l0 = double(w0) * inv_area, l1 = double(w1) * inv_area, l2 = double(w2) * inv_area;
      const double q0 = l0 * iz[0], q1 = l1 * iz[1], q2 = l2 * iz[2];
      const double z = 1.0 / (q0 + q1 + q2);
      const size_t p = row + px;
      if (!(float(z) < depth_[p])) continue;
      if (kDepthOnly) {
        band->covered += depth_[p] == std::numeric_limits<float>::infinity();
        depth_[p] = float(z);
        continue;
      }
      if (tri_id_[p] < 0) ++band->covered;
      depth_[p] = float(z);
      tri_id_[p] = t;
      double bb[3] = {q0 * z, q1 * z, q2 * z};
      if (swapped) std::swap(bb[1], bb[2]);  // back to the caller's vertex order
      bary_[3 * p] = float(bb[0]);
      bary_[3 * p + 1] = float(bb[1]);
      bary_[3 * p + 2] = float(bb[2]);
    }
  }
}

// The affine barycentrics of a pixel centre from its three edge functions W0..W2 of the oriented
// triangle (1 / its doubled area INV_AREA; SWAPPED: SnappedTriangle exchanged corners 1 and 2), as
// floats: rasterize_2d and barycentrics_2d share it, so both give the same bits.
inline void weights_2d(bool swapped, double inv_area, int64_t w0, int64_t w1, int64_t w2, float* bary) {
  double l[3] = {double(w0) * inv_area, double(w1) * inv_area, double(w2) * inv_area};
  if (swapped) std::swap(l[1], l[2]);
  bary[0] = float(l[0]);
  bary[1] = float(l[1]);
  bary[2] = float(l[2]);
}

void rasterize_2d(const double p0[2], const double p1[2], const double p2[2], int32_t tri_index, int width, int height,
                  int32_t* ids, float* bary) {
  for (const double* p : {p0, p1, p2})
    if (!(std::fabs(p[0]) < kMaxAbsPixel && std::fabs(p[1]) < kMaxAbsPixel)) return;
  const SnappedTriangle t(p0, p1, p2);
  if (t.area == 0) return;
  const int64_t* a = t.a;
  const int64_t* b = t.b;
  const int64_t* c = t.c;
  int x0, x1, y0, y1;
  centre_range(std::min({a[0], b[0], c[0]}), std::max({a[0], b[0], c[0]}), width, &x0, &x1);
  centre_range(std::min({a[1], b[1], c[1]}), std::max({a[1], b[1], c[1]}), height, &y0, &y1);
  const int64_t bias0 = top_left(b, c) ? 0 : -1, bias1 = top_left(c, a) ? 0 : -1, bias2 = top_left(a, b) ? 0 : -1;
  const double inv_area = 1.0 / double(t.area);
  for (int py = y0; py <= y1; ++py)
    for (int px = x0; px <= x1; ++px) {
      int64_t w0, w1, w2;
      t.edges_at(px, py, &w0, &w1, &w2);
      if ((w0 + bias0) < 0 || (w1 + bias1) < 0 || (w2 + bias2) < 0) continue;
      const size_t p = size_t(py) * width + px;
      ids[p] = tri_index;
      if (bary) weights_2d(t.swapped, inv_area, w0, w1, w2, bary + 3 * p);
    }
}

void barycentrics_2d(const double p0[2], const double p1[2], const double p2[2], int px, int py, float bary[3]) {
  const SnappedTriangle t(p0, p1, p2);
  if (t.area == 0) {
    bary[0] = bary[1] = bary[2] = 0.f;
    return;
  }
  int64_t w0, w1, w2;
  t.edges_at(px, py, &w0, &w1, &w2);
  weights_2d(t.swapped, 1.0 / double(t.area), w0, w1, w2, bary);
}

}  // namespace render
}  // namespace mtc
