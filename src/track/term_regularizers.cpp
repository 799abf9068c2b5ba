// track/term_regularizers.cpp — the terms not in the paper: rows and normal equations.
#include "track/term_regularizers.h"

#include <cmath>
#include <cstring>

namespace mtc {
namespace track {

namespace {
// Three rows r = SCALE (T_m − TARGET) in x, y, z into R[0..2], and their Jacobian into J's rows 0..2.
void joint_rows(const Kinematics& kin, PointRows& rows, int m, double scale, const double* target, double* r,
                double* J) {
  const bool want = J != nullptr;
  const int nf = kin.num_params();
  double* pj = want ? rows.pj.data() : nullptr;
  uint8_t* pm = want ? rows.marks.data() : nullptr;
  double X[3] = {0, 0, 0};
  kin.add_joint(m, 1.0, X, pj, pm);
  for (int a = 0; a < 3; ++a) r[a] = scale * (X[a] - target[a]);
  if (!want) return;
  const int k = kin.take_columns(pm, rows.cand.data());
  for (int a = 0; a < 3; ++a)
    for (int e = 0; e < k; ++e) rows.vals[size_t(a) * kMaxFree + e] = scale * pj[a * nf + rows.cand[size_t(e)]];
  rows.emit_rows(J, nf, 0, 3, k);
  rows.clear(nf, k);
}
}  // namespace

// ---- Pull to stage 2 ----

void Stage2Pull::init(const TrackOptions& opt) {
  on_ = opt.w_stage2 > 0;
  s_ = on_ ? std::sqrt(2.0 * opt.w_stage2) * kCmPerM : 0;
}

void Stage2Pull::set_target(const double (*joints)[3]) {
  std::memcpy(&target_[0][0], &joints[0][0], sizeof(target_));
}

void Stage2Pull::residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const {
  if (!on_) return;
  const int nf = kin.num_params();
  for (int m = 0; m < model::kNumBodyJoints; ++m)
    joint_rows(kin, rows, m, s_, target_[m], r + 3 * m, J ? J + size_t(3 * m) * nf : nullptr);
}

void Stage2Pull::add_normal(const double* r, JointMoments* jm) const {
  if (!on_) return;
  for (int m = 0; m < model::kNumBodyJoints; ++m)
    for (int a = 0; a < 3; ++a) jm->q[m][a] += s_ * s_, jm->b[m][a] += s_ * r[3 * m + a];
}

// ---- Smoothness of unseen joints ----

void UnseenSmoothness::init(const TrackOptions& opt) {
  w_ = opt.w_dxy_unseen;
  s_ = w_ > 0 ? std::sqrt(2.0 * w_) * kCmPerM : 0;
  min_evidence_ = opt.min_joint_evidence;
  n_ = 0;
}

void UnseenSmoothness::set_previous(const double (*joints)[3]) {
  std::memcpy(&prev_[0][0], &joints[0][0], sizeof(prev_));
}

void UnseenSmoothness::choose(const Kinematics& kin, const int* ids, int n) {
  int evidence[model::kNumJoints] = {};
  for (int i = 0; i < n; ++i) ++evidence[kin.main_joint(ids[i])];
  for (int j = model::kNumJoints - 1; j > 0; --j) evidence[model::kJointParents[j]] += evidence[j];
  n_ = 0;
  if (w_ > 0)
    for (int m = 1; m < model::kNumBodyJoints; ++m)
      if (evidence[model::kJointParents[m]] < min_evidence_) joints_[n_++] = m;
}

void UnseenSmoothness::residuals(const Kinematics& kin, PointRows& rows, double* r, double* J) const {
  const int nf = kin.num_params();
  for (int q = 0; q < n_; ++q)
    joint_rows(kin, rows, joints_[q], s_, prev_[joints_[q]], r + 3 * q, J ? J + size_t(3 * q) * nf : nullptr);
}

void UnseenSmoothness::add_normal(const double* r, JointMoments* jm) const {
  for (int q = 0; q < n_; ++q)
    for (int a = 0; a < 3; ++a) jm->q[joints_[q]][a] += s_ * s_, jm->b[joints_[q]][a] += s_ * r[3 * q + a];
}

// ---- θ prior ----

void ThetaPrior::init(const TrackOptions& opt) {
  on_ = opt.w_theta_prior > 0;
  s_ = on_ ? std::sqrt(2.0 * opt.w_theta_prior) : 0;
  n_ = 0;
}

void ThetaPrior::set_target(const double (*theta)[3], int num_free) {
  std::memcpy(&target_[0][0], &theta[0][0], sizeof(target_));
  n_ = on_ ? num_free : 0;
}

void ThetaPrior::residuals(const Kinematics& kin, const model::Params& cur, double* r, double* J) const {
  const int nf = kin.num_params();
  int row = 0;
  for (int sl = 0; sl < n_; ++sl) {
    const int j = kin.free_joint(sl);
    for (int a = 0; a < 3; ++a, ++row) {
      r[row] = s_ * (cur.theta[j][a] - target_[j][a]);
      if (!J) continue;
      double* Jr = J + size_t(row) * nf;
      std::memset(Jr, 0, sizeof(double) * size_t(nf));
      Jr[3 * sl + a] = s_;
    }
  }
}

// J = s I on the free joints' θ columns: s² on A's diagonal, s r in g.
void ThetaPrior::add_normal(const double* r, MomentSink& S) const {
  for (int q = 0; q < n_; ++q)
    for (int a = 0; a < 3; ++a) {
      const int c = 3 * q + a;
      S.A[size_t(c) * S.nf + c] += s_ * s_;
      S.g[c] += s_ * r[3 * q + a];
    }
}

}  // namespace track
}  // namespace mtc
