// render/texture.cpp — see texture.h.
#include "render/texture.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace render {
namespace {

template <class T>
void bilinear(const ImageT<T>& img, double x, double y, float* out) {
  const int w = img.width(), h = img.height(), c = img.channels();
  double fx = x - 0.5, fy = y - 0.5;
  if (fx < 0) fx = 0;
  if (fy < 0) fy = 0;
  if (fx > w - 1) fx = w - 1;
  if (fy > h - 1) fy = h - 1;
  int x0 = int(fx), y0 = int(fy);
  if (x0 > w - 2) x0 = w > 1 ? w - 2 : 0;
  if (y0 > h - 2) y0 = h > 1 ? h - 2 : 0;
  const int x1 = w > 1 ? x0 + 1 : x0, y1 = h > 1 ? y0 + 1 : y0;
  const double ax = fx - x0, ay = fy - y0;
  const T* r0 = img.row(y0);
  const T* r1 = img.row(y1);
  for (int k = 0; k < c; ++k) {
    const double top = (1 - ax) * r0[x0 * c + k] + ax * r0[x1 * c + k];
    const double bot = (1 - ax) * r1[x0 * c + k] + ax * r1[x1 * c + k];
    out[k] = float((1 - ay) * top + ay * bot);
  }
}

}  // namespace

void sample_bilinear(const ImageF& img, double x, double y, float* out) { bilinear(img, x, y, out); }
void sample_bilinear(const ImageU8& img, double x, double y, float* out) { bilinear(img, x, y, out); }

bool sample_atlas(const TextureAtlas& atlas, double u, double v, float* out) {
  const int w = atlas.color.width(), h = atlas.color.height(), c = atlas.color.channels();
  const double fx = u * w - 0.5, fy = v * h - 0.5;
  const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
  const double ax = fx - x0, ay = fy - y0;
  double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  double wsum = 0;
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int x = x0 + dx, y = y0 + dy;
      if (x < 0 || y < 0 || x >= w || y >= h || !atlas.valid.at(x, y)) continue;
      const double wt = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      if (wt <= 0) continue;
      const float* px = &atlas.color.at(x, y, 0);
      for (int k = 0; k < c && k < 8; ++k) acc[k] += wt * px[k];
      wsum += wt;
    }
  if (wsum < 1e-6) return false;
  for (int k = 0; k < c && k < 8; ++k) out[k] = float(acc[k] / wsum);
  return true;
}

namespace {
constexpr int kBandRows = 16;  // rows per task
template <class F>
void run_bands(ThreadPool* pool, int rows, F&& f) {
  const int bands = (rows + kBandRows - 1) / kBandRows;
  auto task = [&](int b) { f(b, b * kBandRows, std::min(rows, (b + 1) * kBandRows)); };
  if (pool)
    pool->parallel_for(bands, task);
  else
    for (int b = 0; b < bands; ++b) task(b);
}
}  // namespace

Status TextureMapper::init(int atlas_width, int atlas_height, int channels, int num_triangles,
                           const int32_t* triangles, int num_vertices, const UvView& uv, ThreadPool* pool) {
  MTC_TRY(check_image_size("texture atlas", atlas_width, atlas_height));
  if (channels < 1 || channels > 8) return Status::Errorf("texture atlas: %d channels, expected 1..8", channels);
  if (num_triangles < 0 || (num_triangles > 0 && (!triangles || !uv.uvs)))
    return Status::Error("texture atlas: triangles or uvs missing");
  aw_ = atlas_width;
  ah_ = atlas_height;
  pool_ = pool;
  band_count_.assign(size_t((atlas_height + kBandRows - 1) / kBandRows), 0);
  channels_ = channels;
  num_tris_ = num_triangles;
  tris_.assign(triangles, triangles + size_t(num_triangles) * 3);
  corner_uv_.assign(size_t(num_triangles) * 6, 0.f);
  for (int t = 0; t < num_triangles; ++t)
    for (int k = 0; k < 3; ++k) {
      const int vi = triangles[3 * t + k];
      if (vi < 0 || vi >= num_vertices)
        return Status::Errorf("texture atlas: triangle %d refers to vertex %d of %d", t, vi, num_vertices);
      const int ui = uv.uv_triangles ? uv.uv_triangles[3 * t + k] : vi;
      if (ui < 0 || ui >= uv.num_uvs)
        return Status::Errorf("texture atlas: triangle %d corner %d refers to uv %d of %d", t, k, ui, uv.num_uvs);
      corner_uv_[6 * t + 2 * k] = uv.uvs[2 * ui];
      corner_uv_[6 * t + 2 * k + 1] = uv.uvs[2 * ui + 1];
    }
  const size_t nt = size_t(aw_) * ah_;
  texel_tri_.assign(nt, -1);
  texel_bary_.assign(nt * 3, 0.f);
  for (int t = 0; t < num_triangles; ++t) {
    double p[3][2];
    for (int k = 0; k < 3; ++k) {
      p[k][0] = corner_uv_[6 * t + 2 * k] * double(aw_);
      p[k][1] = corner_uv_[6 * t + 2 * k + 1] * double(ah_);
    }
    rasterize_2d(p[0], p[1], p[2], t, aw_, ah_, texel_tri_.data(), texel_bary_.data());
  }
  return Status::Ok();
}

void TextureMapper::make_atlas(TextureAtlas* atlas) const {
  atlas->color.reset(aw_, ah_, channels_);
  atlas->valid.reset(aw_, ah_, 1);
  std::fill(atlas->color.data(), atlas->color.data() + atlas->color.size(), 0.f);
  std::fill(atlas->valid.data(), atlas->valid.data() + atlas->valid.size(), uint8_t(0));
  atlas->num_valid = 0;
}

void TextureMapper::corner_uv(int tri, int corner, double uv[2]) const {
  uv[0] = corner_uv_[6 * tri + 2 * corner];
  uv[1] = corner_uv_[6 * tri + 2 * corner + 1];
}

Status TextureMapper::check_extract(const ImageU8& image, const MeshView& mesh, const Rasterizer& raster,
                                    const TextureAtlas* out) const {
  if (image.channels() != channels_)
    return Status::Errorf("texture extraction: image has %d channels, atlas %d", image.channels(), channels_);
  if (image.width() != raster.width() || image.height() != raster.height())
    return Status::Errorf("texture extraction: image %dx%d but raster %dx%d", image.width(), image.height(),
                          raster.width(), raster.height());
  if (mesh.num_triangles != num_tris_)
    return Status::Errorf("texture extraction: mesh has %d triangles, atlas planned for %d", mesh.num_triangles,
                          num_tris_);
  if (out->color.width() != aw_ || out->color.height() != ah_ || out->color.channels() != channels_)
    return Status::Error("texture extraction: atlas not made by make_atlas()");
  return Status::Ok();
}

// Eq. 3.12 at one texel: its surface point X (affine barycentrics of its UV triangle applied to the
// camera-frame vertices), visible when in front, inside the image and within the depth epsilon of
// the z-buffer at its pixel; then the bilinear colour of IMAGE at its projection.
bool TextureMapper::extract_texel(size_t q, const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                                  const float* depth, const RasterOptions& opt, float* col) const {
  const int t = texel_tri_[q];
  if (t < 0) return false;
  const int W = image.width(), H = image.height();
  const float* b = &texel_bary_[3 * q];
  double X[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    const double* V = mesh.vertices + 3 * tris_[3 * t + k];
    for (int d = 0; d < 3; ++d) X[d] += b[k] * V[d];
  }
  if (!(X[2] > opt.near_z)) return false;
  double uv[2];
  cam.project(X, uv);
  if (!(uv[0] >= 0 && uv[1] >= 0 && uv[0] < W && uv[1] < H)) return false;
  const size_t p = size_t(std::min(int(uv[1]), H - 1)) * W + std::min(int(uv[0]), W - 1);
  if (!(X[2] <= depth[p] + opt.depth_epsilon_abs + opt.depth_epsilon_rel * X[2])) return false;
  sample_bilinear(image, uv[0], uv[1], col);
  return true;
}

// Eq. 3.12
Status TextureMapper::extract(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                              const Rasterizer& raster, TextureAtlas* out, const RasterOptions& opt) const {
  MTC_TRY(check_extract(image, mesh, raster, out));
  const float* depth = raster.depth();
  run_bands(pool_, ah_, [&](int band, int ty0, int ty1) {
    int nvalid = 0;
    for (size_t q = size_t(ty0) * aw_; q < size_t(ty1) * aw_; ++q) {
      const bool ok = extract_texel(q, image, cam, mesh, depth, opt, out->color.data() + q * channels_);
      out->valid.data()[q] = ok ? 1 : 0;
      nvalid += ok;
    }
    band_count_[band] = nvalid;
  });
  int nvalid = 0;
  for (int c : band_count_) nvalid += c;
  out->num_valid = nvalid;
  return Status::Ok();
}

Status TextureMapper::extract_needed(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                                     const Rasterizer& raster, uint8_t* need, TextureAtlas* out,
                                     const RasterOptions& opt) const {
  MTC_TRY(check_extract(image, mesh, raster, out));
  const float* depth = raster.depth();
  run_bands(pool_, ah_, [&](int band, int ty0, int ty1) {
    int nvalid = 0;
    for (size_t q = size_t(ty0) * aw_; q < size_t(ty1) * aw_; ++q) {
      if (need[q] != 1) continue;
      need[q] = 2;
      const bool ok = extract_texel(q, image, cam, mesh, depth, opt, out->color.data() + q * channels_);
      out->valid.data()[q] = ok ? 1 : 0;
      nvalid += ok;
    }
    band_count_[band] = nvalid;
  });
  for (int c : band_count_) out->num_valid += c;
  return Status::Ok();
}

void TextureMapper::mark_needed(const Rasterizer& raster, uint8_t* need) const {
  int bx0, by0, bx1, by1;
  raster.covered_bounds(&bx0, &by0, &bx1, &by1);
  const int W = raster.width();
  for (int y = by0; y < by1; ++y)
    for (int x = bx0; x < bx1; ++x) {
      double uv[2];
      if (!pixel_uv(raster, size_t(y) * W + x, uv)) continue;
      // The texels sample_atlas reads at (u, v).
      const double fx = uv[0] * aw_ - 0.5, fy = uv[1] * ah_ - 0.5;
      const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const int tx = x0 + dx, ty = y0 + dy;
          if (tx < 0 || ty < 0 || tx >= aw_ || ty >= ah_) continue;
          uint8_t& n = need[size_t(ty) * aw_ + tx];
          if (n == 0) n = 1;
        }
    }
}

bool TextureMapper::pixel_uv(const Rasterizer& raster, size_t p, double uv[2]) const {
  const int t = raster.triangle_ids()[p];
  if (t < 0 || t >= num_tris_) return false;
  const float* b = raster.barycentrics() + 3 * p;
  uv[0] = uv[1] = 0;
  for (int k = 0; k < 3; ++k) {
    double c[2];
    corner_uv(t, k, c);
    uv[0] += b[k] * c[0];
    uv[1] += b[k] * c[1];
  }
  return true;
}

// Eq. 3.13
Status TextureMapper::render(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8* background,
                             ImageU8* out, ImageU8* mask) const {
  const int W = raster.width(), H = raster.height(), C = atlas.color.channels();
  if (background && (background->width() != W || background->height() != H || background->channels() != C))
    return Status::Errorf("synthetic image: background is %dx%dx%d, expected %dx%dx%d", background->width(),
                          background->height(), background->channels(), W, H, C);
  out->reset(W, H, C);
  if (mask) mask->reset(W, H, 1);
  // Outside the raster's covered rectangle every pixel is background (or 0): copy it whole, then
  // texture the rectangle only.
  if (background)
    std::copy(background->data(), background->data() + size_t(W) * H * C, out->data());
  else
    std::fill(out->data(), out->data() + size_t(W) * H * C, uint8_t(0));
  if (mask) std::fill(mask->data(), mask->data() + size_t(W) * H, uint8_t(0));
  int bx0, by0, bx1, by1;
  raster.covered_bounds(&bx0, &by0, &bx1, &by1);
  if (bx0 >= bx1 || by0 >= by1) return Status::Ok();
  run_bands(pool_, by1 - by0, [&](int, int r0, int r1) {
    for (int y = by0 + r0; y < by0 + r1; ++y)
      for (int x = bx0; x < bx1; ++x) {
        const size_t p = size_t(y) * W + x;
        uint8_t* o = out->data() + p * C;
        double uv[2];
        float col[8];
        const bool hit = pixel_uv(raster, p, uv) && sample_atlas(atlas, uv[0], uv[1], col);
        if (hit) {
          for (int k = 0; k < C; ++k) {
            const float v = std::round(col[k]);
            o[k] = uint8_t(v < 0 ? 0 : v > 255 ? 255 : v);
          }
        } else {
          for (int k = 0; k < C; ++k) o[k] = background ? background->data()[p * C + k] : 0;
        }
        if (mask) mask->data()[p] = hit ? 1 : 0;
      }
  });
  return Status::Ok();
}

}  // namespace render
}  // namespace mtc
