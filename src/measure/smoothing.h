// measure/smoothing.h — the one-euro filter MediaPipe's pose graph applies to the body net's two
// auxiliary (alignment) landmarks before it derives the next frame's body ROI from them
// (PoseLandmarkFiltering: always on for the auxiliary rows, whatever smooth_landmarks says; the
// 33 output landmarks are not filtered here). Re-derived from the filter's definition
// (Casiez et al., "1 Euro filter", CHI 2012) and MediaPipe's documented use of it:
//   per coordinate: frequency f from the time between samples (f0 until two samples are seen);
//   derivative dx = (x - x_prev_raw) * value_scale * f, low-passed with alpha(d_cutoff);
//   cutoff = min_cutoff + beta * |dx_hat|; x_hat = low-pass of x with alpha(cutoff);
//   alpha(c) = 1 / (1 + tau / te), tau = 1 / (2 pi c), te = 1 / f.
//   value_scale = 1 / object scale: the speed is measured relative to the object's size. The
//   object scale is that of the ROI the two points give (PoseLandmarkFiltering passes it as
//   OBJECT_SCALE_ROI): the mean of the ROI's width and height in px, i.e. the box side
//   2 |scale point - hip centre| before the 1.25 enlargement (AlignmentPointsRects).
//   A sample whose time is not after the previous one passes through unfiltered and unrecorded
//   (so a first sample at t = 0 only starts the clock, as in MediaPipe).
// Units: points in image px, time in seconds. No allocation.
#pragma once
#include <cstdint>

#include "measure/geometry.h"

namespace mtc {
namespace measure {

struct OneEuroOptions {
  double frequency = 30.0;     // Hz, used until two timestamps are known
  double min_cutoff = 0.01;    // Hz  } MediaPipe's setting for the auxiliary landmarks
  double beta = 10.0;          //     } (pose_landmark_filtering.pbtxt)
  double derivative_cutoff = 1.0;  // Hz
};

class OneEuro1 {
 public:
  void reset() { has_ = has_d_ = false; last_us_ = 0; freq_ = 0; }
  // One sample at time T_US (microseconds); returns the filtered value.
  double apply(int64_t t_us, double value_scale, double x, const OneEuroOptions& o);

 private:
  bool has_ = false, has_d_ = false;
  double x_hat_ = 0, x_raw_ = 0, dx_hat_ = 0, freq_ = 0;
  int64_t last_us_ = 0;
};

// The body ROI's alignment points (hip centre, scale point), filtered together.
class AlignmentSmoother {
 public:
  void reset();
  // Filters P[0..1] in place at time T_S (seconds).
  void apply(double t_s, Vec2* p);
  OneEuroOptions options;

 private:
  OneEuro1 f_[4];
};

}  // namespace measure
}  // namespace mtc
