// track/term_face.cpp — F^F (Eq. 3.9 in 3.16) and the body 2D anchor: keypoints, rows, normal equations.
#include "track/term_face.h"

#include <cmath>

namespace mtc {
namespace track {

void FaceTerm::init(Kind kind, const TrackOptions& opt, const PinholeCamera& cam) {
  kind_ = kind;
  weight_ = kind == Kind::kFace ? opt.w_face : opt.w_2d_body;
  min_conf_ = opt.min_confidence;
  near_z_ = opt.raster.near_z;
  cam_ = cam;
  n_ = 0;
}

void FaceTerm::collect(const fit::Layout& L, const fit::FitFrame& obs, Keypoints* kp) {
  const double w = weight_;
  if (!(w > 0)) return;
  const bool want_face = kind_ == Kind::kFace;
  for (int k = 0; k < L.num_keypoints; ++k) {
    const double c = obs.kp_conf[k];
    const fit::Group g = L.kp_group[k];
    const bool face = g == fit::Group::kFace;
    const bool body = g == fit::Group::kTorso || g == fit::Group::kLimb || g == fit::Group::kFoot;
    if ((want_face ? !face : !body) || !(c >= min_conf_) || !kp->mapped(k)) continue;
    if (!want_face && obs.upper_body && L.meas_kind[k] == 0 && L.meas_row[k] >= model::kLeftKnee &&
        L.meas_row[k] < model::kNumBodyKp)
      continue;  // legs are not measured in upper-body footage (Section 4.5)
    if (!std::isfinite(obs.kp[k][0]) || !std::isfinite(obs.kp[k][1])) continue;
    slot_[n_] = kp->slot_of(k);
    px_[n_][0] = obs.kp[k][0];
    px_[n_][1] = obs.kp[k][1];
    w_[n_] = std::sqrt(2.0 * w * c);
    ++n_;
  }
}

bool FaceTerm::residuals(const Kinematics& kin, const Keypoints& kp, PointRows& rows, double* r, double* J) const {
  const bool want = J != nullptr;
  const int nf = kin.num_params();
  uint8_t* um = rows.marks.data();
  int* cand = rows.cand.data();
  for (int f = 0; f < n_; ++f) {
    const int s = slot_[f];
    const double* X = kp.position(s);
    if (!(X[2] > near_z_)) return false;
    double uv[2];
    cam_.project(X, uv);
    const double w = w_[f];
    r[2 * f] = w * (uv[0] - px_[f][0]);
    r[2 * f + 1] = w * (uv[1] - px_[f][1]);
    if (!want) continue;
    double P[6];
    cam_.project_jacobian(X, P);
    const double* D = kp.jacobian(s, nf);
    const uint8_t* ms = kp.marks(s);
    for (int j = 0; j < kin.num_free(); ++j) um[j] = ms[j];
    const int kc = kin.take_columns(um, cand);
    for (int e = 0; e < kc; ++e) {
      const int c = cand[e];
      rows.vals[size_t(e)] = w * (P[0] * D[c] + P[1] * D[nf + c] + P[2] * D[2 * nf + c]);
      rows.vals[size_t(kMaxFree) + e] = w * (P[3] * D[c] + P[4] * D[nf + c] + P[5] * D[2 * nf + c]);
    }
    rows.emit_rows(J, nf, 2 * f, 2, kc);
  }
  return true;
}

// Q = w² dΠᵀdΠ, b = w dΠᵀ r.
void FaceTerm::add_normal(const Kinematics& kin, Keypoints& kp, const double* r, MomentSink& S) const {
  for (int f = 0; f < n_; ++f) {
    const int s = slot_[f];
    double P[6];
    cam_.project_jacobian(kp.position(s), P);
    const double w = w_[f];
    const double r0 = r[2 * f], r1 = r[2 * f + 1];
    double Q[9], b[3];
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < 3; ++k) Q[3 * i + k] = w * w * (P[i] * P[k] + P[3 + i] * P[3 + k]);
      b[i] = w * (P[i] * r0 + P[3 + i] * r1);
    }
    const PointTerm* pt = nullptr;
    const int n = kp.own_terms(kin, s, &pt);
    add_point(kin, pt, n, nullptr, 0, Q, b, S);
  }
}

}  // namespace track
}  // namespace mtc
