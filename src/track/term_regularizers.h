// track/term_regularizers.h — terms the paper does NOT have (Eq. 3.16 has F_tex, F_Δz, F_POF, F^F
// only). Each is a weak pull that keeps the recursion of Sec. 3.4 stable where the paper's terms
// leave a direction unobserved; each has its measurement in docs/track.md and 0 turns it off.
//
// - Pull to stage 2 (w_stage2, cm^-2; "Pull to stage 2"): w Σ_{m=0..21} |J_m − J_m(Ψ_{i+1})|²
//   towards stage 2's 3D joints (camera frame), a complementary filter against drift: T_i extracted
//   with a misaligned Ψ_i^+ carries that error into frame i+1. Rows r = sqrt(2 w) 100 (J_m − J_m(Ψ_{i+1})).
// - Smoothness of unseen joints (w_dxy_unseen, cm^-2; "Unseen joints"): body joint m > 0 whose
//   parent's subtree has fewer than min_joint_evidence F_tex vertices (by main skinning joint) gets
//   w Σ |J_m − J_m(i)|² in x, y, z: a limb outside the frame has no flow, and freed on the weak
//   F_POF / F_Δz alone it swings far more than stage 2. Rows r = sqrt(2 w) 100 (J_m − J_m(i)).
// - θ prior (w_theta_prior, rad^-2; "θ prior"): w Σ_k |θ_k − θ_k(Ψ_{i+1})|² over every joint free in
//   the LM (axis-angle, the root's θ too, not t): without it JᵀJ is near-singular (a finger bone's
//   twist, a toe's θ) and the LM takes huge steps there. Rows r = sqrt(2 w) (θ_k − θ_k(Ψ_{i+1})).
//
// Normal equations: the two joint terms fold into JointMoments (track/normal_equations.h); the θ
// prior is s² on A's diagonal and s r in g.
#pragma once

#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"

namespace mtc {
namespace track {

class Stage2Pull {
 public:
  void init(const TrackOptions& opt);
  void set_target(const double (*joints)[3]);  // J_m(Ψ_{i+1}), camera frame, metres
  int rows() const { return on_ ? 3 * model::kNumBodyJoints : 0; }
  void residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const;
  void add_normal(const double* r, JointMoments* jm) const;

 private:
  bool on_ = false;
  double s_ = 0;
  double target_[model::kNumBodyJoints][3] = {};
};

class UnseenSmoothness {
 public:
  void init(const TrackOptions& opt);
  void set_previous(const double (*joints)[3]);  // J_m(i), camera frame, metres
  // The round's unseen joints from the F_tex vertices IDS[0..n) (their main skinning joints).
  void choose(const Kinematics& kin, const int* ids, int n);
  int num_joints() const { return n_; }
  int rows() const { return 3 * n_; }
  void residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const;
  void add_normal(const double* r, JointMoments* jm) const;

 private:
  double w_ = 0, s_ = 0;
  int min_evidence_ = 0;
  double prev_[model::kNumBodyJoints][3] = {};
  int joints_[model::kNumBodyJoints] = {}, n_ = 0;
};

class ThetaPrior {
 public:
  void init(const TrackOptions& opt);
  // θ of stage 2's Ψ_{i+1} [kNumJoints][3], and the number of free joints (all get a prior).
  void set_target(const double (*theta)[3], int num_free);
  int rows() const { return 3 * n_; }
  void residuals(const Kinematics& kin, const model::Params& cur, double* r, double* J) const;
  void add_normal(const double* r, MomentSink& S) const;

 private:
  bool on_ = false;
  double s_ = 0;
  double target_[model::kNumJoints][3] = {};
  int n_ = 0;
};

}  // namespace track
}  // namespace mtc
