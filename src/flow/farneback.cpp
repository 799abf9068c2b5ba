// flow/farneback.cpp — see farneback.h (Farnebäck, SCIA 2003). Written for mtc; the level
// schedule, border treatment and constants follow OpenCV's calcOpticalFlowFarneback so the two
// agree to a fraction of a pixel (tools/opencv_flow checks it).
#include "flow/farneback.h"

#include "flow/farneback_kernels.h"

// The inner loops are plain element-wise loops over rows; let GCC vectorise them with its
// dynamic cost model (at -O2 it only takes the "very cheap" ones). Portable: SSE2 baseline.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("tree-vectorize", "vect-cost-model=dynamic")
#endif

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>

namespace mtc {
namespace flow {
namespace {

constexpr int kMinLevelSide = 32;  // coarsest level keeps both sides >= this
constexpr int kBorder = 5;         // certainty ramp at the image border (update_matrices)
constexpr double kDetRegulariser = 1e-3;  // d = G^-1 h with det(G) + this (box window; as in the kernels)

inline int clampi(int i, int lo, int hi) { return i < lo ? lo : i > hi ? hi : i; }

// Bilinear source coordinate for destination index d when resampling n_src -> n_dst (pixel
// centres aligned, clamped at the ends).
inline void resample_coord(int d, double scale, int n_src, int* i0, int* i1, float* a) {
  double f = (d + 0.5) * scale - 0.5;
  int i = int(std::floor(f));
  double t = f - i;
  if (i < 0) {
    i = 0;
    t = 0;
  }
  if (i >= n_src - 1) {
    i = n_src - 1;
    t = 0;
  }
  *i0 = i;
  *i1 = std::min(i + 1, n_src - 1);
  *a = float(t);
}

// sample_flow's bilinear read of a W x H x 2 flow at (x, y) (core/image.h pixel frame): the first
// of the 2x2 pixels it reads (*X0, *Y0) and, when OUT, the value.
inline void sample_flow_raw(const float* flow, int w, int h, double x, double y, double out[2], int* x0p = nullptr,
                            int* y0p = nullptr) {
  const double fx = std::min(std::max(x - 0.5, 0.0), double(w - 1)), fy = std::min(std::max(y - 0.5, 0.0), double(h - 1));
  const int x0 = std::min(int(fx), std::max(w - 2, 0)), y0 = std::min(int(fy), std::max(h - 2, 0));
  if (x0p) *x0p = x0;
  if (y0p) *y0p = y0;
  if (!out) return;
  const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
  const double ax = fx - x0, ay = fy - y0;
  for (int c = 0; c < 2; ++c) {
    const double top = (1 - ax) * flow[(size_t(y0) * w + x0) * 2 + c] + ax * flow[(size_t(y0) * w + x1) * 2 + c];
    const double bot = (1 - ax) * flow[(size_t(y1) * w + x0) * 2 + c] + ax * flow[(size_t(y1) * w + x1) * 2 + c];
    out[c] = (1 - ay) * top + ay * bot;
  }
}

}  // namespace

template <class F>
void Farneback::two_tasks(F&& f) {
  if (pool_)
    pool_->parallel_for(kSlots, f);
  else
    for (int t = 0; t < kSlots; ++t) f(t);
}

Status Farneback::init(int max_width, int max_height, const FarnebackParams& params, ThreadPool* pool,
                       int64_t max_pixels) {
  MTC_TRY(check_image_size("farneback plan", max_width, max_height));
  if (!(params.pyr_scale > 0 && params.pyr_scale < 1))
    return Status::Errorf("farneback: pyr_scale %g, expected in (0, 1)", params.pyr_scale);
  if (params.levels < 0 || params.levels > 20) return Status::Errorf("farneback: levels %d, expected 0..20", params.levels);
  if (params.winsize < 1 || params.winsize > 255)
    return Status::Errorf("farneback: winsize %d, expected 1..255", params.winsize);
  if (params.iterations < 1 || params.iterations > 100)
    return Status::Errorf("farneback: iterations %d, expected 1..100", params.iterations);
  if (params.poly_n < 1 || params.poly_n > 15) return Status::Errorf("farneback: poly_n %d, expected 1..15", params.poly_n);
  if (!(params.poly_sigma >= 0 && params.poly_sigma < 100))
    return Status::Errorf("farneback: poly_sigma %g, expected in [0, 100)", params.poly_sigma);
  p_ = params;
  pool_ = pool;
  k_ = &kernels::kernels_for(simd_level());
  max_w_ = max_width;
  max_h_ = max_height;
  if (max_pixels < 0) return Status::Errorf("farneback: max_pixels %lld", (long long)max_pixels);
  const size_t frame_px = size_t(max_width) * size_t(max_height);
  const size_t np = max_pixels > 0 ? std::min(frame_px, size_t(max_pixels)) : frame_px;
  max_px_ = np;
  // The per-pixel planes on pages of their own (core/zero_pages.h): resident only as far as the
  // largest ROI of the run writes them.
  bool mapped = true;
  for (Frame& f : fr_) {
    mapped &= f.full.allocate(np);
    mapped &= f.level.allocate(np);
    mapped &= f.R.allocate(np * 5 + 8);  // + 8: the AVX2 update_matrices reads 8 floats at a pixel's 5
  }
  mapped &= flow_a_.allocate(np * 2);
  mapped &= flow_b_.allocate(np * 2);
  mapped &= flow_c_.allocate(np * 2);
  mapped &= flow_d_.allocate(np * 2);
  // Largest pyramid smoothing kernel any planned size can need (levels stop at 32 px a side).
  int max_ksize = 3;
  {
    double scale = 1;
    for (int k = 0; k < p_.levels; ++k) {
      scale *= p_.pyr_scale;
      if (max_width * scale < kMinLevelSide || max_height * scale < kMinLevelSide) break;
      max_ksize = std::max(max_ksize, std::max(3, int(std::lrint((1.0 / scale - 1) * 0.5 * 5)) | 1));
    }
  }
  level_kernel_.assign(size_t(max_ksize), 0.f);
  up_col_.assign(2 * size_t(max_width), 0);
  up_w_.assign(size_t(max_width), 0.f);
  flow_col_.assign(2 * size_t(max_width), 0);
  flow_w_.assign(size_t(max_width), 0.f);
  if (p_.gaussian_window) {  // sparse evaluation (compute_pair_at)
    for (auto& sd : sup_) {
      sd.resize(size_t(p_.iterations) + 1);
      for (Support& su : sd) {
        su.count.assign(size_t(max_height), 0);
        su.span.assign(size_t(max_height) * kMaxSpans * 2, 0);
      }
    }
    mapped &= mask_.allocate(np);
    for (auto& ds : dil_)
      for (Support& su : ds) {
        su.count.assign(size_t(max_height), 0);
        su.span.assign(size_t(max_height) * kMaxSpans * 2, 0);
      }
  }
  const int n = p_.poly_n, m = p_.winsize / 2;
  scratch_per_slot_ = std::max({size_t(3) * (max_width + 2 * n) + size_t(6) * max_width,  // poly_expand
                                size_t(5) * (2 * max_width + 2 * m + 2),                   // update_flow
                                size_t(max_width) + size_t(max_ksize)}) + 16;              // blur_h_row
  scratch_.assign(scratch_per_slot_ * kSlots, 0.f);
  ring_per_slot_ = size_t(2 * m + 2) * 5 * max_width;
  ring_.assign(ring_per_slot_ * kSlots, 0.f);
  if (!mapped) return Status::Errorf("farneback: out of memory planning %zu px", np);

  // Applicability g(x) = exp(-x^2 / (2 sigma^2)), normalised to sum 1 (Sec. 2 of the paper).
  double sigma = p_.poly_sigma > 1e-7 ? p_.poly_sigma : n * 0.3;
  g_.assign(2 * n + 1, 0.f);
  xg_.assign(2 * n + 1, 0.f);
  xxg_.assign(2 * n + 1, 0.f);
  double s = 0;
  std::vector<double> gd(2 * n + 1);
  for (int x = -n; x <= n; ++x) s += gd[x + n] = std::exp(-x * x / (2 * sigma * sigma));
  for (int x = -n; x <= n; ++x) {
    const float gx = float(gd[x + n] / s);
    g_[x + n] = gx;
    xg_[x + n] = float(x * gx);
    xxg_[x + n] = float(x * x * gx);
  }
  // Moment matrix of the basis (1, x, y, x^2, y^2, xy) under the applicability g(x) g(y); the
  // expansion coefficients are Ginv * (correlations of f with each basis function weighted by g).
  Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
  for (int y = -n; y <= n; ++y)
    for (int x = -n; x <= n; ++x) {
      const double w = double(g_[y + n]) * g_[x + n];
      const double phi[6] = {1, double(x), double(y), double(x * x), double(y * y), double(x * y)};
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) G(i, j) += w * phi[i] * phi[j];
    }
  const Eigen::Matrix<double, 6, 6> Gi = G.inverse();
  ig_lin_ = Gi(1, 1);    // x and y coefficients: <f x g> * Gi(1,1)
  ig_c_sq_ = Gi(3, 0);   // x^2 coefficient gets Gi(3,0) <f g> + Gi(3,3) <f x^2 g> (+ Gi(3,4) = 0)
  ig_sq_sq_ = Gi(3, 3);
  ig_xy_ = Gi(5, 5);
  // Gaussian window for the matrix averaging: sigma 0.3 * m over taps -m..m, normalised.
  const double ws = 0.3 * m;
  win_kernel_.assign(m + 1, 0.f);
  double wsum = 1;
  std::vector<double> wk(m + 1, 1.0);
  for (int i = 1; i <= m; ++i) wsum += 2 * (wk[i] = ws > 0 ? std::exp(-i * i / (2 * ws * ws)) : 0);
  for (int i = 0; i <= m; ++i) win_kernel_[i] = float(wk[i] / wsum);
  return Status::Ok();
}

void Farneback::load(const ImageU8& img, const Roi& roi, Frame* f) {
  const int c = img.channels();
  for (int y = 0; y < roi.height; ++y)
    k_->grey_row(img.row(roi.y + y) + size_t(roi.x) * c, c, roi.width, f->full.data() + size_t(y) * roi.width);
}

// Pyramid smoothing taps: the 3-tap binomial at sigma 0 (the finest level), else a sampled
// Gaussian of KSIZE taps normalised to sum 1. Once per level, before the frames' tasks read it.
void Farneback::set_level_kernel(double sigma, int ksize) {
  float* k = level_kernel_.data();  // sized in init() for the largest level kernel
  if (sigma <= 0) {
    k[0] = 0.25f;
    k[1] = 0.5f;
    k[2] = 0.25f;
    return;
  }
  double s = 0;
  for (int i = 0; i < ksize; ++i) {
    const double x = i - (ksize - 1) * 0.5;
    s += std::exp(-x * x / (2 * sigma * sigma));
  }
  for (int i = 0; i < ksize; ++i) {
    const double x = i - (ksize - 1) * 0.5;
    k[i] = float(std::exp(-x * x / (2 * sigma * sigma)) / s);
  }
}

// One frame's level (its own full, level and R buffers; the taps and resampling columns are
// shared and read-only here); returns where the level image is. The separable blur's intermediate
// and (when resampling follows) the blurred full-resolution image go into the frame's R, free
// until poly_expand overwrites it with this level's expansion (R holds 5 planes: the two fit).
// FINEST (the last level of a run): full is not read again, so the level image (the frame blurred
// without resampling) takes its place instead of the level plane, which then holds only the
// coarser levels (a quarter of the ROI at most).
const float* Farneback::build_level(Frame* f, int lw, int lh, int ksize, float* scratch, bool finest) {
  const int W = W_, H = H_;
  const float* k = level_kernel_.data();
  float* const full = f->full.data();
  float* tmp = f->R.data();
  // Horizontal pass (reflect-101 border), then vertical.
  for (int y = 0; y < H; ++y) k_->blur_h_row(full + size_t(y) * W, W, k, ksize, scratch, tmp + size_t(y) * W);
  // The full-resolution blur goes straight into the level image when no resampling follows.
  const bool same = lw == W && lh == H;
  float* level = same && finest ? full : f->level.data();
  float* blurred = same ? level : f->R.data() + size_t(W) * H;
  for (int y = 0; y < H; ++y) k_->blur_v_row(tmp, W, H, y, k, ksize, blurred + size_t(y) * W);
  if (same) return level;
  const double sy = double(H) / lh;
  const int* col0 = up_col_.data();  // per level column: source columns and weight
  const int* col1 = col0 + lw;
  const float* colw = up_w_.data();
  for (int y = 0; y < lh; ++y) {
    int r0, r1;
    float ay;
    resample_coord(y, sy, H, &r0, &r1, &ay);
    const float* a = blurred + size_t(r0) * W;
    const float* b = blurred + size_t(r1) * W;
    float* d = level + size_t(y) * lw;
    for (int x = 0; x < lw; ++x) {
      const int c0 = col0[x], c1 = col1[x];
      const float ax = colw[x];
      const float top = a[c0] + ax * (a[c1] - a[c0]), bot = b[c0] + ax * (b[c1] - b[c0]);
      d[x] = top + ay * (bot - top);
    }
  }
  return level;
}

// Polynomial expansion (Farnebäck 2003, Sec. 2): f ~ x^T A x + b^T x + c per pixel, by
// separable correlation with g, x g, x^2 g. R per pixel: [rx, ry, rxx, ryy, rxy] where
// b = (rx, ry), A = [[rxx, rxy / 2], [rxy / 2, ryy]].
void Farneback::poly_expand(const float* src, int w, int h, float* R, float* scratch) {
  kernels::PolyTaps t;
  t.n = p_.poly_n;
  t.g = g_.data() + t.n;
  t.xg = xg_.data() + t.n;
  t.xxg = xxg_.data() + t.n;
  t.ig_lin = float(ig_lin_);
  t.ig_c = float(ig_c_sq_);
  t.ig_sq = float(ig_sq_sq_);
  t.ig_xy = float(ig_xy_);
  for (int y = 0; y < h; ++y) k_->poly_expand_row(src, w, h, y, t, scratch, R + size_t(y) * w * 5);
}

void Farneback::upsample_rows(const float* src, int pw, int ph, float* dst, int lw, int lh, int y0, int y1,
                              const Support* sup) {
  const double sy = double(ph) / lh;
  const float up = float(1.0 / p_.pyr_scale);
  const int* col0 = flow_col_.data();
  const int* col1 = col0 + lw;
  const float* colw = flow_w_.data();
  for (int y = y0; y < y1; ++y) {
    int r0, r1;
    float ay;
    resample_coord(y, sy, ph, &r0, &r1, &ay);
    const int dense[2] = {0, lw};
    const int* sp = sup ? sup->row(y) : dense;
    const int ns = sup ? sup->count[size_t(y)] : 1;
    for (int si = 0; si < ns; ++si)
      k_->upsample_span(src + size_t(r0) * pw * 2, src + size_t(r1) * pw * 2, ay, up, col0, col1, colw, sp[2 * si],
                        sp[2 * si + 1], dst + size_t(y) * lw * 2);
  }
}

// Per-pixel G = A^T A and h = A^T delta_b (Farnebäck 2003, Sec. 4; farneback_kernels_impl.h) on
// MSUP's spans, then their average over the window (box or Gaussian, replicated border) and
// d = G^-1 h on FSUP's (the window reads M within m of them). M lives in a ring of 2 m + 2 rows:
// M's row r depends on FIN's row r only, and FOUT's row y on M's rows y - m .. y + m (the box
// window's running sum also drops row y - m - 1), so each row of M is made once, just before the
// first flow row that needs it; FIN and FOUT are different buffers, so tasks over neighbouring
// rows can run at the same time. Every value is the one the whole-level passes gave.
void Farneback::iterate_rows(const float* R0, const float* R1, const float* fin, float* fout, int w, int h, int y0,
                             int y1, const Support* msup, const Support* fsup, int slot) {
  const int m = p_.winsize / 2, nring = 2 * m + 2, w5 = w * 5;
  float* ring = ring_.data() + size_t(slot) * ring_per_slot_;
  float* scratch = scratch_.data() + size_t(slot) * scratch_per_slot_;
  auto mrow = [&](int r) { return ring + size_t(r % nring) * w5; };
  const bool gauss = p_.gaussian_window;
  const float* wk = win_kernel_.data();
  const double box_scale = 1.0 / (double(p_.winsize) * p_.winsize);
  // Vertical sums: 5 planes of w + 2 (m + 1) floats (padded m + 1 pixels each side); horizontal
  // sums (Gaussian window): 5 planes of w.
  const int vstride = w + 2 * (m + 1);
  float* vbuf = scratch;
  float* hs = vbuf + 5 * size_t(vstride);
  const float* rows[2 * 255 + 1];     // M's rows y - m .. y + m (winsize <= 255)
  int next = std::max(y0 - m, 0);     // the next row of M to make
  for (int y = y0; y < y1; ++y) {
    for (const int last = std::min(y + m, h - 1); next <= last; ++next) {
      float* mr = mrow(next);
      if (!msup) {
        k_->update_matrices_span(R0, R1, fin, w, h, next, 0, w, mr);
        continue;
      }
      const int* sp = msup->row(next);
      for (int si = 0; si < msup->count[size_t(next)]; ++si)
        k_->update_matrices_span(R0, R1, fin, w, h, next, sp[2 * si], sp[2 * si + 1], mr);
    }
    float* fl = fout + size_t(y) * w * 2;
    if (gauss) {
      for (int k = -m; k <= m; ++k) rows[k + m] = mrow(clampi(y + k, 0, h - 1));
      if (!fsup) {
        k_->update_flow_gauss_span(rows, w, m, wk, 0, w, vbuf, hs, fl);
        continue;
      }
      const int* sp = fsup->row(y);
      for (int si = 0; si < fsup->count[size_t(y)]; ++si)
        k_->update_flow_gauss_span(rows, w, m, wk, sp[2 * si], sp[2 * si + 1], vbuf, hs, fl);
      continue;
    }
    // Box window: running sums, vertical (restarting every kBandRows rows; y0 is one) then
    // horizontal in double, plane by plane.
    for (int c = 0; c < 5; ++c) {
      float* vs = vbuf + size_t(c) * vstride + m + 1;
      const size_t off = size_t(c) * w;
      if (y % kBandRows == 0 || y == y0) {
        for (int x = 0; x < w; ++x) vs[x] = 0;
        for (int k = -m; k <= m; ++k) {
          const float* r = mrow(clampi(y + k, 0, h - 1)) + off;
          for (int x = 0; x < w; ++x) vs[x] += r[x];
        }
      } else {  // slide the box down one row
        const float* add = mrow(std::min(y + m, h - 1)) + off;
        const float* sub = mrow(std::max(y - m - 1, 0)) + off;
        for (int x = 0; x < w; ++x) vs[x] += add[x] - sub[x];
      }
      for (int k = 1; k <= m + 1; ++k) {
        vs[-k] = vs[0];
        vs[w - 1 + k] = vs[w - 1];
      }
    }
    // The 5 running sums in registers (spelled out: a loop over the planes kept them in memory).
    const float* v0 = vbuf + m + 1;
    const float *v1 = v0 + vstride, *v2 = v1 + vstride, *v3 = v2 + vstride, *v4 = v3 + vstride;
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0;
    for (int k = -m - 1; k < m; ++k) {
      s0 += v0[k];
      s1 += v1[k];
      s2 += v2[k];
      s3 += v3[k];
      s4 += v4[k];
    }
    for (int x = 0; x < w; ++x) {
      const int a = x + m, b = x - m - 1;
      s0 += double(v0[a]) - v0[b];
      s1 += double(v1[a]) - v1[b];
      s2 += double(v2[a]) - v2[b];
      s3 += double(v3[a]) - v3[b];
      s4 += double(v4[a]) - v4[b];
      const double g11 = s0 * box_scale, g12 = s1 * box_scale, g22 = s2 * box_scale;
      const double h1 = s3 * box_scale, h2 = s4 * box_scale;
      const double idet = 1.0 / (g11 * g22 - g12 * g12 + kDetRegulariser);
      fl[2 * x] = float((g22 * h1 - g12 * h2) * idet);
      fl[2 * x + 1] = float((g11 * h2 - g12 * h1) * idet);
    }
  }
}

void Farneback::use_simd(SimdLevel level) {
  k_ = &kernels::kernels_for(cap_simd_level(level, simd_level()));
}

Status Farneback::compute(const ImageU8& prev, const ImageU8& next, ImageF* out, Roi roi) {
  return run(prev, next, out, nullptr, roi, nullptr, 0);
}

Status Farneback::compute_pair(const ImageU8& prev, const ImageU8& next, ImageF* fwd, ImageF* bwd, Roi roi) {
  if (!bwd) return Status::Error("farneback: compute_pair needs a backward flow image");
  return run(prev, next, fwd, bwd, roi, nullptr, 0);
}

Status Farneback::compute_pair_at(const ImageU8& prev, const ImageU8& next, const double* points, int n, ImageF* fwd,
                                  ImageF* bwd, Roi roi) {
  if (!bwd) return Status::Error("farneback: compute_pair_at needs a backward flow image");
  if (n < 0 || (n > 0 && !points)) return Status::Errorf("farneback: compute_pair_at with %d points", n);
  return run(prev, next, fwd, bwd, roi, points, n);
}

// The footprints (2x2 pixels) sample_flow reads at POINTS (dir 0) or at their forward
// destinations p + F(p) (dir 1, F = FWD, the finished forward flow), inside the level, as
// sup_[dir][0]; then sup_[dir][j] = sup_[dir][j - 1] grown by the window radius, j = 1..K.
void Farneback::plan_support(int dir, const double* points, int n, int w, int h, const float* fwd) {
  uint8_t* mask = mask_.data();
  std::fill(mask, mask + size_t(w) * h, uint8_t(0));
  for (int i = 0; i < n; ++i) {
    double px = points[2 * i], py = points[2 * i + 1];
    if (!(px >= 0 && py >= 0 && px < w && py < h)) continue;  // forward_backward_check skips it
    if (dir == 1) {
      double f[2];
      sample_flow_raw(fwd, w, h, px, py, f);
      px += f[0];
      py += f[1];
      if (!(px >= 0 && py >= 0 && px < w && py < h)) continue;
    }
    int x0, y0;
    sample_flow_raw(nullptr, w, h, px, py, nullptr, &x0, &y0);
    const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    mask[size_t(y0) * w + x0] = mask[size_t(y0) * w + x1] = 1;
    mask[size_t(y1) * w + x0] = mask[size_t(y1) * w + x1] = 1;
  }
  Support& s0 = sup_[dir][0];
  two_tasks([&](int t) {  // rows are independent: two halves
    for (int y = t == 0 ? 0 : h / 2; y < (t == 0 ? h / 2 : h); ++y) {
      const uint8_t* r = mask + size_t(y) * w;
      int* sp = s0.span.data() + size_t(y) * kMaxSpans * 2;
      int ns = 0;
      for (int x = 0; x < w;) {
        if (!r[x]) {
          uint64_t eight;  // mostly zero: skip 8 at a time
          while (x + 8 <= w && (std::memcpy(&eight, r + x, 8), eight == 0)) x += 8;
          if (x < w && !r[x]) ++x;
          continue;
        }
        int e = x + 1;
        while (e < w && r[e]) ++e;
        if (ns > 0 && (x - sp[2 * ns - 1] < kSpanGap || ns == kMaxSpans)) {
          sp[2 * ns - 1] = e;  // merge into the previous span
        } else {
          sp[2 * ns] = x;
          sp[2 * ns + 1] = e;
          ++ns;
        }
        x = e;
      }
      s0.count[size_t(y)] = ns;
    }
  });
  const int m = p_.winsize / 2;
  for (int j = 1; j <= p_.iterations; ++j)  // rows are independent: two halves
    two_tasks([&](int t) {
      dilate_support(sup_[dir][j - 1], m, w, h, t == 0 ? 0 : h / 2, t == 0 ? h / 2 : h, t, &sup_[dir][j]);
    });
}

// Span lists A (NA spans) and B (NB) merged in order of x0 into OUT, each span grown by G
// pixels (clipped to [0, w)); a span less than kSpanGap from the last one, or beyond kMaxSpans,
// joins it. Returns the number of spans. The result covers both inputs' grown spans.
int Farneback::merge_spans(const int* a, int na, const int* b, int nb, int g, int w, int* out) {
  int ns = 0, i = 0, j = 0;
  while (i < na || j < nb) {
    const int* s = (j >= nb || (i < na && a[2 * i] <= b[2 * j])) ? a + 2 * i++ : b + 2 * j++;
    const int x0 = std::max(s[0] - g, 0), x1 = std::min(s[1] + g, w);
    if (ns > 0 && (x0 - out[2 * ns - 1] < kSpanGap || ns == kMaxSpans)) {
      out[2 * ns - 1] = std::max(out[2 * ns - 1], x1);
    } else {
      out[2 * ns] = x0;
      out[2 * ns + 1] = x1;
      ++ns;
    }
  }
  return ns;
}

// Rows [Y0, Y1) of OUT = IN grown by R pixels in x and y (square), clipped to the w x h level; a
// superset stays a superset (merged gaps and spans only add pixels). With L the largest power of
// two <= 2 R + 1 and U_L(t) the union of rows t .. t + L - 1 of IN (by doubling: U_2k(t) = U_k(t)
// + U_k(t + k), rows past the level empty), row y of OUT is U_L(y - R) + U_L(y + R - L + 1) (row
// indices clamped to the level: that only adds rows) grown by R: three 2-way merges a row for
// R = 3. The U rows live in slot SLOT's two scratch supports.
void Farneback::dilate_support(const Support& in, int r, int w, int h, int y0, int y1, int slot, Support* out) {
  int L = 1;
  while (2 * L <= 2 * r + 1) L *= 2;
  const int ta = clampi(y0 - r, 0, h - 1), tb = clampi(y1 + r - L, 0, h - 1);  // U_L's rows needed
  const Support* cur = &in;
  int parity = 0;
  for (int k = 1; k < L; k *= 2) {
    Support* nxt = &dil_[slot][parity];
    parity ^= 1;
    for (int t = ta, te = std::min(tb + L - 2 * k, h - 1); t <= te; ++t) {
      const bool two = t + k <= h - 1;
      nxt->count[size_t(t)] = merge_spans(cur->row(t), cur->count[size_t(t)], two ? cur->row(t + k) : nullptr,
                                          two ? cur->count[size_t(t + k)] : 0, 0, w,
                                          nxt->span.data() + size_t(t) * kMaxSpans * 2);
    }
    cur = nxt;
  }
  for (int y = y0; y < y1; ++y) {
    const int a = clampi(y - r, 0, h - 1), b = clampi(y + r - L + 1, 0, h - 1);
    out->count[size_t(y)] = merge_spans(cur->row(a), cur->count[size_t(a)], cur->row(b), b == a ? 0 : cur->count[size_t(b)],
                                        r, w, out->span.data() + size_t(y) * kMaxSpans * 2);
  }
}

Status Farneback::run(const ImageU8& prev, const ImageU8& next, ImageF* out, ImageF* out_bwd, Roi roi,
                      const double* points, int npoints) {
  if (prev.empty() || next.empty()) return Status::Error("farneback: empty image");
  if (prev.width() != next.width() || prev.height() != next.height() || prev.channels() != next.channels())
    return Status::Errorf("farneback: frames differ in size (%dx%dx%d vs %dx%dx%d)", prev.width(), prev.height(),
                          prev.channels(), next.width(), next.height(), next.channels());
  if (prev.channels() != 1 && prev.channels() != 3)
    return Status::Errorf("farneback: %d channels, expected 1 (grey) or 3 (RGB)", prev.channels());
  if (roi.width <= 0 || roi.height <= 0) roi = Roi{0, 0, prev.width(), prev.height()};
  const int x0 = std::max(roi.x, 0), y0 = std::max(roi.y, 0);
  const int x1 = std::min(roi.x + roi.width, prev.width()), y1 = std::min(roi.y + roi.height, prev.height());
  if (x1 - x0 < 2 * kBorder || y1 - y0 < 2 * kBorder)
    return Status::Errorf("farneback: ROI (%d,%d %dx%d) leaves %dx%d px inside the %dx%d image, need >= %d a side",
                          roi.x, roi.y, roi.width, roi.height, std::max(0, x1 - x0), std::max(0, y1 - y0), prev.width(),
                          prev.height(), 2 * kBorder);
  roi_ = Roi{x0, y0, x1 - x0, y1 - y0};
  if (roi_.width > max_w_ || roi_.height > max_h_)
    return Status::Errorf("farneback: ROI %dx%d exceeds the planned %dx%d", roi_.width, roi_.height, max_w_, max_h_);
  if (size_t(roi_.width) * size_t(roi_.height) > max_px_)
    return Status::Errorf("farneback: ROI %dx%d (%zu px) exceeds the planned %zu px", roi_.width, roi_.height,
                          size_t(roi_.width) * size_t(roi_.height), max_px_);
  W_ = roi_.width;
  H_ = roi_.height;
  const ImageU8* img[2] = {&prev, &next};

  int levels = 0;
  {
    double scale = 1;
    for (; levels < p_.levels; ++levels) {
      scale *= p_.pyr_scale;
      if (W_ * scale < kMinLevelSide || H_ * scale < kMinLevelSide) break;
    }
  }
  // Direction 0: frame 0 -> frame 1; direction 1 (pairs only): frame 1 -> frame 0. Both share
  // the pyramid and the polynomial expansions, and each equals a separate compute() bit for bit.
  // Tasks (fixed, two at a time): the two frames' level images and expansions; then the two
  // directions' whole level, or, when there is one direction or the backward one needs the
  // finished forward flow (sparse finest level), each direction's iterations in two row ranges.
  const int dirs = out_bwd ? 2 : 1;
  const int K = p_.iterations;
  float* res[2] = {flow_a_.data(), flow_c_.data()};    // direction d's flow of the last level done
  float* spare[2] = {flow_b_.data(), flow_d_.data()};  // and its other buffer
  float* free_fwd[2] = {nullptr, nullptr};  // sparse finest level: the forward buffers once it is done
  // Direction d's output: the sampled pixels (sup_[d][0]) of its finest flow SRC, 0 elsewhere.
  auto copy_sampled = [&](int d, const float* src, ImageF* out_d) {
    out_d->reset(W_, H_, 2);
    float* o = out_d->data();
    std::fill(o, o + size_t(W_) * H_ * 2, 0.f);
    const Support& s0 = sup_[d][0];
    for (int y = 0; y < H_; ++y)
      for (int si = 0; si < s0.count[size_t(y)]; ++si) {
        const size_t a = (size_t(y) * W_ + s0.row(y)[2 * si]) * 2, b = (size_t(y) * W_ + s0.row(y)[2 * si + 1]) * 2;
        std::copy(src + a, src + b, o + a);
      }
  };
  int pw = 0, ph = 0;
  for (int k = levels; k >= 0; --k) {
    double scale = 1;
    for (int i = 0; i < k; ++i) scale *= p_.pyr_scale;
    const double sigma = (1.0 / scale - 1) * 0.5;
    const int ksize = std::max(3, int(std::lrint(sigma * 5)) | 1);
    const int lw = int(std::lrint(W_ * scale)), lh = int(std::lrint(H_ * scale));
    set_level_kernel(k == 0 ? 0.0 : sigma, ksize);
    for (int x = 0; x < lw; ++x) resample_coord(x, double(W_) / lw, W_, &up_col_[x], &up_col_[lw + x], &up_w_[x]);
    two_tasks([&](int f) {
      if (k == levels) load(*img[f], roi_, &fr_[f]);
      const float* level = build_level(&fr_[f], lw, lh, ksize, scratch_.data() + size_t(f) * scratch_per_slot_, k == 0);
      poly_expand(level, lw, lh, fr_[f].R.data(), scratch_.data() + size_t(f) * scratch_per_slot_);
    });
    if (k < levels)
      for (int x = 0; x < lw; ++x)
        resample_coord(x, double(pw) / lw, pw, &flow_col_[x], &flow_col_[lw + x], &flow_w_[x]);
    // Sparse evaluation: only the finest level, and only when the window is Gaussian.
    const bool sparse = points && k == 0 && p_.gaussian_window;
    if (dirs == 2 && !sparse) {
      two_tasks([&](int d) {
        float* a = spare[d];  // this level's flow: upsampled, then K iterations alternating a, b
        float* b = res[d];
        if (k == levels) std::fill(a, a + size_t(lw) * lh * 2, 0.f);
        else upsample_rows(res[d], pw, ph, a, lw, lh, 0, lh, nullptr);
        for (int it = 0; it < K; ++it) {
          iterate_rows(fr_[d].R.data(), fr_[1 - d].R.data(), a, b, lw, lh, 0, lh, nullptr, nullptr, d);
          std::swap(a, b);
        }
        res[d] = a;
        spare[d] = b;
      });
    } else {
      for (int d = 0; d < dirs; ++d) {
        // d = 1 reads the forward flow from its output (the same values at the sampled pixels)
        if (sparse) plan_support(d, points, npoints, lw, lh, d == 1 ? out->data() : res[0]);
        const Support* sup = sparse ? sup_[d].data() : nullptr;  // sup[j]: needed after the last j iterations
        // Two row ranges [0, ys), [ys, lh), ys a multiple of kBandRows (the box window's restarts)
        // near half of the flow pixels of SP (the split only balances the work, any gives the same bytes).
        auto split = [&](const Support* sp) {
          long total = 0;
          for (int y = 0; y < lh; ++y) {
            if (!sp) {
              total += lw;
              continue;
            }
            for (int si = 0; si < sp->count[size_t(y)]; ++si) total += sp->row(y)[2 * si + 1] - sp->row(y)[2 * si];
          }
          long acc = 0;
          for (int y = 0; y < lh; ++y) {
            if (y % kBandRows == 0 && 2 * acc >= total) return y;
            if (!sp) acc += lw;
            else
              for (int si = 0; si < sp->count[size_t(y)]; ++si) acc += sp->row(y)[2 * si + 1] - sp->row(y)[2 * si];
          }
          return lh;
        };
        float* a = spare[d];
        float* b = res[d];
        if (sparse && d == 1) {
          // The forward flow is final and already in its output (copied below, before this
          // direction): its two buffers take the backward one's finest level, so the backward
          // buffers hold only the coarser levels (a quarter of the ROI at most).
          a = free_fwd[0];
          b = free_fwd[1];
        }
        if (k == levels) {
          std::fill(a, a + size_t(lw) * lh * 2, 0.f);
        } else {
          const int ys = split(sup ? &sup[K] : nullptr);
          two_tasks([&](int t) {
            upsample_rows(res[d], pw, ph, a, lw, lh, t == 0 ? 0 : ys, t == 0 ? ys : lh, sup ? &sup[K] : nullptr);
          });
        }
        for (int it = 0; it < K; ++it) {
          const Support* ms = sup ? &sup[K - it] : nullptr;  // M where this iteration's flow reads it
          const Support* fs = sup ? &sup[K - 1 - it] : nullptr;
          const int ys = split(fs);
          two_tasks([&](int t) {
            iterate_rows(fr_[d].R.data(), fr_[1 - d].R.data(), a, b, lw, lh, t == 0 ? 0 : ys, t == 0 ? ys : lh, ms, fs,
                         t);
          });
          std::swap(a, b);
        }
        res[d] = a;
        spare[d] = b;
        if (sparse && d == 0) {
          copy_sampled(0, res[0], out);
          free_fwd[0] = spare[0];
          free_fwd[1] = res[0];
          res[0] = nullptr;  // its buffers now belong to the backward direction
        }
      }
    }
    pw = lw;
    ph = lh;
  }
  ImageF* outs[2] = {out, out_bwd};
  two_tasks([&](int d) {  // one direction each
    if (d >= dirs || !res[d]) return;  // (sparse: the forward one was copied before the backward ran)
    if (!(points && p_.gaussian_window)) {
      outs[d]->reset(W_, H_, 2);
      std::copy(res[d], res[d] + size_t(W_) * H_ * 2, outs[d]->data());
      return;
    }
    copy_sampled(d, res[d], outs[d]);
  });
  return Status::Ok();
}

void sample_flow(const ImageF& flow, double x, double y, double out[2]) {
  sample_flow_raw(flow.data(), flow.width(), flow.height(), x, y, out);
}

int forward_backward_check(const ImageF& fwd, const ImageF& bwd, const double* points, int n, double max_error_px,
                           double* dest, uint8_t* ok) {
  int good = 0;
  for (int i = 0; i < n; ++i) {
    const double px = points[2 * i], py = points[2 * i + 1];
    double f[2] = {0, 0}, b[2] = {0, 0};
    ok[i] = 0;
    dest[2 * i] = px;
    dest[2 * i + 1] = py;
    if (!(px >= 0 && py >= 0 && px < fwd.width() && py < fwd.height())) continue;
    sample_flow(fwd, px, py, f);
    const double qx = px + f[0], qy = py + f[1];
    dest[2 * i] = qx;
    dest[2 * i + 1] = qy;
    if (!(qx >= 0 && qy >= 0 && qx < bwd.width() && qy < bwd.height())) continue;
    sample_flow(bwd, qx, qy, b);
    const double ex = qx + b[0] - px, ey = qy + b[1] - py;
    if (ex * ex + ey * ey <= max_error_px * max_error_px) {
      ok[i] = 1;
      ++good;
    }
  }
  return good;
}

}  // namespace flow
}  // namespace mtc
