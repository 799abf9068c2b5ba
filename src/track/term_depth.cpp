// track/term_depth.cpp — F_Δz (Eq. 3.15) and its pelvis-relative variant: rows and normal equations.
#include "track/term_depth.h"

#include <cmath>

namespace mtc {
namespace track {

void DepthTerm::init(const TrackOptions& opt) {
  s_dz_ = std::sqrt(2.0 * opt.w_dz) * kCmPerM;
  relative_ = opt.w_dz_rel > 0;
  s_rel_ = relative_ ? std::sqrt(2.0 * opt.w_dz_rel) * kCmPerM : 0;
}

void DepthTerm::set_previous(const double (*joints)[3]) {
  for (int m = 0; m < model::kNumBodyJoints; ++m) prev_z_[m] = joints[m][2];
}

void DepthTerm::residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const {
  const bool want = J != nullptr;
  const int nf = kin.num_params();
  double* pj = want ? rows.pj.data() : nullptr;
  uint8_t* pm = want ? rows.marks.data() : nullptr;
  for (int m = 0; m < model::kNumBodyJoints; ++m) {
    double X[3] = {0, 0, 0};
    kin.add_joint(m, 1.0, X, pj, pm);
    r[m] = s_dz_ * (X[2] - prev_z_[m]);
    if (!want) continue;
    const int k = kin.take_columns(pm, rows.cand.data());
    for (int e = 0; e < k; ++e) rows.vals[size_t(e)] = s_dz_ * pj[2 * nf + rows.cand[size_t(e)]];
    rows.emit(J, nf, m, k);
    rows.clear(nf, k);
  }
}

void DepthTerm::relative_residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const {
  if (!relative_) return;
  const bool want = J != nullptr;
  const int nf = kin.num_params();
  double* pj = want ? rows.pj.data() : nullptr;
  uint8_t* pm = want ? rows.marks.data() : nullptr;
  for (int m = 1; m < model::kNumBodyJoints; ++m) {
    double X[3] = {0, 0, 0};
    kin.add_joint(m, 1.0, X, pj, pm);
    kin.add_joint(0, -1.0, X, pj, pm);
    r[m - 1] = s_rel_ * (X[2] - (prev_z_[m] - prev_z_[0]));
    if (!want) continue;
    const int k = kin.take_columns(pm, rows.cand.data());
    for (int e = 0; e < k; ++e) rows.vals[size_t(e)] = s_rel_ * pj[2 * nf + rows.cand[size_t(e)]];
    rows.emit(J, nf, m - 1, k);
    rows.clear(nf, k);
  }
}

// G = s e_zᵀ: Q = s² on z, b = s r on z.
void DepthTerm::add_normal(const double* r, JointMoments* jm) const {
  for (int m = 0; m < model::kNumBodyJoints; ++m) jm->q[m][2] += s_dz_ * s_dz_, jm->b[m][2] += s_dz_ * r[m];
}

void DepthTerm::add_relative_normal(const double* r, JointMoments* jm) const {
  if (!relative_) return;
  for (int m = 1; m < model::kNumBodyJoints; ++m) jm->qrel[m] = s_rel_ * s_rel_, jm->brel[m] = s_rel_ * r[m - 1];
}

}  // namespace track
}  // namespace mtc
