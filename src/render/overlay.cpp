// render/overlay.cpp — see overlay.h.
#include "render/overlay.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace render {
namespace {

inline void blend(uint8_t* px, Rgb c, float shade, float alpha) {
  const float src[3] = {c.r * shade, c.g * shade, c.b * shade};
  for (int k = 0; k < 3; ++k) {
    const float v = (1 - alpha) * px[k] + alpha * src[k];
    px[k] = uint8_t(std::min(255.f, std::max(0.f, std::round(v))));
  }
}

}  // namespace

Status draw_shaded_mesh(ImageU8* frame, const Rasterizer& raster, const MeshView& mesh, Rgb color, float alpha,
                        float ambient) {
  if (frame->channels() != 3 || frame->width() != raster.width() || frame->height() != raster.height())
    return Status::Errorf("overlay: frame %dx%dx%d does not match the raster %dx%d (RGB expected)", frame->width(),
                          frame->height(), frame->channels(), raster.width(), raster.height());
  const int W = raster.width(), H = raster.height();
  const int32_t* ids = raster.triangle_ids();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      const int t = ids[p];
      if (t < 0 || t >= mesh.num_triangles) continue;
      const int32_t* tri = mesh.triangles + 3 * t;
      const double* A = mesh.vertices + 3 * tri[0];
      const double* B = mesh.vertices + 3 * tri[1];
      const double* C = mesh.vertices + 3 * tri[2];
      const double e1[3] = {B[0] - A[0], B[1] - A[1], B[2] - A[2]}, e2[3] = {C[0] - A[0], C[1] - A[1], C[2] - A[2]};
      const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      const double nn = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      // The surface point seen through this pixel (perspective-correct barycentrics).
      const float* b = raster.barycentrics() + 3 * p;
      double P[3];
      for (int d = 0; d < 3; ++d) P[d] = b[0] * A[d] + b[1] * B[d] + b[2] * C[d];
      const double r = std::sqrt(P[0] * P[0] + P[1] * P[1] + P[2] * P[2]);
      const double cosang = nn > 0 && r > 0 ? std::fabs(n[0] * P[0] + n[1] * P[1] + n[2] * P[2]) / (nn * r) : 0;
      blend(frame->data() + p * 3, color, float(ambient + (1 - ambient) * cosang), alpha);
    }
  return Status::Ok();
}

void draw_line(ImageU8* frame, double x0, double y0, double x1, double y1, Rgb color, double thickness) {
  if (!(std::isfinite(x0) && std::isfinite(y0) && std::isfinite(x1) && std::isfinite(y1))) return;
  const int W = frame->width(), H = frame->height(), C = frame->channels();
  if (C < 3) return;
  const double r = 0.5 * thickness;
  const int xa = std::max(0, int(std::floor(std::min(x0, x1) - r))), xb = std::min(W - 1, int(std::ceil(std::max(x0, x1) + r)));
  const int ya = std::max(0, int(std::floor(std::min(y0, y1) - r))), yb = std::min(H - 1, int(std::ceil(std::max(y0, y1) + r)));
  const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
  for (int y = ya; y <= yb; ++y)
    for (int x = xa; x <= xb; ++x) {
      const double px = x + 0.5 - x0, py = y + 0.5 - y0;
      double t = len2 > 0 ? (px * dx + py * dy) / len2 : 0;
      t = std::min(1.0, std::max(0.0, t));
      const double ex = px - t * dx, ey = py - t * dy;
      if (ex * ex + ey * ey >= r * r) continue;
      uint8_t* o = &frame->at(x, y, 0);
      o[0] = color.r;
      o[1] = color.g;
      o[2] = color.b;
    }
}

void draw_point(ImageU8* frame, double x, double y, double radius, Rgb color) {
  draw_line(frame, x, y, x, y, color, 2 * radius);
}

void draw_skeleton(ImageU8* frame, const double* points, int num_points, const int* pairs, int num_pairs, Rgb line,
                   Rgb joint, double thickness) {
  for (int i = 0; i < num_pairs; ++i) {
    const int a = pairs[2 * i], b = pairs[2 * i + 1];
    if (a < 0 || b < 0 || a >= num_points || b >= num_points) continue;
    draw_line(frame, points[2 * a], points[2 * a + 1], points[2 * b], points[2 * b + 1], line, thickness);
  }
  for (int i = 0; i < num_points; ++i) draw_point(frame, points[2 * i], points[2 * i + 1], thickness, joint);
}

namespace {

// 3 x 5 glyphs of 0-9, one row per 3-bit value (bit 2 = left column).
constexpr uint8_t kDigits[10][5] = {{7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7},
                                    {5, 5, 7, 1, 1}, {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1},
                                    {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7}};

void fill_rect(ImageU8* f, int x0, int y0, int x1, int y1, Rgb c) {
  x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, f->width()), y1 = std::min(y1, f->height());
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      uint8_t* px = f->row(y) + 3 * x;
      px[0] = c.r, px[1] = c.g, px[2] = c.b;
    }
}

}  // namespace

void draw_number(ImageU8* frame, int x, int y, int value, int scale, Rgb color) {
  if (value < 0 || scale < 1 || frame->channels() != 3) return;
  char d[12];
  int n = 0;
  do {
    d[n++] = char(value % 10);
    value /= 10;
  } while (value > 0 && n < 11);
  const int cell = scale, w = (4 * n - 1) * cell, h = 5 * cell;
  fill_rect(frame, x - cell, y - cell, x + w + cell, y + h + cell, Rgb{0, 0, 0});
  for (int i = 0; i < n; ++i) {
    const uint8_t* g = kDigits[int(d[n - 1 - i])];
    for (int r = 0; r < 5; ++r)
      for (int c = 0; c < 3; ++c)
        if (g[r] & (4 >> c)) {
          const int px = x + (4 * i + c) * cell, py = y + r * cell;
          fill_rect(frame, px, py, px + cell, py + cell, color);
        }
  }
}

Rgb person_color(int id) {
  static const Rgb kPalette[8] = {{90, 170, 255}, {255, 120, 60},  {90, 220, 110}, {230, 90, 220},
                                  {250, 220, 60}, {60, 220, 220},  {255, 90, 110}, {170, 130, 255}};
  return kPalette[(id < 0 ? 0 : id) % 8];
}

}  // namespace render
}  // namespace mtc
