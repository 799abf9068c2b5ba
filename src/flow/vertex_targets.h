// flow/vertex_targets.h — the flow half of stage 3's texture term (paper Sec. 3.4):
//   f_{i+1} = f(R(M_{i+1}, T_i), I_{i+1})          (Eq. 3.13, the flow of the synthetic image)
//   v'_n(i+1) = f_{i+1}(v_n(i+1))                   (the destinations used by F_tex, Eq. 3.14)
// for the visible vertices only, with a forward-backward check that drops unreliable ones.
// Model-agnostic: vertices come in as projected pixel positions plus visibility flags (from
// render::Rasterizer), images as RGB8 or grey.
//
// Frames and units: pixels (core/image.h) of the full frame for both inputs and outputs; the flow
// is computed only on the ROI = bounding box of the visible vertices grown by roi_margin_px and
// clipped to the frame (the person), in ROI-local pixels internally (optionally at half
// resolution, TargetOptions::downscale).
#pragma once
#include <cstdint>
#include <vector>

#include "flow/farneback.h"

namespace mtc {
namespace flow {

struct TargetOptions {
  FarnebackParams params;
  double fb_max_error_px = 1.0;  // forward-backward round trip tolerance (frame px, see compute())
  int roi_margin_px = 24;
  // 1: flow at full resolution; 2: the ROI of both images is averaged 2x2 first and the flow
  // (computed at half resolution, a quarter of the work) is scaled back to full-resolution px.
  int downscale = 1;
  // ROI-size-adaptive resolution (0 = off): with downscale 1, a compute() whose ROI (the visible
  // vertices' bounding box grown by roi_margin_px and clipped to the frame) covers at least this
  // many full-resolution pixels runs at half resolution as downscale 2 does. Decided per call
  // from the ROI alone (deterministic, independent of the thread count); both resolutions are
  // planned by init(). A large person has large displacements and texture features, so half
  // resolution loses little there and costs a quarter of the flow (docs/track.md, "Rounds and flow").
  int half_resolution_min_roi_px = 0;
  // Targets only for vertices 0, k, 2k, ... (the others get ok = 0), e.g. F_tex's
  // TrackOptions::vertex_stride; the ROI still bounds every visible vertex. The flow is evaluated
  // only where their forward-backward check reads it (Farneback::compute_pair_at), so the work
  // shrinks with the number of targets (Gaussian window; the box window runs dense).
  int vertex_stride = 1;
};

// The most pixels one compute()'s flow can span for frames up to MAX_WIDTH x MAX_HEIGHT (what
// init() plans the flow for): a full-resolution ROI is smaller than half_resolution_min_roi_px
// (when set), a half-resolution one at most (max_width / 2) x (max_height / 2), so with the
// resolution switch the flow's planes grow with a quarter of the frame, not the whole frame.
int64_t max_flow_pixels(int max_width, int max_height, const TargetOptions& opt);

class VertexFlowTargets {
 public:
  Status init(int max_width, int max_height, int max_vertices, const TargetOptions& opt, ThreadPool* pool = nullptr);

  // SYNTHETIC = R(M_{i+1}, T_i) and FRAME = I_{i+1}, same size. For each vertex n with
  // visible[n] (and n a multiple of vertex_stride), dest[2n..2n+1] = vertex_px + forward flow at vertex_px and ok[n] = 1 when the
  // round trip (forward, then backward flow at the destination) returns within
  // fb_max_error_px; other vertices get ok[n] = 0 and dest = vertex_px. Returns (via *kept) the
  // number of ok vertices. HALF_RESOLUTION: this call at half resolution whatever the options.
  // FRAME_PX_PER_PX: the images are the frame scaled down by this factor (stage 3's working
  // resolution); fb_max_error_px stays in the frame's pixels (the tolerance in the images' pixels
  // is fb_max_error_px / FRAME_PX_PER_PX), and downscale 2 and half_resolution_min_roi_px, which
  // ask for half the frame's resolution, do not halve images already at half of it or coarser.
  // Positions in and out are in the images' pixels.
  Status compute(const ImageU8& synthetic, const ImageU8& frame, const double* vertex_px, const uint8_t* visible,
                 int num_vertices, double* dest, uint8_t* ok, int* kept = nullptr, bool half_resolution = false,
                 double frame_px_per_px = 1.0);

  // Of the last compute, ROI-local (at 1/last_downscale()); only the pixels the check read are
  // set, the rest is 0 (Farneback::compute_pair_at).
  const ImageF& forward_flow() const { return fwd_; }
  Roi roi() const { return roi_; }
  int last_downscale() const { return last_downscale_; }  // 1 or 2: the resolution of the last compute

 private:
  TargetOptions opt_;
  Farneback fb_;
  ImageF fwd_, bwd_;
  ImageU8 half_[2];  // downscale 2: the ROI of both images at half resolution
  Roi roi_;
  int last_downscale_ = 1;
  int max_v_ = 0;
  std::vector<double> local_, local_dest_;
  std::vector<uint8_t> local_ok_;
  std::vector<int> index_;
};

}  // namespace flow
}  // namespace mtc
