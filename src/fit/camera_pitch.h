// fit/camera_pitch.h — the camera's pitch estimated from stage 1's body measurements, for the
// gravity prior (fit/fitter.h FitFrame::gravity_down) when the pitch is not given.
//
// Frames and units
//  - camera frame of core/camera.h: x right, y down, z forward, metres; image px.
//  - pitch e, degrees: the optical axis e below the horizontal, the camera not rolled; the world's
//    down direction in the camera frame is then g(e) = (0, cos e, sin e) (--camera-pitch).
//
// Per frame (frame_pitch_deg): the body net's world landmarks (metric, hip-centred, camera axes)
// are turned about the camera's x axis by δ, placed at the translation that best reprojects them
// (Gauss-Newton on the pinhole projection of the frame's camera), and δ is chosen on a 1° grid,
// refined by a parabola, for the least confidence-weighted squared reprojection error against
// the net's 2D landmarks. The net's 3D pose leans less than the 2D shows for a tilted camera (its
// world landmarks come out nearly upright in the camera frame); the turn δ that makes the two
// agree, added to the torso's own pitch (mid-hip -> mid-shoulder about x), is the torso's pitch
// the 2D supports. A person who stands upright has that pitch equal to the camera's.
// Over a video (PitchEstimate) the running median of the frames so far is the estimate: a person
// leans forward and back, and the median keeps to where the torso is most of the time.
// docs/e2e.md "The camera's pitch from the video" has its error against the renders' pitch.
#pragma once
#include "core/camera.h"
#include "measure/measurements.h"

namespace mtc {
namespace fit {

// Grid of the per-frame estimate, degrees.
constexpr int kPitchMinDeg = -40, kPitchMaxDeg = 80;

// The torso's pitch consistent with both the world and the 2D landmarks of M under CAM
// (degrees, above). False (pitch untouched) without a body, or when fewer than 8 of the 17
// limb, foot and nose landmarks have visibility >= 0.5 inside the frame, or the shoulders, the
// hips, a knee and an ankle are not among them (a body cut at the waist has no vertical extent
// to compare).
bool frame_pitch_deg(const measure::Measurements& m, const PinholeCamera& cam, double* pitch);

// Running median of per-frame pitches (0.5° bins over the grid); fixed size, no allocation.
class PitchEstimate {
 public:
  void reset();
  void add(double pitch_deg);
  int count() const { return count_; }
  // The median of the pitches added (the lower middle bin's centre for an even count); 0 if none.
  double median_deg() const;

 private:
  static constexpr int kBins = 2 * (kPitchMaxDeg - kPitchMinDeg) + 1;
  int hist_[kBins] = {};
  int count_ = 0;
};

// The world's down direction g(PITCH_DEG) in the camera frame (above).
void gravity_from_pitch(double pitch_deg, double g[3]);

}  // namespace fit
}  // namespace mtc
