// capture/smooth.h — a fixed-lag smoother of the fitted motion (`mtc capture --smooth L`,
// `e2e score --smooth L`; docs/animation.md "Smoothing").
//
// Each person's frame c is written once frames c+1..c+L are fitted (L frames of look-ahead; the
// output is delayed by L frames and the rest is flushed at the end of the run). Its parameters
// become a Gaussian-weighted mean over the window c-L..c+L of the same person's segment,
// cut to the frames of the segment there are near its ends (SmoothOptions::truncate_ends, the
// default; or shrunk symmetrically, h = min(L, frames before c, frames after c), so that motion
// at a constant rate passes unchanged and a segment's first and last frames are written as fitted).
//   t      (camera frame, metres): the weighted mean.
//   θ_j    (axis-angle, parent-relative; joint 0 global): each frame's rotation as a unit
//          quaternion, sign-flipped into the hemisphere of the centre frame's (q and -q are the
//          same rotation), weighted mean, renormalised, back to axis-angle on the centre's branch.
//          The normalised mean minimises the weighted squared chordal distances to the
//          window's (aligned) quaternions (the quaternion L2 mean of Hartley et al., "Rotation
//          averaging", IJCV 2013); for rotations a few frames apart it is close to the
//          geodesic mean.
//   σ      (expression coefficients): the weighted mean.
//   φ      (shape): the centre's (held constant per person once averaged, Section 3.3.2).
// Weights w_k = exp(-k² / (2 s²)), k = -h..h, with s = SmoothOptions::sigma frames (0: the
// default kSigmaPerLag x L, chosen on the benchmark's tuning part, docs/animation.md).
// For independent noise of variance v per frame, the mean has variance v Σw² / (Σw)²
// (smooth_noise_factor()).
// A segment is the frames a person is fitted in a row: it ends at a frame without the person
// (person = false or the id absent) and a new one starts at a frame whose stage-2 fit was cold
// (FrameResult::cold: the first frame of a person, a restart after a lost or implausible fit, a
// slot that now follows someone else), so a window never crosses a restart.
// Everything derived from the parameters (joints3d, joints2d, rot_global) is recomputed from the
// smoothed ones by forward kinematics (FramePoser); every other field is the centre frame's.
// Memory: init() plans a ring of 2L+1 frames of up to `slots` people, and with keep_images L+1
// frame images (for the overlay and texture outputs); push() and pop() allocate nothing.
// The result depends only on the frames pushed, never on the thread count.
#pragma once
#include <cstdint>
#include <memory>

#include "capture/capture.h"
#include "capture/people.h"
#include "core/image.h"
#include "core/status.h"

namespace mtc {
namespace capture {

constexpr int kMaxSmoothLag = 30;
// `mtc capture`'s lag in video (not with --vmc): chosen on the rendered benchmark's tuning part
// (docs/animation.md "Smoothing": its 40-frame clips, with truncate_ends)
constexpr int kDefaultSmoothLag = 3;
constexpr double kSigmaPerLag = 0.5;  // default Gaussian sigma per frame of lag (docs/animation.md)

struct SmoothOptions {
  int lag = 0;         // L frames of look-ahead and look-behind; 0: off
  double sigma = 0;    // Gaussian sigma in frames; 0: kSigmaPerLag x lag
  // Near a segment's ends the window is cut to the frames there are (c-back..c+ahead, each at
  // most L) instead of shrunk symmetrically: the ends are smoothed too, but a trend there is
  // pulled towards the segment's inside (true, the default, chosen on the benchmark's tuning
  // part; false: shrunk symmetrically, so a segment's first and last frames are written as fitted;
  // docs/animation.md). linear_ends (with truncate_ends): each parameter is the value at c of the
  // weighted least-squares line through the window (local linear regression, the same weights)
  // instead of the weighted mean; equal on a whole window, it keeps motion at a constant rate
  // unchanged at a cut one, but extrapolates the noise there (a measured alternative, off).
  bool truncate_ends = true;
  bool linear_ends = false;
  double sigma_frames() const { return sigma > 0 ? sigma : kSigmaPerLag * lag; }
};

// Bytes MotionSmoother::init plans for LAG, SLOTS and, with IMAGES, WIDTH x HEIGHT frame images
// (the --max-memory estimate, capture/pipeline.h MemoryEstimate::smooth); 0 for lag 0.
uint64_t smooth_memory_bytes(int lag, int slots, bool images, int width, int height);

// Variance factor Σw² / (Σw)² of the mean of 2h+1 frames of independent noise under the weights
// above (1 for h = 0).
double smooth_noise_factor(int h, double sigma);

// Joints, projections and global rotations of a FrameResult from its θ, φ, σ, t (what
// Capture::finish_ computes), with an evaluator of its own. No allocation after init().
class FramePoser {
 public:
  Status init(const Capture& cap);
  void pose(FrameResult* r);

 private:
  const model::BodyModel* body_ = nullptr;  // null: the skeleton model
  PinholeCamera cam_;
  model::Evaluator ev_;
  model::Params params_;
  std::unique_ptr<fit::SkeletonSource> skel_;
};

// The smoothed parameters of window frame WIN[h] (WIN: 2h+1 frames of one person's segment, in
// order) into OUT (a copy of WIN[h] with θ, t, σ replaced; joints not recomputed). h = 0: OUT is
// WIN[0] unchanged.
void smooth_window(const FrameResult* const* win, int h, double sigma, FrameResult* out);
// The same over WIN[0..BEFORE+AFTER] with the centre WIN[BEFORE] (SmoothOptions::truncate_ends);
// LINEAR: the local linear estimate at the centre (SmoothOptions::linear_ends).
void smooth_window(const FrameResult* const* win, int before, int after, double sigma, FrameResult* out,
                   bool linear = false);

// The weights l_k (k = 0..BEFORE+AFTER, summing to 1) that give the window's estimate at its
// frame BEFORE as sum_k l_k y_k: the normalised Gaussian weights w_k, or with LINEAR the local
// linear ones, l_k = w_k (S2 - x_k S1) / (S0 S2 - S1^2) with x_k = k - BEFORE and S_m = sum w_k x_k^m
// (negative for some frames of a one-sided window). No allocation.
void smooth_weights(int before, int after, double sigma, bool linear, double* l);

class MotionSmoother {
 public:
  // SLOTS people per frame at most (1: the one-person path). KEEP_IMAGES: pop() returns each
  // frame's image (WIDTH x HEIGHT RGB8), copied at push(). Allocates (start-up).
  Status init(const Capture& cap, const SmoothOptions& opt, int slots, bool keep_images, int width, int height);
  int lag() const { return opt_.lag; }
  // Frame FRAME_INDEX (the next in input order) with N people (N <= slots; one person: N = 1,
  // person possibly false) and, with keep_images, its image.
  void push(int frame_index, const PersonFrame* people, int n, const ImageU8* image);
  // The oldest frame not yet popped whose look-ahead is complete (all of it after finish()):
  // true and its smoothed people (posed) into OUT (capacity >= slots), *N, *FRAME_INDEX and with
  // keep_images *IMAGE (valid until the next push()); false when none is ready.
  bool pop(PersonFrame* out, int* n, int* frame_index, const ImageU8** image);
  // The input has ended: every frame pushed becomes ready for pop().
  void finish() { ended_ = true; }
  int pending() const { return int(pushed_ - popped_); }

 private:
  struct Slot {
    int n = 0;
    int frame = 0;
  };
  const PersonFrame* find_(int64_t q, int id) const;  // person ID in frame q (person = true), or null
  SmoothOptions opt_;
  int slots_ = 1, ring_ = 1;
  bool keep_images_ = false, ended_ = false;
  int64_t pushed_ = 0, popped_ = 0;  // frames pushed / popped (q = the run's frame count)
  std::unique_ptr<Slot[]> meta_;           // ring_
  std::unique_ptr<PersonFrame[]> people_;  // ring_ x slots_
  std::unique_ptr<ImageU8[]> images_;      // lag + 1
  std::unique_ptr<const FrameResult*[]> win_;  // 2 lag + 1
  FramePoser poser_;
};

}  // namespace capture
}  // namespace mtc
