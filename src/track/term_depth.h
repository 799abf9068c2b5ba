// track/term_depth.h — F_Δz, the depth smoothness of paper Eq. 3.15:
//   F_Δz = w_Δz Σ_m (J_m^{+z}(i+1) − J_m^z(i))²
// over the 22 body joints, z in CENTIMETRES (the paper's Adam model is in cm; w_Δz = 0.25 from
// App. D applies to cm). Rows r_m = sqrt(2 w_Δz) 100 (J_m^z − J_m^z(i)), one per joint (the LM
// minimises 1/2 |r|²).
//
// The relative variant (not in the paper, w_dz_rel > 0; docs/track.md "Pelvis-relative depth"):
// the same on pelvis-relative depths, r_m = sqrt(2 w_rel) 100 ((J_m^z − J_0^z) − (J_m^z(i) −
// J_0^z(i))), joints 1..21: F_tex sees only x, y, and the absolute F_Δz lets each limb's depth follow
// the noisy POF measurement.
//
// Normal equations: both are rows on a joint T_m and fold into JointMoments
// (track/normal_equations.h).
#pragma once

#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"

namespace mtc {
namespace track {

class DepthTerm {
 public:
  void init(const TrackOptions& opt);
  // J_m^z(i): the previous frame's joints T_m (camera frame, metres), [kNumJoints][3].
  void set_previous(const double (*joints)[3]);

  int rows() const { return model::kNumBodyJoints; }
  int relative_rows() const { return relative_ ? model::kNumBodyJoints - 1 : 0; }
  // The rows into R (this term's first row) and, when non-null, J (its first row, stride num_params).
  void residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const;
  void relative_residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const;
  // Their (Q, b) per joint from the residuals R (this term's rows) into JM.
  void add_normal(const double* r, JointMoments* jm) const;
  void add_relative_normal(const double* r, JointMoments* jm) const;

 private:
  double s_dz_ = 0, s_rel_ = 0;  // sqrt(2 w) 100
  bool relative_ = false;
  double prev_z_[model::kNumBodyJoints] = {};  // J_m^z(i), metres
};

}  // namespace track
}  // namespace mtc
