// render/raster.h — software triangle rasterizer (z-buffer, top-left fill rule,
// perspective-correct barycentrics) on plain arrays, independent of the body model.
//
// Frames and units:
//   - Mesh vertices: camera frame, metres, x right, y down, z forward (core/camera.h). Vertices
//     with z <= near_z are "behind" the camera; a triangle touching one is skipped (no clipping;
//     the body is always in front of the camera in mtc).
//   - Image: pixels, x right, y down, origin at the top-left corner of the top-left pixel; pixel
//     (i, j) is sampled at its centre (i + 0.5, j + 0.5) (core/image.h).
//   - Depth: camera z in metres (not 1/z); +inf where no triangle covers the pixel.
//
// Coverage rule: projected vertices are snapped to 1/kSubpixel px and the edge functions are
// evaluated exactly in 64-bit integers. A pixel centre strictly inside a triangle is covered; one
// exactly on an edge is covered only if that edge is a top edge (horizontal, triangle below it)
// or a left edge (triangle to its right) — the D3D/OpenGL top-left rule. Hence two triangles
// sharing an edge cover every pixel centre along it exactly once, and a mesh without holes
// covers every pixel of its silhouette exactly once.
//
// Depth test: a fragment replaces the stored one when its depth is strictly smaller; ties keep
// the earlier triangle (lower index), so output is deterministic. Both windings are drawn
// unless cull_back_faces is set (back = clockwise on screen in y-down pixels as seen by the
// camera, i.e. the triangle normal (v1-v0)x(v2-v0) points away from the camera; decided from the
// sign of the snapped screen-space area, so edge-on triangles are dropped too). On a closed mesh
// seen from outside the nearest surface along every pixel ray is a front face, so culling changes
// (almost) no pixel and halves the triangles drawn (stage 3 culls; docs/track.md).
//
// Barycentrics: for a covered pixel of triangle t = (i0, i1, i2) the outputs b0, b1, b2 satisfy
// X = b0 X0 + b1 X1 + b2 X2 for the 3D surface point X seen through the pixel centre
// (perspective-correct: screen-space weights l_k divided by z_k and renormalised), and the
// depth is z = 1 / sum_k(l_k / z_k).
//
// Vertex visibility: vertex n is visible when it projects inside the image, z > near_z, and its
// depth is <= the z-buffer at its pixel + (depth_epsilon_abs + depth_epsilon_rel * z). A vertex
// whose pixel no triangle covers is visible (nothing occludes it).
//
// Buffers are sized once by init(max_width, max_height, max_vertices); rasterize() allocates
// nothing and refuses sizes over the plan with a Status naming needed vs available.
//
// Viewport: the per-pixel buffers (ids, barycentrics, depth) cover viewport() = x0, y0, width,
// height in image pixels, row-major with stride viewport().width: pixel (x, y) is element
// (y - y0) * width + (x - x0). Planned with mesh_viewport = false it is the whole image. With
// mesh_viewport = true each rasterize() sets it to the pixels whose centres lie in the bounding
// box of the mesh's projected front vertices (clipped to the image; every covered pixel is inside
// it), and the buffers live on core/zero_pages.h pages, so only the largest viewport of a run
// becomes resident: the cost follows the person's region, not the frame. Pixels outside the
// viewport are uncovered (id -1, depth +inf). Both plans give the same values at every pixel.
#pragma once
#include <cstdint>
#include <limits>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "core/zero_pages.h"

namespace mtc {
namespace render {

constexpr int kSubpixelBits = 8;
constexpr int kSubpixel = 1 << kSubpixelBits;  // snapping grid: 1/256 px

// A triangle mesh as plain arrays (no ownership).
struct MeshView {
  const double* vertices = nullptr;  // num_vertices x 3, camera frame, metres
  int num_vertices = 0;
  const int32_t* triangles = nullptr;  // num_triangles x 3 vertex indices
  int num_triangles = 0;
};

struct RasterOptions {
  double near_z = 1e-3;             // metres
  bool cull_back_faces = false;
  double depth_epsilon_abs = 2e-3;  // metres, for the vertex visibility test
  double depth_epsilon_rel = 1e-3;  // fraction of the vertex depth
  // Only the z-buffer: depth(), num_covered() and covered_bounds() as in a full rasterization (the
  // same values), but triangle_ids() stays -1, barycentrics() 0 and vertex_visible() 0 (stage 3's
  // T_i needs the depth alone: its texels come from the atlas's own triangle table, Eq. 3.12).
  bool depth_only = false;
};

class Rasterizer {
 public:
  // Plans every buffer; the only allocating call. DEPTH_ONLY: only the z-buffer is planned
  // (4 B per pixel instead of 20): every rasterize() must then be RasterOptions::depth_only,
  // and triangle_ids() / barycentrics() are nullptr.
  // MESH_VIEWPORT: buffers for the mesh's viewport (header comment).
  Status init(int max_width, int max_height, int max_vertices, bool depth_only = false, bool mesh_viewport = false);

  // Rasterizes MESH seen by CAM (cam.width x cam.height pixels) into the buffers below. POOL
  // (optional; not from inside one of its own tasks) draws kPoolBands bands of rows in parallel,
  // and also splits the buffer reset + vertex projection and the per-vertex visibility pass into
  // two fixed tasks each (halves of the rows / vertices); the output is the same with or without it.
  Status rasterize(const PinholeCamera& cam, const MeshView& mesh, const RasterOptions& opt = RasterOptions(),
                   ThreadPool* pool = nullptr);

  int width() const { return width_; }
  int height() const { return height_; }
  // The pixels the buffers below hold (header comment, "Viewport"): image pixels
  // [x0, x0 + width) x [y0, y0 + height), row-major with stride width.
  struct Viewport {
    int x0 = 0, y0 = 0, width = 0, height = 0;
    bool contains(int x, int y) const { return unsigned(x - x0) < unsigned(width) && unsigned(y - y0) < unsigned(height); }
    size_t index(int x, int y) const { return size_t(y - y0) * size_t(width) + size_t(x - x0); }
  };
  const Viewport& viewport() const { return vp_; }
  // Per viewport pixel: triangle index or -1.
  const int32_t* triangle_ids() const { return tri_id_.empty() ? nullptr : tri_id_.data(); }
  // Per viewport pixel: 3 floats b0, b1, b2 (perspective-correct), zeros where uncovered.
  const float* barycentrics() const { return bary_.empty() ? nullptr : bary_.data(); }
  // Per viewport pixel: depth z in metres, +inf where uncovered.
  const float* depth() const { return depth_.data(); }
  // Depth at image pixel (x, y) (inside the image): +inf outside the viewport.
  float depth_at(int x, int y) const {
    return vp_.contains(x, y) ? depth_[vp_.index(x, y)] : std::numeric_limits<float>::infinity();
  }
  // Per vertex: 1 when visible (rule in the header comment), else 0.
  const uint8_t* vertex_visible() const { return visible_.data(); }
  // Per vertex: projected pixel position (u, v); meaningless where z <= near_z.
  const double* vertex_pixels() const { return proj_.data(); }
  int num_covered() const { return covered_; }
  // Pixel rectangle [x0, x1) x [y0, y1) holding every covered pixel of the last rasterize() (a
  // superset: the clipped bounding boxes of the drawn triangles); empty (x0 >= x1) when none.
  void covered_bounds(int* x0, int* y0, int* x1, int* y1) const {
    *x0 = bx0_, *y0 = by0_, *x1 = bx1_, *y1 = by1_;
  }

 private:
  static constexpr int kPoolBands = 2;
  // Rows [y0, y1) of one drawing task and what it drew there.
  struct Band {
    int y0 = 0, y1 = 0, covered = 0, bx0 = 0, by0 = 0, bx1 = 0, by1 = 0;
  };
  template <bool kDepthOnly>
  __attribute__((always_inline)) inline void draw_triangle(int t, const int32_t* tri, bool cull_back_faces, Band* band);
  template <bool kDepthOnly>
  void fill_triangle(int t, const int32_t* tri, int64_t area, int x0, int x1, int y0, int y1, Band* band);

  int max_w_ = 0, max_h_ = 0, max_v_ = 0;
  bool depth_only_plan_ = false;  // init(..., depth_only): no tri_id_ / bary_
  bool mesh_viewport_ = false;    // init(..., mesh_viewport): vp_ follows the mesh
  Viewport vp_;
  int width_ = 0, height_ = 0, covered_ = 0;
  // Written region of the last rasterize() (see covered_bounds), so the next one clears only it;
  // clear_w_ = the width it was recorded at (0: the buffers are clean).
  int bx0_ = 0, by0_ = 0, bx1_ = 0, by1_ = 0, clear_w_ = 0;
  bool ids_clean_ = true;  // tri_id_ all -1 and bary_ all 0 (true after init and after depth-only passes)
  ZeroPages<int32_t> tri_id_;
  ZeroPages<float> bary_;
  ZeroPages<float> depth_;
  std::vector<uint8_t> visible_;
  std::vector<double> proj_;     // 2 per vertex
  std::vector<int64_t> fixed_;   // 2 per vertex, snapped projections
  std::vector<uint8_t> front_;   // 1 per vertex: z > near
  // 1 per vertex with front_: bit 0 / 1 left of the first / right of the last pixel-centre column,
  // bit 2 / 3 above the first / below the last pixel-centre row (snapped). A triangle whose three
  // vertices share a bit covers no pixel centre (its centre range on that axis is empty).
  std::vector<uint8_t> outcode_;
  const double* verts_ = nullptr;  // the mesh of the rasterize() in progress
};

// Rasterizes a 2D triangle (pixel coordinates, no depth) into a per-pixel triangle id and
// affine barycentrics buffer (width x height, 3 floats per pixel), using the same fill rule.
// Pixels already covered are overwritten (later triangles win). Used for UV-atlas coverage.
// BARY may be null (the ids alone).
void rasterize_2d(const double p0[2], const double p1[2], const double p2[2], int32_t tri_index, int width,
                  int height, int32_t* ids, float* bary);
// The barycentrics rasterize_2d writes at pixel (px, py) for this triangle, by the same
// arithmetic (the same floats), without its coverage test: a caller that keeps only the ids
// recomputes a covered pixel's weights from its triangle (zeros for a degenerate triangle, which
// covers nothing).
void barycentrics_2d(const double p0[2], const double p1[2], const double p2[2], int px, int py, float bary[3]);

}  // namespace render
}  // namespace mtc
