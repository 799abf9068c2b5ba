// track/term_face.h — F^F, the face keypoint term of paper Eq. 3.9 inside Eq. 3.16:
//   F^F = w_F Σ_f c_f |Π(K_f^+) − k̂_f|²,
// image pixels, over the layout's face keypoints (fit::Group::kFace) with stage 1's 2D positions
// k̂_f and confidences c_f. Rows: 2 per keypoint, r = sqrt(2 w_F c) (Π(K) − k̂).
//
// The same class gives the body 2D anchor (not in the paper, w_2d_body > 0, off by default;
// docs/track.md "Body 2D anchor"): the term over the body keypoints (torso, limbs, feet; no legs in
// upper-body frames), against drift of the recursion.
//
// Normal equations: G = sqrt(2 w c) dΠ/dX (2 x 3) at the keypoint, a point of normal_equations.h
// whose terms' weights need not sum to 1.
#pragma once

#include "core/camera.h"
#include "fit/fitter.h"
#include "fit/source.h"
#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"

namespace mtc {
namespace track {

class FaceTerm {
 public:
  enum class Kind { kFace, kBody2d };
  void init(Kind kind, const TrackOptions& opt, const PinholeCamera& cam);
  // The frame's keypoints of this kind from OBS (layout L) with confidence >= min_confidence and
  // finite positions that KP maps; none when the weight is 0.
  void collect(const fit::Layout& L, const fit::FitFrame& obs, Keypoints* kp);
  void clear() { n_ = 0; }
  int num_points() const { return n_; }

  int rows() const { return 2 * n_; }
  // False when a keypoint is behind the camera.
  bool residuals(const Kinematics& kin, const Keypoints& kp, PointRows& rows, double* r, double* J) const;
  void add_normal(const Kinematics& kin, Keypoints& kp, const double* r, MomentSink& S) const;

 private:
  Kind kind_ = Kind::kFace;
  double weight_ = 0, min_conf_ = 0, near_z_ = 0;
  PinholeCamera cam_;
  int slot_[fit::kMaxKeypoints] = {}, n_ = 0;
  double px_[fit::kMaxKeypoints][2] = {}, w_[fit::kMaxKeypoints] = {};  // k̂, sqrt(2 w c)
};

}  // namespace track
}  // namespace mtc
