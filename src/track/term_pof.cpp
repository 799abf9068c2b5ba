// track/term_pof.cpp — F_POF (Eq. 3.5 in 3.16): the frame's parts, rows and normal equations.
#include "track/term_pof.h"

#include <cmath>

namespace mtc {
namespace track {

void PofTerm::collect(const fit::Layout& L, const fit::FitFrame& obs, const TrackOptions& opt, Keypoints* kp,
                      bool hand_seen[2]) {
  for (int p = 0; p < L.num_parts; ++p) {
    const fit::PartDef& pd = L.parts[p];
    double c = obs.dir_conf[p];
    double d[3] = {obs.dir[p][0], obs.dir[p][1], obs.dir[p][2]};
    if (obs.upper_body) {
      bool down = false;
      for (int i = 0; i < L.num_down_parts; ++i) down |= L.down_parts[i] == p;
      if (down) c = 1, d[0] = 0, d[1] = 1, d[2] = 0;  // Section 4.5
    }
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(c >= opt.min_confidence) || !(len > 1e-6) || !kp->mapped(pd.parent_kp) || !kp->mapped(pd.child_kp)) continue;
    const bool hand = pd.group == fit::Group::kHandL || pd.group == fit::Group::kHandR;
    if (!opt.free_hands && hand) continue;
    a_[n_] = kp->slot_of(pd.parent_kp);
    b_[n_] = kp->slot_of(pd.child_kp);
    for (int k = 0; k < 3; ++k) dir_[n_][k] = d[k] / len;
    w_[n_] = std::sqrt((hand ? opt.w_pof_hand : opt.w_pof_body) * c);  // App. D: body 25, each hand 1
    if (pd.group == fit::Group::kHandL) hand_seen[0] = true;
    if (pd.group == fit::Group::kHandR) hand_seen[1] = true;
    ++n_;
  }
}

bool PofTerm::residuals(const Kinematics& kin, const Keypoints& kp, PointRows& rows, double* r, double* J) const {
  const bool want = J != nullptr;
  const int nf = kin.num_params();
  uint8_t* um = rows.marks.data();  // a row's union of keypoint marks
  int* cand = rows.cand.data();
  for (int q = 0; q < n_; ++q) {
    const int a = a_[q], b = b_[q];
    const double* XA = kp.position(a);
    const double* XB = kp.position(b);
    double d[3], u[3];
    for (int k = 0; k < 3; ++k) d[k] = XB[k] - XA[k];
    const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(L > 1e-9)) return false;
    for (int k = 0; k < 3; ++k) u[k] = d[k] / L;
    const double w = w_[q];
    for (int k = 0; k < 3; ++k) r[3 * q + k] = w * (u[k] - dir_[q][k]);
    if (!want) continue;
    double G[9];  // w dP̃/dd = w (I − u uᵀ) / |d|
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
    const double* KA = kp.jacobian(a, nf);
    const double* KB = kp.jacobian(b, nf);
    const uint8_t* ma = kp.marks(a);
    const uint8_t* mb = kp.marks(b);
    for (int j = 0; j < kin.num_free(); ++j) um[j] = ma[j] | mb[j];
    const int kc = kin.take_columns(um, cand);
    for (int e = 0; e < kc; ++e) {  // column c of G (K_n − K_m)'s Jacobian; the difference once per c
      const int c = cand[e];
      const double dd[3] = {KB[c] - KA[c], KB[nf + c] - KA[nf + c], KB[2 * nf + c] - KA[2 * nf + c]};
      for (int i = 0; i < 3; ++i) {
        double sum = 0;
        for (int k = 0; k < 3; ++k) sum += G[3 * i + k] * dd[k];
        rows.vals[size_t(i) * kMaxFree + e] = sum;
      }
    }
    rows.emit_rows(J, nf, 3 * q, 3, kc);
  }
  return true;
}

// G symmetric: Q = G², b = G r.
void PofTerm::add_normal(const Kinematics& kin, const Keypoints& kp, const double* r, MomentSink& S) const {
  for (int q = 0; q < n_; ++q) {
    const int a = a_[q], bb = b_[q];
    const double* XA = kp.position(a);
    const double* XB = kp.position(bb);
    double d[3];
    for (int k = 0; k < 3; ++k) d[k] = XB[k] - XA[k];
    const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double u[3] = {d[0] / L, d[1] / L, d[2] / L};
    const double w = w_[q];
    double G[9], Q[9], b[3];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
    mul33(G, G, Q);
    const double* rr = r + 3 * q;
    for (int i = 0; i < 3; ++i) b[i] = G[3 * i] * rr[0] + G[3 * i + 1] * rr[1] + G[3 * i + 2] * rr[2];
    add_point(kin, kp.terms(bb), kp.num_terms(bb), kp.terms(a), kp.num_terms(a), Q, b, S);
  }
}

}  // namespace track
}  // namespace mtc
