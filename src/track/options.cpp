// track/options.cpp — the "accurate" and "fast" presets of stage 3 (docs/track.md "Presets").
#include "track/options.h"

namespace mtc {
namespace track {

TrackOptions::TrackOptions() {
  lm.max_iterations = 10;  // with the θ prior about half the solves stop before it (docs/track.md "Solver")
  lm.function_tolerance = 1e-6;
  lm.parameter_tolerance = 1e-8;
  lm.gradient_tolerance = 1e-10;
  lm.envelope_cholesky = true;  // the unknowns are ordered children-first (track/kinematics.h)
  // Full resolution with a 7 px Gaussian window: a wider window lets the static background pull a
  // thin limb's flow towards zero (docs/track.md "Rounds and flow").
  flow.downscale = 1;
  flow.params.winsize = 7;
  flow.params.gaussian_window = true;
  // A flow ROI of 150000 px or more (a large person) runs at half resolution: a quarter of the flow.
  flow.half_resolution_min_roi_px = 150000;
  // A person's region of 150000 px or more: stage 3 works on the frame scaled down by 2, 4, ...
  // until the region is under 150000 working px (the flow then runs at that working resolution).
  work_max_roi_px = 150000;
  round1_half_resolution = true;  // round 2 re-flows at full resolution what round 1 left
  // The body mesh is closed and wound outwards: back faces never win the depth test, and culling
  // them halves the triangles drawn (render/raster.h).
  raster.cull_back_faces = true;
}

TrackOptions TrackOptions::fast() {
  TrackOptions o;
  o.flow.downscale = 2;
  o.flow.params.winsize = 5;
  o.flow.params.gaussian_window = true;
  o.rounds = 1;
  return o;
}

}  // namespace track
}  // namespace mtc
