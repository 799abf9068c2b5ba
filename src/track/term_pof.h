// track/term_pof.h — F_POF, the part orientation term of paper Eq. 3.5 (and its hand versions)
// inside Eq. 3.16:
//   F_POF = Σ_parts w_g c_p (1 − P̂_p · P̃_p),  P̃_p = (K_n − K_m) / |K_n − K_m|,
// over the layout's parts (fit/source.h) with stage 2's measured directions P̂_p (camera frame,
// unit) and confidences c_p, w_g = 25 for body parts (torso, limbs, feet) and 1 for each hand's parts
// (App. D: "weights 25, 1, 1"). In upper-body frames (FitFrame::upper_body) the layout's down parts
// point along camera +y with confidence 1 (paper Section 4.5, as stage 2 does).
// Rows: 3 per part, r = sqrt(w_g c) (P̃ − P̂), since |P̃ − P̂|² = 2 (1 − P̂·P̃).
// Normal equations: G = sqrt(w_g c) (I − u uᵀ) / |d| at d = K_n − K_m, a point of
// normal_equations.h with K_n's terms and K_m's negated (W = 0 for joint keypoints).
#pragma once

#include "fit/fitter.h"
#include "fit/source.h"
#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"

namespace mtc {
namespace track {

class PofTerm {
 public:
  // The frame's parts from OBS (layout L) with confidence >= min_confidence whose keypoints KP
  // maps (hand parts only with free_hands); HAND_SEEN[side] is set when a hand part is kept.
  void collect(const fit::Layout& L, const fit::FitFrame& obs, const TrackOptions& opt, Keypoints* kp,
               bool hand_seen[2]);
  void clear() { n_ = 0; }
  int num_parts() const { return n_; }

  int rows() const { return 3 * n_; }
  // False when a part's keypoints coincide. KP posed (with Jacobians when J is non-null).
  bool residuals(const Kinematics& kin, const Keypoints& kp, PointRows& rows, double* r, double* J) const;
  void add_normal(const Kinematics& kin, const Keypoints& kp, const double* r, MomentSink& S) const;

 private:
  int a_[fit::kMaxParts] = {}, b_[fit::kMaxParts] = {}, n_ = 0;  // keypoint slots of m and n
  double dir_[fit::kMaxParts][3] = {}, w_[fit::kMaxParts] = {};  // P̂, sqrt(w_g c)
};

}  // namespace track
}  // namespace mtc
