// render/texture.h — UV-atlas textures: bilinear sampling, texture extraction T(I, M)
// (Eq. 3.12) and the synthetic image R(M, T) (Eq. 3.13) of stage 3 (paper Sec. 3.4).
//
// Frames and units:
//   - UV: u right, v down, (0, 0) the top-left corner of the atlas and (1, 1) its bottom-right
//     corner; texel (i, j) has its centre at ((i + 0.5) / W, (j + 0.5) / H). A model whose UVs
//     have v up (OpenGL) passes 1 - v.
//   - Images: RGB8 (3 channels) or grey (1 channel), pixels as in core/image.h; the atlas holds
//     float colours in the image's 0..255 scale plus a per-texel validity mask.
//   - Mesh vertices: camera frame metres (render/raster.h).
//
// UVs are given per triangle corner (uv_triangles indexes uvs), so seams are allowed; when
// uv_triangles is null, uvs are per vertex and the mesh triangles index them.
#pragma once
#include <cstdint>
#include <vector>

#include "core/image.h"
#include "core/thread_pool.h"
#include "render/raster.h"

namespace mtc {
namespace render {

struct UvView {
  const float* uvs = nullptr;  // num_uvs x 2
  int num_uvs = 0;
  const int32_t* uv_triangles = nullptr;  // num_triangles x 3 indices into uvs, or null
};

struct TextureAtlas {
  ImageF color;   // W x H x C (C = channels of the source image), 0..255
  ImageU8 valid;  // W x H x 1: 1 where the texel was seen in the source image
  int num_valid = 0;
};

// Bilinear sample of a C-channel float image at pixel position (x, y) in core/image.h pixel
// coordinates (centre of pixel i at i + 0.5), edge-clamped. Writes C floats.
void sample_bilinear(const ImageF& img, double x, double y, float* out);
void sample_bilinear(const ImageU8& img, double x, double y, float* out);
// Atlas lookup at (u, v) using only valid texels (weights renormalised); false when none of the
// four neighbours is valid.
bool sample_atlas(const TextureAtlas& atlas, double u, double v, float* out);

class TextureMapper {
 public:
  // Precomputes, for every texel centre, the UV triangle containing it (its affine barycentrics
  // are recomputed from the triangle where a texel is extracted: render::barycentrics_2d, the
  // same floats, 12 B per texel not stored). The only allocating call; num_triangles is the mesh's triangle count.
  // POOL (optional) splits extract() and render() into fixed row bands (output identical for
  // any thread count).
  Status init(int atlas_width, int atlas_height, int channels, int num_triangles, const int32_t* triangles,
              int num_vertices, const UvView& uv, ThreadPool* pool = nullptr);

  // MESH in extract() and extract_needed(): the triangles given to init() (the same indices),
  // posed; its triangles are read from it (the mapper keeps no copy).
  // Eq. 3.12, T_i = T(I_i, M(Psi_i)): every texel whose surface point is visible in IMAGE
  // (depth within the raster's epsilon of the z-buffer of RASTER, which must hold MESH rasterized
  // with CAM) takes the bilinear colour of IMAGE at its projection; others are marked invalid.
  Status extract(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh, const Rasterizer& raster,
                 TextureAtlas* out, const RasterOptions& opt = RasterOptions()) const;

  // extract() restricted to the texels a later render() will read (stage 3 needs T_i only where
  // R(M_{i+1}, T_i) samples it): NEED is atlas-sized, one byte per texel, 0 = not needed, 1 =
  // needed (mark_needed), 2 = already extracted into OUT; texels at 1 are extracted (valid or not)
  // and set to 2, others are left untouched in OUT. out->num_valid grows by the new valid texels.
  // The caller clears OUT's valid mask (and NEED) when the source image changes.
  Status extract_needed(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh, const Rasterizer& raster,
                        uint8_t* need, TextureAtlas* out, const RasterOptions& opt = RasterOptions()) const;
  // Sets NEED to 1 (where it is 0) at the texels render(RASTER, ...) reads: the four bilinear
  // neighbours of every covered pixel's UV. POOL (optional; not from inside one of its tasks)
  // marks 4 fixed bands of the covered rows in parallel; NEED ends the same with or without.
  void mark_needed(const Rasterizer& raster, uint8_t* need, ThreadPool* pool = nullptr) const;

  // Eq. 3.13, R(M_{i+1}, T_i): colours every pixel RASTER covers with the atlas colour at the
  // pixel's perspective-correct UV; other pixels (and pixels whose texels are all invalid) copy
  // BACKGROUND (same size and channels as the atlas) or are 0 when it is null. MASK (optional,
  // 1 channel) gets 1 where the texture was used.
  Status render(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8* background, ImageU8* out,
                ImageU8* mask) const;

  // render() into an OUT that already holds an earlier render() over the same BACKGROUND whose
  // raster's covered_bounds were PREV_BOUNDS (x0, y0, x1, y1): outside that rectangle OUT already
  // equals BACKGROUND, so only the rectangle is reset to it before texturing. The result is
  // byte-identical to render(raster, atlas, &background, out, nullptr) (stage 3's later rounds:
  // one full-frame copy per frame instead of one per round).
  Status render_again(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8& background,
                      const int prev_bounds[4], ImageU8* out) const;

  // The UV of the surface point seen at raster element P (of its viewport; false if uncovered).
  bool pixel_uv(const Rasterizer& raster, size_t p, double uv[2]) const;

  // The lane versions of the RGB texel, lookup and rounding paths (SSE2 on x86-64, NEON on
  // AArch64 at the run-time level neon) on (the default) or off (the plain C++). Both give the
  // same bytes; tests compare them.
  void use_lanes(bool on) { lanes_ = on; }

  // Allocates an atlas of this mapper's size (start-up): every texel 0 and invalid.
  void make_atlas(TextureAtlas* atlas) const;

  int atlas_width() const { return aw_; }
  int atlas_height() const { return ah_; }

 private:
  Status check_extract(const ImageU8& image, const MeshView& mesh, const Rasterizer& raster,
                       const TextureAtlas* out) const;
  // C: channels known at compile time (3), or 0 for channels_ (texture.cpp's extract_texel does
  // one texel).
  template <int C>
  Status extract_rows(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh, const Rasterizer& raster,
                      uint8_t* need, TextureAtlas* out, const RasterOptions& opt) const;
  template <int C>
  void render_rows(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8* background, ImageU8* out,
                   ImageU8* mask, const int* restore = nullptr) const;
  // UV of triangle T's surface point with barycentrics B (corner UVs weighted in corner order).
  void uv_at(int t, const float* b, double uv[2]) const { corner_uv(corner_uv_.data(), t, b, uv); }
  // The same from CORNER_UVS (num_tris x 3 x 2), for loops that keep the pointer in a local.
  static void corner_uv(const float* corner_uvs, int t, const float* b, double uv[2]) {
    const float* c = corner_uvs + 6 * size_t(t);
    uv[0] = b[0] * double(c[0]);
    uv[1] = b[0] * double(c[1]);
    uv[0] += b[1] * double(c[2]);
    uv[1] += b[1] * double(c[3]);
    uv[0] += b[2] * double(c[4]);
    uv[1] += b[2] * double(c[5]);
  }
  int aw_ = 0, ah_ = 0, channels_ = 0, num_tris_ = 0;
  std::vector<float> corner_uv_;  // num_tris x 3 x 2
  // Per texel, its UV triangle: + 1 in 2 B (0: none) when the mesh has under 65535 triangles,
  // else in texel_tri_ (-1: none).
  std::vector<uint16_t> texel_tri16_;
  std::vector<int32_t> texel_tri_;
  ThreadPool* pool_ = nullptr;
  bool lanes_ = true;  // use_lanes
  mutable std::vector<int> band_count_;  // valid texels per band of extract()
};

}  // namespace render
}  // namespace mtc
