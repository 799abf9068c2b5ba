// flow/farneback.h — dense optical flow by polynomial expansion, after
//   G. Farnebäck, "Two-Frame Motion Estimation Based on Polynomial Expansion", Proc. 13th
//   Scandinavian Conference on Image Analysis (SCIA), LNCS 2749, pp. 363-370, 2003.
// Used by stage 3 (paper Sec. 3.4, Eq. 3.13: flow from the synthetic image to the frame).
//
// Frames and units: images are 8-bit grey (or RGB, converted with 0.299/0.587/0.114), pixels as
// in core/image.h. The output flow is a 2-channel float image on the same pixel grid (pixel i's
// value is the displacement of its centre i + 0.5): (dx, dy) in pixels, x right, y down, such
// that prev(p) ~ next(p + flow(p)). With an ROI, everything is in ROI-local pixels (the
// displacement itself does not depend on the origin).
//
// Algorithm (parameters as OpenCV's calcOpticalFlowFarneback, whose results we match):
//  1. Pyramid: level k has scale s = pyr_scale^k, size round(W s) x round(H s); its image is the
//     full-resolution frame blurred with a Gaussian of sigma (1/s - 1)/2 (kernel size
//     max(3, round(5 sigma) | 1); at k = 0 the 3-tap binomial 1/4, 1/2, 1/4), reflect-101 border,
//     then bilinearly resampled. Levels stop before a side would drop under 32 px.
//  2. Polynomial expansion (Sec. 2 of the paper): each neighbourhood (2 poly_n + 1)^2 is fitted
//     by f(x) ~ x^T A x + b^T x + c in the weighted least-squares sense with Gaussian
//     applicability of sigma poly_sigma, via separable correlations and the inverse of the 6x6
//     moment matrix (replicated border).
//  3. Displacement estimation (Sec. 4-7): with the current flow d, A = (A1(x) + A2(x + d)) / 2,
//     delta_b = -(b2(x + d) - b1(x)) / 2 + A d; the per-pixel products G = A^T A, h = A^T delta_b
//     are blurred over a winsize window (box, or Gaussian of sigma 0.3 * (winsize / 2) when
//     gaussian_window) and d = G^-1 h (det regularised by +1e-3). Pixels within 5 px of the
//     border have their A and delta_b attenuated (certainty). `iterations` times per level,
//     coarse to fine, the flow is upsampled bilinearly and scaled by 1 / pyr_scale.
//
// Sparse evaluation (compute_pair with points): a reader that samples the flow at a few points
// (sample_flow, bilinear) reads 2x2 pixels per point. At the finest level the flow at those
// pixels depends on the last iteration's matrices in a winsize window around them, which depend
// on the previous iteration's flow there, and so on: with K iterations and window radius m the
// work is confined to the pixels within K m of the sampled ones (row spans, Support below); the
// values there are bit for bit those of the dense computation. Coarser levels stay dense (their
// support grows by K m coarse pixels a level, little short of the ROI). Gaussian window only
// (the box window's running sums would change their rounding): the box runs dense.
//
// Memory: init() plans every buffer for a ROI of at most max_width x max_height and at most
// max_pixels pixels (0: max_width * max_height): per-pixel planes (frames, expansions, flows,
// mask) for max_pixels, per-row and per-column buffers for max_height and max_width (a caller
// whose ROI area is bounded, e.g. by a resolution switch, plans for that area); compute()
// allocates nothing and refuses a larger ROI. The per-pixel planes are core/zero_pages.h
// buffers laid out for the ROI (stride = ROI width), so only the pages of the largest ROI a run
// computes become resident, not the whole plan.
// The matrices G, h of an iteration live in a ring of 2 m + 2 rows per task (m = winsize / 2):
// row r of them depends only on row r of the flow, and row y of the new flow on rows y - m ..
// y + m of them, so each is made just before the first flow row that reads it. A row of them is
// 5 planes of w floats (G11, G12, G22, h1, h2), so the window sums and the 2x2 solve d = G^-1 h
// run 8 pixels at a time (farneback_kernels.h).
// Threads: a few coarse tasks, two at a time, fixed whatever the pool's size: the two frames'
// level image and expansion; then per level the two directions (compute_pair), or, where one
// direction waits for the other (compute_pair_at's finest level: the backward support comes from
// the finished forward flow) or there is only one (compute), each iteration in two row ranges
// (reading the previous iteration's flow, writing the other buffer). Every pixel is computed by
// the same per-pixel code whichever task does it, so the output is bit-identical for any
// ThreadPool size (or none).
#pragma once
#include <cstdint>
#include <vector>

#include "core/cpu.h"
#include "core/image.h"
#include "core/status.h"
#include "core/zero_pages.h"
#include "core/thread_pool.h"

namespace mtc {
namespace flow {
namespace kernels {
struct Kernels;  // farneback_kernels.h
}

struct FarnebackParams {
  double pyr_scale = 0.5;  // < 1
  int levels = 3;          // extra levels above the full-resolution one
  int winsize = 15;        // averaging window (pixels)
  int iterations = 3;      // per level
  int poly_n = 5;          // expansion neighbourhood half-width (window 2 poly_n + 1)
  double poly_sigma = 1.2; // Gaussian applicability sigma (pixels)
  bool gaussian_window = false;  // OpenCV's OPTFLOW_FARNEBACK_GAUSSIAN
};

struct Roi {
  int x = 0, y = 0, width = 0, height = 0;  // pixels; width/height 0 = the whole image
};

class Farneback {
 public:
  Status init(int max_width, int max_height, const FarnebackParams& params, ThreadPool* pool = nullptr,
              int64_t max_pixels = 0);

  // Dense flow prev -> next over ROI (clipped to the image; both images the same size).
  // FLOW is reset to roi.width x roi.height x 2 (reserve it at start-up to avoid allocation).
  Status compute(const ImageU8& prev, const ImageU8& next, ImageF* flow, Roi roi = Roi());
  // Both directions at once (prev -> next into FWD, next -> prev into BWD), sharing the pyramids
  // and polynomial expansions; each output equals the corresponding compute() bit for bit.
  Status compute_pair(const ImageU8& prev, const ImageU8& next, ImageF* fwd, ImageF* bwd, Roi roi = Roi());
  // The same, evaluated only where a forward-backward check at POINTS (N x 2, ROI-local pixels)
  // reads it: FWD equals compute_pair's at the 2x2 pixels sample_flow reads at each point inside
  // the ROI, BWD at those it reads at each destination p + FWD(p) inside the ROI; all other
  // pixels of both are 0 (gaussian_window; with the box window both are dense).
  Status compute_pair_at(const ImageU8& prev, const ImageU8& next, const double* points, int n, ImageF* fwd,
                         ImageF* bwd, Roi roi = Roi());
  // The ROI actually used by the last compute() (after clipping).
  Roi last_roi() const { return roi_; }
  const FarnebackParams& params() const { return p_; }
  // The loops' instruction set (init picks core/cpu.h's simd_level(); capped at it). All give
  // the same bytes (farneback_kernels.h); tests compare them.
  void use_simd(SimdLevel level);

 private:
  struct Frame {
    ZeroPages<float> full;       // ROI-sized grey float image (the finest level's image after it)
    ZeroPages<float> level;      // resampled level image (the coarser levels)
    ZeroPages<float> R;          // 5 coefficients per pixel: rx, ry, rxx, ryy, rxy (build_level's
                                 // scratch for the blur's intermediate and result before that)
  };
  // Rows of pixel spans [x0, x1), sorted and disjoint (gaps under kSpanGap merged): the part of
  // the finest level an iteration computes.
  struct Support {
    std::vector<int> count;  // spans per row
    std::vector<int> span;   // row y's spans at [y * kMaxSpans * 2, ...): x0, x1, x0, x1, ...
    const int* row(int y) const { return span.data() + size_t(y) * kMaxSpans * 2; }
  };
  static constexpr int kMaxSpans = 16;  // per row; more are merged into the last one
  static constexpr int kSpanGap = 8;    // px: closer spans are merged (shorter loops cost more)
  static constexpr int kSlots = 2;      // tasks at a time: each has its own M rows and scratch
  Status run(const ImageU8& prev, const ImageU8& next, ImageF* fwd, ImageF* bwd, Roi roi, const double* points, int n);
  // Support of the sampled pixels of POINTS (dir 0) or of their destinations under the forward
  // flow FWD (dir 1), then its dilations by j * (winsize / 2), j = 1..iterations (sup_[dir][j]).
  void plan_support(int dir, const double* points, int n, int w, int h, const float* fwd);
  void dilate_support(const Support& in, int r, int w, int h, int y0, int y1, int slot, Support* out);
  static int merge_spans(const int* a, int na, const int* b, int nb, int g, int w, int* out);
  void load(const ImageU8& img, const Roi& roi, Frame* f);
  void set_level_kernel(double sigma, int ksize);
  const float* build_level(Frame* f, int lw, int lh, int ksize, float* scratch, bool finest);
  void poly_expand(const float* src, int w, int h, float* R, float* scratch);
  // Bilinear upsampling of the coarser flow SRC (pw x ph) into rows [y0, y1) of DST (w x h, the
  // spans of SUP), vectors scaled by 1 / pyr_scale; flow_col_ holds the columns.
  void upsample_rows(const float* src, int pw, int ph, float* dst, int w, int h, int y0, int y1, const Support* sup);
  // One iteration (Sec. 4-7) over rows [y0, y1): M = G, h from flow FIN on the spans of MSUP (rows
  // y0 - m .. y1 + m - 1, kept in slot SLOT's ring of rows), then FOUT = G^-1 h on FSUP's spans
  // (both dense when null).
  void iterate_rows(const float* R0, const float* R1, const float* fin, float* fout, int w, int h, int y0, int y1,
                    const Support* msup, const Support* fsup, int slot);
  // Two fixed tasks (pool or not): the split never depends on the thread count.
  template <class F>
  void two_tasks(F&& f);

  FarnebackParams p_;
  ThreadPool* pool_ = nullptr;
  const kernels::Kernels* k_ = nullptr;
  int max_w_ = 0, max_h_ = 0, W_ = 0, H_ = 0;
  size_t max_px_ = 0;  // planned ROI area (pixels)
  Roi roi_;
  Frame fr_[2];
  std::vector<float> ring_;       // per slot: 2 m + 2 rows of M (5 planes of w), row y at y % (2 m + 2)
  size_t ring_per_slot_ = 0;
  ZeroPages<float> flow_a_, flow_b_;  // 2 per pixel, current and previous level (forward)
  ZeroPages<float> flow_c_, flow_d_;  // the same for the backward direction of compute_pair
  std::vector<float> scratch_;    // per slot row buffers
  size_t scratch_per_slot_ = 0;
  // Polynomial expansion kernels g, x g, x^2 g (index k + poly_n) and inverse-moment entries.
  std::vector<float> g_, xg_, xxg_;
  double ig_lin_ = 0, ig_c_sq_ = 0, ig_sq_sq_ = 0, ig_xy_ = 0;
  std::vector<float> win_kernel_;  // Gaussian window taps 0..m
  std::vector<float> level_kernel_;  // pyramid smoothing taps
  std::vector<int> up_col_;          // level resampling: source columns c0, c1 per column
  std::vector<float> up_w_;          // and the weight of c1
  std::vector<int> flow_col_;        // the same for the flow's upsampling
  std::vector<float> flow_w_;
  // Sparse evaluation: per direction, sup_[d][j] = the pixels needed after the last j iterations.
  std::vector<Support> sup_[2];
  ZeroPages<uint8_t> mask_;    // footprints of the sampled pixels (max_px_)
  Support dil_[kSlots][2];     // dilate_support's unions of row ranges (two buffers per slot)
};

constexpr int kBandRows = 8;  // the box window restarts its running sums every kBandRows rows

// Forward-backward consistency: for each point p (pixels in the flows' frame), q = p + F(p)
// (bilinear in FWD), r = q + B(q) (bilinear in BWD); the point is reliable when |r - p| <=
// max_error_px and q lies inside the flow image. DEST gets q (n x 2); OK gets 1/0. Returns the
// number of reliable points.
int forward_backward_check(const ImageF& fwd, const ImageF& bwd, const double* points, int n, double max_error_px,
                           double* dest, uint8_t* ok);

// Bilinear sample of a 2-channel flow at pixel position (x, y) (core/image.h frame), clamped.
void sample_flow(const ImageF& flow, double x, double y, double out[2]);

}  // namespace flow
}  // namespace mtc
