// render/texture.cpp — see texture.h.
#include "render/texture.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__aarch64__)
#include <arm_neon.h>

#include "core/cpu.h"
#define MTC_TEXTURE_NEON 1
#endif

namespace mtc {
namespace render {
namespace {

// std::floor / std::round without a libm call (mtc is built for baseline x86-64, no SSE4.1
// roundsd): the same results for the finite, int-range values used here.
inline int floor_int(double x) {
  const int i = int(x);
  return x < double(i) ? i - 1 : i;
}
// round-half-away-from-zero of V, clamped to 0..255 (as std::round then the clamp).
inline uint8_t round_u8(float v) {
  if (!(v > 0)) return 0;
  if (v >= 255) return 255;
  const int i = int(v);
  return uint8_t(v - float(i) >= 0.5f ? i + 1 : i);
}

// The RGB paths below have a lane version: SSE2 on x86-64 (its baseline, always used) and NEON on
// AArch64 (used at the run-time level neon, core/cpu.h; MTC_SIMD=scalar runs the plain C++). Each
// lane version does the plain version's operations in the same order with the same roundings,
// so both give the same bytes (on ARM this file is compiled without fused multiply-add
// contraction, mk/cross.mk). KLANES selects the lane version where there is one.
#if defined(__SSE2__)
inline bool texture_lanes() { return true; }
#elif defined(MTC_TEXTURE_NEON)
inline bool texture_lanes() {
  static const bool neon = simd_level() == SimdLevel::Neon;
  return neon;
}
#else
inline bool texture_lanes() { return false; }
#endif

// round_u8 of V[0..2] into O[0..2]. In lanes the three at once: clamping to [0, 255] first (SSE2
// maxps and NEON fmaxnm give 0 for NaN, as round_u8's !(v > 0)) leaves round_u8's result
// unchanged, then the same truncation, fraction test and increment per lane.
template <bool kLanes>
inline void round3_u8(const float* v, uint8_t* o) {
#if defined(__SSE2__)
  if (kLanes) {
    const __m128 x = _mm_min_ps(_mm_max_ps(_mm_setr_ps(v[0], v[1], v[2], 0.f), _mm_setzero_ps()), _mm_set1_ps(255.f));
    const __m128i i = _mm_cvttps_epi32(x);
    const __m128 up = _mm_cmpge_ps(_mm_sub_ps(x, _mm_cvtepi32_ps(i)), _mm_set1_ps(0.5f));
    const __m128i r = _mm_sub_epi32(i, _mm_castps_si128(up));  // + 1 where the fraction is >= 0.5
    const __m128i b = _mm_packus_epi16(_mm_packs_epi32(r, r), _mm_setzero_si128());
    const uint32_t bytes = uint32_t(_mm_cvtsi128_si32(b));
    o[0] = uint8_t(bytes), o[1] = uint8_t(bytes >> 8), o[2] = uint8_t(bytes >> 16);
    return;
  }
#elif defined(MTC_TEXTURE_NEON)
  if (kLanes) {
    const float32x4_t in = {v[0], v[1], v[2], 0.f};
    const float32x4_t x = vminq_f32(vmaxnmq_f32(in, vdupq_n_f32(0.f)), vdupq_n_f32(255.f));
    const int32x4_t i = vcvtq_s32_f32(x);  // towards zero
    const uint32x4_t up = vcgeq_f32(vsubq_f32(x, vcvtq_f32_s32(i)), vdupq_n_f32(0.5f));
    const int32x4_t r = vsubq_s32(i, vreinterpretq_s32_u32(up));  // + 1 where the fraction is >= 0.5
    o[0] = uint8_t(vgetq_lane_s32(r, 0)), o[1] = uint8_t(vgetq_lane_s32(r, 1)), o[2] = uint8_t(vgetq_lane_s32(r, 2));
    return;
  }
#endif
  for (int k = 0; k < 3; ++k) o[k] = round_u8(v[k]);
}

// C > 0: the channel count known at compile time (the stage-3 RGB path); C = 0: img.channels().
template <int C, class T>
void bilinear(const ImageT<T>& img, double x, double y, float* out) {
  const int w = img.width(), h = img.height(), c = C > 0 ? C : img.channels();
  double fx = x - 0.5, fy = y - 0.5;
  int x0, y0, x1, y1;
  if (fx >= 0 && fy >= 0 && fx < w - 1 && fy < h - 1) {
    // Interior (w, h > 1 then): the clamps below would change nothing, so they are skipped.
    x0 = int(fx), y0 = int(fy), x1 = x0 + 1, y1 = y0 + 1;
  } else {
    if (fx < 0) fx = 0;
    if (fy < 0) fy = 0;
    if (fx > w - 1) fx = w - 1;
    if (fy > h - 1) fy = h - 1;
    x0 = int(fx), y0 = int(fy);
    if (x0 > w - 2) x0 = w > 1 ? w - 2 : 0;
    if (y0 > h - 2) y0 = h > 1 ? h - 2 : 0;
    x1 = w > 1 ? x0 + 1 : x0, y1 = h > 1 ? y0 + 1 : y0;
  }
  const double ax = fx - x0, ay = fy - y0;
  const T* r0 = img.row(y0);
  const T* r1 = img.row(y1);
  if (C == 3) {  // the stage-3 RGB path unrolled: the same operations in the same order as below
    const double bx = 1 - ax, by = 1 - ay;
    const T* p00 = r0 + x0 * 3;
    const T* p01 = r0 + x1 * 3;
    const T* p10 = r1 + x0 * 3;
    const T* p11 = r1 + x1 * 3;
    const double t0 = bx * p00[0] + ax * p01[0], t1 = bx * p00[1] + ax * p01[1], t2 = bx * p00[2] + ax * p01[2];
    const double d0 = bx * p10[0] + ax * p11[0], d1 = bx * p10[1] + ax * p11[1], d2 = bx * p10[2] + ax * p11[2];
    out[0] = float(by * t0 + ay * d0);
    out[1] = float(by * t1 + ay * d1);
    out[2] = float(by * t2 + ay * d2);
    return;
  }
  for (int k = 0; k < c; ++k) {
    const double top = (1 - ax) * r0[x0 * c + k] + ax * r0[x1 * c + k];
    const double bot = (1 - ax) * r1[x0 * c + k] + ax * r1[x1 * c + k];
    out[k] = float((1 - ay) * top + ay * bot);
  }
}

// The RGB atlas as plain values (callers keep it in a local, so their byte stores do not force
// reloads of the atlas fields).
struct AtlasRgb {
  int w, h;
  const uint8_t* valid;
  const float* color;
};
// atlas_lookup<3> (stage 3's synthetic image, once per covered pixel) unrolled: neighbour (x0 + dx,
// y0 + dy) with weight wx(dx) * wy(dy), skipped when outside, invalid or of weight <= 0, and added
// to the running sums in the order (0,0), (1,0), (0,1), (1,1), exactly as atlas_lookup's loop does.
template <bool kLanes>
__attribute__((always_inline)) inline bool lookup_rgb(const AtlasRgb& a, double u, double v, float* out) {
  const int w = a.w, h = a.h;
  const double fx = u * w - 0.5, fy = v * h - 0.5;
  const int x0 = floor_int(fx), y0 = floor_int(fy);
  const double ax = fx - x0, ay = fy - y0;
  const double wx[2] = {1 - ax, ax}, wy[2] = {1 - ay, ay};
  const uint8_t* valid = a.valid;
  const float* color = a.color;
  double a0 = 0, a1 = 0, a2 = 0, wsum = 0;
  if (x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h) {  // the four neighbours inside: no bounds tests
    const size_t q = size_t(y0) * w + x0;
#if defined(__SSE2__)
    if (kLanes) {
      // Two lanes per instruction, each lane one of the scalar sums (same roundings): (a0, a1) and
      // (a2, wsum), the latter adding w * (c2, 1). A skipped neighbour's product is masked to +0,
      // and s + (+0) = s for every s reached here (the sums start at +0), so the sums are the
      // branchy loop's below bit for bit.
      const __m128d wxv = _mm_set_pd(wx[1], wx[0]);
      const __m128d zero = _mm_setzero_pd(), one = _mm_set1_pd(1.0);
      const __m128d wt = _mm_mul_pd(wxv, _mm_set1_pd(wy[0])), wb = _mm_mul_pd(wxv, _mm_set1_pd(wy[1]));
      auto keep = [&](size_t qa, const __m128d& wv) {  // lanes: neighbours qa, qa + 1 valid and of weight > 0
        const __m128i vm = _mm_set_epi64x(-int64_t(valid[qa + 1] != 0), -int64_t(valid[qa] != 0));
        return _mm_and_pd(_mm_castsi128_pd(vm), _mm_cmpgt_pd(wv, zero));
      };
      const __m128d kt = keep(q, wt), kb = keep(q + w, wb);
      __m128d s01 = zero, s2w = zero;
      auto add = [&](size_t qi, const __m128d& wv, const __m128d& kv) {  // WV, KV: the weight, mask in both lanes
        const float* px = color + qi * 3;
        const __m128d c01 = _mm_cvtps_pd(_mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(px))));  // movq: unaligned
        const __m128d c2 = _mm_unpacklo_pd(_mm_cvtss_sd(zero, _mm_load_ss(px + 2)), one);
        s01 = _mm_add_pd(s01, _mm_and_pd(kv, _mm_mul_pd(wv, c01)));
        s2w = _mm_add_pd(s2w, _mm_and_pd(kv, _mm_mul_pd(wv, c2)));
      };
      add(q, _mm_unpacklo_pd(wt, wt), _mm_unpacklo_pd(kt, kt));
      add(q + 1, _mm_unpackhi_pd(wt, wt), _mm_unpackhi_pd(kt, kt));
      add(q + w, _mm_unpacklo_pd(wb, wb), _mm_unpacklo_pd(kb, kb));
      add(q + w + 1, _mm_unpackhi_pd(wb, wb), _mm_unpackhi_pd(kb, kb));
      const __m128d wsv = _mm_unpackhi_pd(s2w, s2w);
      if (_mm_cvtsd_f64(wsv) < 1e-6) return false;
      _mm_storel_pi(reinterpret_cast<__m64*>(out), _mm_cvtpd_ps(_mm_div_pd(s01, wsv)));
      out[2] = float(_mm_cvtsd_f64(_mm_div_sd(s2w, wsv)));
      return true;
    }
#elif defined(MTC_TEXTURE_NEON)
    if (kLanes) {
      // The SSE2 plan above in NEON lanes: (a0, a1) and (a2, wsum), a skipped neighbour's product
      // masked to +0.
      const float64x2_t zero = vdupq_n_f64(0.0);
      const float64x2_t wxv = {wx[0], wx[1]};
      const float64x2_t wt = vmulq_f64(wxv, vdupq_n_f64(wy[0])), wb = vmulq_f64(wxv, vdupq_n_f64(wy[1]));
      auto keep = [&](size_t qa, const float64x2_t& wv) {  // lanes: neighbours qa, qa + 1 valid and of weight > 0
        const uint64x2_t vm = {valid[qa] != 0 ? ~0ull : 0ull, valid[qa + 1] != 0 ? ~0ull : 0ull};
        return vandq_u64(vm, vcgtq_f64(wv, zero));
      };
      const uint64x2_t kt = keep(q, wt), kb = keep(q + w, wb);
      float64x2_t s01 = zero, s2w = zero;
      auto add = [&](size_t qi, const float64x2_t& wv, const uint64x2_t& kv) {  // WV, KV: in both lanes
        const float* px = color + qi * 3;
        const float64x2_t c01 = vcvt_f64_f32(vld1_f32(px));
        const float64x2_t c2 = {double(px[2]), 1.0};
        s01 = vaddq_f64(s01, vreinterpretq_f64_u64(vandq_u64(kv, vreinterpretq_u64_f64(vmulq_f64(wv, c01)))));
        s2w = vaddq_f64(s2w, vreinterpretq_f64_u64(vandq_u64(kv, vreinterpretq_u64_f64(vmulq_f64(wv, c2)))));
      };
      add(q, vdupq_laneq_f64(wt, 0), vdupq_laneq_u64(kt, 0));
      add(q + 1, vdupq_laneq_f64(wt, 1), vdupq_laneq_u64(kt, 1));
      add(q + w, vdupq_laneq_f64(wb, 0), vdupq_laneq_u64(kb, 0));
      add(q + w + 1, vdupq_laneq_f64(wb, 1), vdupq_laneq_u64(kb, 1));
      const double ws = vgetq_lane_f64(s2w, 1);
      if (ws < 1e-6) return false;
      vst1_f32(out, vcvt_f32_f64(vdivq_f64(s01, vdupq_n_f64(ws))));
      out[2] = float(vgetq_lane_f64(s2w, 0) / ws);
      return true;
    }
#endif
    {
      const size_t qs[4] = {q, q + 1, q + w, q + w + 1};
      const double ws[4] = {wx[0] * wy[0], wx[1] * wy[0], wx[0] * wy[1], wx[1] * wy[1]};
      for (int i = 0; i < 4; ++i) {
        if (!valid[qs[i]] || ws[i] <= 0) continue;
        const float* px = color + qs[i] * 3;
        a0 += ws[i] * px[0];
        a1 += ws[i] * px[1];
        a2 += ws[i] * px[2];
        wsum += ws[i];
      }
      if (wsum < 1e-6) return false;
      out[0] = float(a0 / wsum);
      out[1] = float(a1 / wsum);
      out[2] = float(a2 / wsum);
      return true;
    }
  }
  const bool in_x[2] = {x0 >= 0 && x0 < w, x0 + 1 >= 0 && x0 + 1 < w};
  for (int dy = 0; dy < 2; ++dy) {
    const int y = y0 + dy;
    if (y < 0 || y >= h) continue;
    const size_t row = size_t(y) * w;
    for (int dx = 0; dx < 2; ++dx) {
      const size_t q = row + size_t(x0 + dx);
      if (!in_x[dx] || !valid[q]) continue;
      const double wt = wx[dx] * wy[dy];
      if (wt <= 0) continue;
      const float* px = color + q * 3;
      a0 += wt * px[0];
      a1 += wt * px[1];
      a2 += wt * px[2];
      wsum += wt;
    }
  }
  if (wsum < 1e-6) return false;
  out[0] = float(a0 / wsum);
  out[1] = float(a1 / wsum);
  out[2] = float(a2 / wsum);
  return true;
}

// sample_atlas with the channel count C known at compile time (C = 0: the atlas's). The four
// neighbours are visited in the same order with the same arithmetic for every C.
template <int C>
bool atlas_lookup(const TextureAtlas& atlas, double u, double v, float* out) {
  if (C == 3) {
    const AtlasRgb a{atlas.color.width(), atlas.color.height(), atlas.valid.data(), atlas.color.data()};
    return texture_lanes() ? lookup_rgb<true>(a, u, v, out) : lookup_rgb<false>(a, u, v, out);
  }
  const int w = atlas.color.width(), h = atlas.color.height(), c = C > 0 ? C : atlas.color.channels();
  const double fx = u * w - 0.5, fy = v * h - 0.5;
  const int x0 = floor_int(fx), y0 = floor_int(fy);
  const double ax = fx - x0, ay = fy - y0;
  double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  double wsum = 0;
  const uint8_t* valid = atlas.valid.data();
  const float* color = atlas.color.data();
  for (int dy = 0; dy < 2; ++dy) {
    const int y = y0 + dy;
    if (y < 0 || y >= h) continue;
    for (int dx = 0; dx < 2; ++dx) {
      const int x = x0 + dx;
      const size_t q = size_t(y) * w + x;
      if (x < 0 || x >= w || !valid[q]) continue;
      const double wt = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      if (wt <= 0) continue;
      const float* px = color + q * c;
      for (int k = 0; k < c && k < 8; ++k) acc[k] += wt * px[k];
      wsum += wt;
    }
  }
  if (wsum < 1e-6) return false;
  for (int k = 0; k < c && k < 8; ++k) out[k] = float(acc[k] / wsum);
  return true;
}

}  // namespace

void sample_bilinear(const ImageF& img, double x, double y, float* out) { bilinear<0>(img, x, y, out); }
void sample_bilinear(const ImageU8& img, double x, double y, float* out) {
  if (img.channels() == 3)
    bilinear<3>(img, x, y, out);
  else
    bilinear<0>(img, x, y, out);
}

bool sample_atlas(const TextureAtlas& atlas, double u, double v, float* out) {
  return atlas.color.channels() == 3 ? atlas_lookup<3>(atlas, u, v, out) : atlas_lookup<0>(atlas, u, v, out);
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
  std::vector<int32_t> ids(nt, -1);
  for (int t = 0; t < num_triangles; ++t) {
    double p[3][2];
    for (int k = 0; k < 3; ++k) {
      p[k][0] = corner_uv_[6 * t + 2 * k] * double(aw_);
      p[k][1] = corner_uv_[6 * t + 2 * k + 1] * double(ah_);
    }
    rasterize_2d(p[0], p[1], p[2], t, aw_, ah_, ids.data(), nullptr);
  }
  texel_tri16_.clear();
  texel_tri_.clear();
  if (num_triangles < 0xffff) {  // 2 B per texel: the triangle + 1, 0 for none
    texel_tri16_.resize(nt);
    for (size_t q = 0; q < nt; ++q) texel_tri16_[q] = uint16_t(ids[q] + 1);
    texel_tri16_.shrink_to_fit();
  } else {
    texel_tri_.swap(ids);
  }
  return Status::Ok();
}

void TextureMapper::make_atlas(TextureAtlas* atlas) const {
  // Fresh storage, which ZeroPageAllocator gives zero-filled (core/image.h): nothing is written
  // here, so the colour plane (12 B per RGB texel) becomes resident only where extraction writes
  // it (stage 3 extracts the few texels its synthetic images read: a small part of the atlas).
  atlas->color = ImageF();
  atlas->valid = ImageU8();
  atlas->color.reset(aw_, ah_, channels_);
  atlas->valid.reset(aw_, ah_, 1);
  atlas->num_valid = 0;
}

Status TextureMapper::check_extract(const ImageU8& image, const MeshView& mesh, const Rasterizer& raster,
                                    const TextureAtlas* out) const {
  if (image.channels() != channels_)
    return Status::Errorf("texture extraction: image has %d channels, atlas %d", image.channels(), channels_);
  if (image.width() != raster.width() || image.height() != raster.height())
    return Status::Errorf("texture extraction: image %dx%d but raster %dx%d", image.width(), image.height(),
                          raster.width(), raster.height());
  if (num_tris_ > 0 && (!mesh.triangles || !mesh.vertices))
    return Status::Error("texture extraction: mesh without triangles or vertices");
  if (mesh.num_triangles != num_tris_)
    return Status::Errorf("texture extraction: mesh has %d triangles, atlas planned for %d", mesh.num_triangles,
                          num_tris_);
  if (out->color.width() != aw_ || out->color.height() != ah_ || out->color.channels() != channels_)
    return Status::Error("texture extraction: atlas not made by make_atlas()");
  return Status::Ok();
}

namespace {
// What extract_texel reads, as plain values: extract_rows keeps a copy per band in a local, so the
// atlas byte stores of its loop cannot alias any of it and nothing is reloaded per texel.
struct TexelSource {
  const uint16_t* texel_tri16;  // per texel: its UV triangle + 1, or 0 (under 65535 triangles)
  const int32_t* texel_tri;     // per texel: its UV triangle or -1 (more triangles)
  const float* corner_uv;    // per UV triangle: 3 corners (u, v), atlas units
  int aw, ah;                // atlas size (texels)
  const int32_t* tris;       // mesh triangles
  const double* verts;       // camera-frame vertices
  const float* depth;        // the raster's z-buffer (over its viewport)
  Rasterizer::Viewport vp;   // the pixels depth holds
  const ImageU8* image;
  int W, H;
  PinholeCamera cam;
  double near_z, eps_abs, eps_rel;
};

// Eq. 3.12 at one texel: its surface point X (affine barycentrics of its UV triangle applied to the
// camera-frame vertices), visible when in front, inside the image and within the depth epsilon of
// the z-buffer at its pixel; then the bilinear colour of IMAGE at its projection (true; COL
// written) or false.
template <int C, bool kLanes>
__attribute__((always_inline)) inline bool extract_texel(const TexelSource& s, size_t q, float* col) {
  const int t = s.texel_tri16 ? int(s.texel_tri16[q]) - 1 : s.texel_tri[q];
  if (t < 0) return false;
  // The texel centre's affine barycentrics in its UV triangle, as TextureMapper::init's
  // rasterize_2d found them (barycentrics_2d: the same floats from the same corners).
  float b[3];
  {
    const float* c = s.corner_uv + 6 * size_t(t);
    const double p[3][2] = {{c[0] * double(s.aw), c[1] * double(s.ah)},
                            {c[2] * double(s.aw), c[3] * double(s.ah)},
                            {c[4] * double(s.aw), c[5] * double(s.ah)}};
    barycentrics_2d(p[0], p[1], p[2], int(q % size_t(s.aw)), int(q / size_t(s.aw)), b);
  }
  const int32_t* tri = s.tris + 3 * size_t(t);
  const double* V0 = s.verts + 3 * size_t(tri[0]);
  const double* V1 = s.verts + 3 * size_t(tri[1]);
  const double* V2 = s.verts + 3 * size_t(tri[2]);
  const double b0 = b[0], b1 = b[1], b2 = b[2];
  const double X[3] = {((0.0 + b0 * V0[0]) + b1 * V1[0]) + b2 * V2[0],  // corner order
                       ((0.0 + b0 * V0[1]) + b1 * V1[1]) + b2 * V2[1],
                       ((0.0 + b0 * V0[2]) + b1 * V1[2]) + b2 * V2[2]};
  if (!(X[2] > s.near_z)) return false;
  double uv[2];
  s.cam.project(X, uv);
  const int W = s.W, H = s.H;
  if (!(uv[0] >= 0 && uv[1] >= 0 && uv[0] < W && uv[1] < H)) return false;
  const int px = std::min(int(uv[0]), W - 1), py = std::min(int(uv[1]), H - 1);
  // outside the viewport no triangle covers the pixel: depth +inf, the texel is visible
  if (s.vp.contains(px, py) && !(X[2] <= s.depth[s.vp.index(px, py)] + s.eps_abs + s.eps_rel * X[2])) return false;
#if defined(__SSE2__) || defined(MTC_TEXTURE_NEON)
  if (C == 3 && kLanes) {
    // bilinear<3>'s interior case with two channels per instruction, each lane one of its scalar
    // expressions (same operations, same roundings): (t0, t1), (d0, d1), (t2, d2). The two pixel
    // pairs are loaded as 6 bytes each; SSE2 and NEON then widen and blend them in their lanes.
    const double fx = uv[0] - 0.5, fy = uv[1] - 0.5;
    if (fx >= 0 && fy >= 0 && fx < W - 1 && fy < H - 1) {
      const int x0 = int(fx), y0 = int(fy);
      const double ax = fx - x0, ay = fy - y0;
      const size_t stride = size_t(W) * 3;
      const uint8_t* p0 = s.image->data() + size_t(y0) * stride + size_t(x0) * 3;  // pixels x0, x0 + 1
      const uint8_t* p1 = p0 + stride;                                             // the row below
      uint32_t lo0, lo1;
      uint16_t hi0, hi1;
      std::memcpy(&lo0, p0, 4), std::memcpy(&hi0, p0 + 4, 2), std::memcpy(&lo1, p1, 4), std::memcpy(&hi1, p1 + 4, 2);
#if defined(__SSE2__)
      const __m128i z = _mm_setzero_si128();
      const __m128i top = _mm_unpacklo_epi8(_mm_cvtsi64_si128(int64_t(lo0 | uint64_t(hi0) << 32)), z);  // c0..c5 (u16)
      const __m128i bot = _mm_unpacklo_epi8(_mm_cvtsi64_si128(int64_t(lo1 | uint64_t(hi1) << 32)), z);  // e0..e5
      const __m128i t03 = _mm_unpacklo_epi16(top, z), t45 = _mm_unpackhi_epi16(top, z);  // (c0, c1, c2, c3), (c4, c5, 0, 0)
      const __m128i b03 = _mm_unpacklo_epi16(bot, z), b45 = _mm_unpackhi_epi16(bot, z);
      const __m128d c01 = _mm_cvtepi32_pd(t03), e01 = _mm_cvtepi32_pd(b03);                      // p00[0..1], p10[0..1]
      const __m128d c34 = _mm_cvtepi32_pd(_mm_or_si128(_mm_srli_si128(t03, 12), _mm_slli_si128(t45, 4)));  // p01[0..1]
      const __m128d e34 = _mm_cvtepi32_pd(_mm_or_si128(_mm_srli_si128(b03, 12), _mm_slli_si128(b45, 4)));  // p11[0..1]
      const __m128d c2e2 = _mm_cvtepi32_pd(_mm_unpacklo_epi32(_mm_srli_si128(t03, 8), _mm_srli_si128(b03, 8)));  // p00[2], p10[2]
      const __m128d c5e5 = _mm_cvtepi32_pd(_mm_unpacklo_epi32(_mm_srli_si128(t45, 4), _mm_srli_si128(b45, 4)));  // p01[2], p11[2]
      const __m128d vax = _mm_set1_pd(ax), vbx = _mm_set1_pd(1 - ax), vay = _mm_set1_pd(ay), vby = _mm_set1_pd(1 - ay);
      const __m128d t01 = _mm_add_pd(_mm_mul_pd(vbx, c01), _mm_mul_pd(vax, c34));   // t0, t1
      const __m128d d01 = _mm_add_pd(_mm_mul_pd(vbx, e01), _mm_mul_pd(vax, e34));   // d0, d1
      const __m128d t2d2 = _mm_add_pd(_mm_mul_pd(vbx, c2e2), _mm_mul_pd(vax, c5e5));  // t2, d2
      _mm_storel_pi(reinterpret_cast<__m64*>(col), _mm_cvtpd_ps(_mm_add_pd(_mm_mul_pd(vby, t01), _mm_mul_pd(vay, d01))));
      const __m128d o2 = _mm_mul_pd(_mm_unpacklo_pd(vby, vay), t2d2);  // by t2, ay d2
      col[2] = float(_mm_cvtsd_f64(_mm_add_sd(o2, _mm_unpackhi_pd(o2, o2))));
#else
      const uint16x8_t top = vmovl_u8(vcreate_u8(lo0 | uint64_t(hi0) << 32));  // c0..c5, 0, 0
      const uint16x8_t bot = vmovl_u8(vcreate_u8(lo1 | uint64_t(hi1) << 32));  // e0..e5, 0, 0
      const uint32x4_t t03 = vmovl_u16(vget_low_u16(top)), t47 = vmovl_u16(vget_high_u16(top));
      const uint32x4_t b03 = vmovl_u16(vget_low_u16(bot)), b47 = vmovl_u16(vget_high_u16(bot));
      auto f64 = [](uint32x4_t x) { return vcvtq_f64_u64(vmovl_u32(vget_low_u32(x))); };  // lanes 0, 1
      const float64x2_t c01 = f64(t03), e01 = f64(b03);                                  // p00[0..1], p10[0..1]
      const float64x2_t c34 = f64(vextq_u32(t03, t47, 3)), e34 = f64(vextq_u32(b03, b47, 3));  // p01[0..1], p11[0..1]
      const float64x2_t c2e2 = f64(vzip1q_u32(vextq_u32(t03, t03, 2), vextq_u32(b03, b03, 2)));  // p00[2], p10[2]
      const float64x2_t c5e5 = f64(vzip1q_u32(vextq_u32(t47, t47, 1), vextq_u32(b47, b47, 1)));  // p01[2], p11[2]
      const float64x2_t vax = vdupq_n_f64(ax), vbx = vdupq_n_f64(1 - ax), vay = vdupq_n_f64(ay), vby = vdupq_n_f64(1 - ay);
      const float64x2_t t01 = vaddq_f64(vmulq_f64(vbx, c01), vmulq_f64(vax, c34));    // t0, t1
      const float64x2_t d01 = vaddq_f64(vmulq_f64(vbx, e01), vmulq_f64(vax, e34));    // d0, d1
      const float64x2_t t2d2 = vaddq_f64(vmulq_f64(vbx, c2e2), vmulq_f64(vax, c5e5));  // t2, d2
      vst1_f32(col, vcvt_f32_f64(vaddq_f64(vmulq_f64(vby, t01), vmulq_f64(vay, d01))));
      const float64x2_t byay = {1 - ay, ay};
      const float64x2_t o2 = vmulq_f64(byay, t2d2);  // by t2, ay d2
      col[2] = float(vgetq_lane_f64(o2, 0) + vgetq_lane_f64(o2, 1));
#endif
      return true;
    }
  }
#endif
  bilinear<C>(*s.image, uv[0], uv[1], col);
  return true;
}
}  // namespace

// Eq. 3.12
Status TextureMapper::extract(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                              const Rasterizer& raster, TextureAtlas* out, const RasterOptions& opt) const {
  MTC_TRY(check_extract(image, mesh, raster, out));
  if (channels_ == 3) return extract_rows<3>(image, cam, mesh, raster, nullptr, out, opt);
  return extract_rows<0>(image, cam, mesh, raster, nullptr, out, opt);
}

Status TextureMapper::extract_needed(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                                     const Rasterizer& raster, uint8_t* need, TextureAtlas* out,
                                     const RasterOptions& opt) const {
  MTC_TRY(check_extract(image, mesh, raster, out));
  if (channels_ == 3) return extract_rows<3>(image, cam, mesh, raster, need, out, opt);
  return extract_rows<0>(image, cam, mesh, raster, need, out, opt);
}

// extract() (NEED null: every texel, num_valid replaced) or extract_needed() (texels at 1 only,
// num_valid increased), in fixed bands of atlas rows over the pool.
template <int C>
Status TextureMapper::extract_rows(const ImageU8& image, const PinholeCamera& cam, const MeshView& mesh,
                                   const Rasterizer& raster, uint8_t* need, TextureAtlas* out,
                                   const RasterOptions& opt) const {
  const TexelSource src{texel_tri16_.empty() ? nullptr : texel_tri16_.data(), texel_tri_.data(), corner_uv_.data(),
                        aw_, ah_, mesh.triangles, mesh.vertices, raster.depth(),
                        raster.viewport(), &image, image.width(), image.height(), cam, opt.near_z, opt.depth_epsilon_abs, opt.depth_epsilon_rel};
  float* const color = out->color.data();
  uint8_t* const valid = out->valid.data();
  const int aw = aw_, nch = channels_;
  const bool lanes = lanes_ && texture_lanes();
  run_bands(pool_, ah_, [&](int band, int ty0, int ty1) {
    const TexelSource s = src;  // locals (see TexelSource)
    float* const col = color;
    uint8_t* const val = valid;
    uint8_t* const nd = need;
    const int ch = nch;
    int nvalid = 0;
    const size_t q1 = size_t(ty1) * aw;
    auto one = [&](size_t q) {
      const bool ok = lanes ? extract_texel<C, true>(s, q, col + q * ch) : extract_texel<C, false>(s, q, col + q * ch);
      val[q] = ok ? 1 : 0;
      nvalid += ok;
    };
    size_t q = size_t(ty0) * aw;
    if (!nd) {
      for (; q < q1; ++q) one(q);
    } else {
      // 8 texels at a time: the bit 0 of each byte (set at 1, clear at 0 and 2) of a word, visited
      // in increasing q (lowest set bit first; bytes are little-endian in the word).
      for (; q < q1 && (q & 7) != 0; ++q)
        if (nd[q] == 1) nd[q] = 2, one(q);
      for (; q + 8 <= q1; q += 8) {
        uint64_t word;
        std::memcpy(&word, nd + q, 8);
        uint64_t bits = word & 0x0101010101010101ull;
        while (bits) {
          const size_t i = q + size_t(__builtin_ctzll(bits) >> 3);
          bits &= bits - 1;
          nd[i] = 2;
          one(i);
        }
      }
      for (; q < q1; ++q)
        if (nd[q] == 1) nd[q] = 2, one(q);
    }
    band_count_[band] = nvalid;
  });
  if (!need) out->num_valid = 0;
  for (int c : band_count_) out->num_valid += c;
  return Status::Ok();
}

namespace {
constexpr int kMarkBands = 4;  // mark_needed's tasks: fixed bands of the covered rows
// NEED byte 0 -> 1, 1 and 2 kept. SHARED (marking on a pool): relaxed atomic byte accesses (plain
// moves on x86), as two bands may mark the same texel at once; bytes only go 0 -> 1 while marking,
// so the result, the union of the marks, is the same in any order.
template <bool kShared>
inline void mark(uint8_t* n) {
  if (kShared) {
    if (__atomic_load_n(n, __ATOMIC_RELAXED) == 0) __atomic_store_n(n, uint8_t(1), __ATOMIC_RELAXED);
  } else {
    *n |= uint8_t(*n == 0);
  }
}
}  // namespace

void TextureMapper::mark_needed(const Rasterizer& raster, uint8_t* need, ThreadPool* pool) const {
  int bx0, by0, bx1, by1;
  raster.covered_bounds(&bx0, &by0, &bx1, &by1);
  if (bx0 >= bx1 || by0 >= by1) return;
  const Rasterizer::Viewport vp = raster.viewport();  // holds the covered rectangle
  const int32_t* ids = raster.triangle_ids();
  const float* bary = raster.barycentrics();
  auto rows = [&](int k, auto shared) {
    constexpr bool kShared = decltype(shared)::value;
    // Locals: the byte stores below may alias anything, so members would be reloaded after each.
    const int aw = aw_, ah = ah_, nt = num_tris_;
    const float* cuv = corner_uv_.data();
    uint8_t* const nd = need;
    const int y_lo = by0 + int(int64_t(by1 - by0) * k / kMarkBands);
    const int y_hi = by0 + int(int64_t(by1 - by0) * (k + 1) / kMarkBands);
    for (int y = y_lo; y < y_hi; ++y) {
      // The last texel block this row marked: neighbouring pixels often read the same four texels
      // (a face close-up covers several pixels per texel), and marking them again changes nothing.
      int last_x0 = INT32_MIN, last_y0 = INT32_MIN;
      for (int x = bx0; x < bx1; ++x) {
        const size_t p = vp.index(x, y);
        const int t = ids[p];
        if (t < 0 || t >= nt) continue;
        double uv[2];
        corner_uv(cuv, t, bary + 3 * p, uv);
        // The texels sample_atlas reads at (u, v).
        const double fx = uv[0] * aw - 0.5, fy = uv[1] * ah - 0.5;
        const int x0 = floor_int(fx), y0 = floor_int(fy);
        if (x0 == last_x0 && y0 == last_y0) continue;
        last_x0 = x0, last_y0 = y0;
        if (x0 >= 0 && y0 >= 0 && x0 + 1 < aw && y0 + 1 < ah) {  // all four inside
          uint8_t* n0 = nd + size_t(y0) * aw + x0;
          mark<kShared>(n0), mark<kShared>(n0 + 1), mark<kShared>(n0 + aw), mark<kShared>(n0 + aw + 1);
          continue;
        }
        for (int dy = 0; dy < 2; ++dy) {
          const int ty = y0 + dy;
          if (ty < 0 || ty >= ah) continue;
          for (int dx = 0; dx < 2; ++dx) {
            const int tx = x0 + dx;
            if (tx >= 0 && tx < aw) mark<kShared>(nd + size_t(ty) * aw + tx);
          }
        }
      }
    }
  };
  if (pool && (pool->size() > 1 || pool->guests_allowed()))
    pool->parallel_for(kMarkBands, [&](int k) { rows(k, std::true_type()); });
  else
    for (int k = 0; k < kMarkBands; ++k) rows(k, std::false_type());
}

bool TextureMapper::pixel_uv(const Rasterizer& raster, size_t p, double uv[2]) const {
  const int t = raster.triangle_ids()[p];
  if (t < 0 || t >= num_tris_) return false;
  uv_at(t, raster.barycentrics() + 3 * p, uv);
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
  if (C == 3)
    render_rows<3>(raster, atlas, background, out, mask);
  else
    render_rows<0>(raster, atlas, background, out, mask);
  return Status::Ok();
}

Status TextureMapper::render_again(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8& background,
                                   const int prev_bounds[4], ImageU8* out) const {
  const int W = raster.width(), H = raster.height(), C = atlas.color.channels();
  if (background.width() != W || background.height() != H || background.channels() != C)
    return Status::Errorf("synthetic image: background is %dx%dx%d, expected %dx%dx%d", background.width(),
                          background.height(), background.channels(), W, H, C);
  if (out->width() != W || out->height() != H || out->channels() != C)
    return Status::Errorf("synthetic image: re-render into a %dx%dx%d image, expected the earlier %dx%dx%d",
                          out->width(), out->height(), out->channels(), W, H, C);
  int r[4] = {std::max(prev_bounds[0], 0), std::max(prev_bounds[1], 0), std::min(prev_bounds[2], W),
              std::min(prev_bounds[3], H)};
  if (r[0] >= r[2] || r[1] >= r[3]) r[0] = r[1] = r[2] = r[3] = 0;  // nothing to restore
  if (C == 3)
    render_rows<3>(raster, atlas, &background, out, nullptr, r);
  else
    render_rows<0>(raster, atlas, &background, out, nullptr, r);
  return Status::Ok();
}

// Fixed bands of image rows over the pool: each band copies its rows of BACKGROUND (or 0) — only
// the columns RESTORE[0]..RESTORE[2] of rows RESTORE[1]..RESTORE[3] when RESTORE is given
// (render_again) — then textures the pixels of its rows inside the raster's covered rectangle.
template <int C>
void TextureMapper::render_rows(const Rasterizer& raster, const TextureAtlas& atlas, const ImageU8* background,
                                ImageU8* out, ImageU8* mask, const int* restore) const {
  const int W = raster.width(), H = raster.height(), c = C > 0 ? C : atlas.color.channels();
  int bx0, by0, bx1, by1;
  raster.covered_bounds(&bx0, &by0, &bx1, &by1);
  const Rasterizer::Viewport vp = raster.viewport();  // holds the covered rectangle
  const int32_t* ids = raster.triangle_ids();
  const float* bary = raster.barycentrics();
  const uint8_t* bg = background ? background->data() : nullptr;
  uint8_t* o_all = out->data();
  // Locals (the byte stores below may alias anything, members would be reloaded after each).
  const AtlasRgb rgb{atlas.color.width(), atlas.color.height(), atlas.valid.data(), atlas.color.data()};
  const int nt = num_tris_;
  const float* cuv = corner_uv_.data();
  auto bands = [&](auto lanes) {  // std::true_type: the lane versions (texture_lanes)
    constexpr bool kLanes = decltype(lanes)::value;
    run_bands(pool_, H, [&](int, int r0, int r1) {
      const size_t n0 = size_t(r0) * W, n1 = size_t(r1) * W;
      if (restore) {
        const size_t a = size_t(restore[0]) * c, b = size_t(restore[2]) * c;
        for (int y = std::max(r0, restore[1]); y < std::min(r1, restore[3]); ++y) {
          const size_t row = size_t(y) * W * c;
          std::copy(bg + row + a, bg + row + b, o_all + row + a);
        }
      } else if (bg)
        std::copy(bg + n0 * c, bg + n1 * c, o_all + n0 * c);
      else
        std::fill(o_all + n0 * c, o_all + n1 * c, uint8_t(0));
      if (mask) std::fill(mask->data() + n0, mask->data() + n1, uint8_t(0));
      for (int y = std::max(r0, by0); y < std::min(r1, by1); ++y)
        for (int x = bx0; x < bx1; ++x) {
          const size_t p = size_t(y) * W + x, q = vp.index(x, y);  // image pixel, raster element
          const int t = ids[q];
          if (t < 0 || t >= nt) continue;  // uncovered: background already there
          double uv[2];
          float col[8];
          corner_uv(cuv, t, bary + 3 * q, uv);
          const bool ok = C == 3 ? lookup_rgb<kLanes>(rgb, uv[0], uv[1], col) : atlas_lookup<C>(atlas, uv[0], uv[1], col);
          if (!ok) continue;  // no valid texel: background
          uint8_t* o = o_all + p * c;
          if (C == 3)
            round3_u8<kLanes>(col, o);
          else
            for (int k = 0; k < c; ++k) o[k] = round_u8(col[k]);
          if (mask) mask->data()[p] = 1;
        }
    });
  };
  if (lanes_ && texture_lanes())
    bands(std::true_type());
  else
    bands(std::false_type());
}

}  // namespace render
}  // namespace mtc
