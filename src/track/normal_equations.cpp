// track/normal_equations.cpp — moment buckets and tree sums; see normal_equations.h.
#include "track/normal_equations.h"

namespace mtc {
namespace track {

double* MomentSink::bucket(int c) {
  double* M = mom + kMomentsPerJoint * size_t(c);
  if (!btouched[c]) {
    btouched[c] = true;
    std::memset(M, 0, sizeof(double) * kMomentsPerJoint);
  }
  return M;
}

double* MomentSink::partial(int k, int c) {
  const size_t slot_kc = size_t(k) * model::kNumJoints + c;
  double* UV = pacc + kPartialPerPair * slot_kc;
  if (!ptouched[slot_kc]) {
    ptouched[slot_kc] = 1;
    std::memset(UV, 0, sizeof(double) * kPartialPerPair);
  }
  return UV;
}

void NormalEquations::init() {
  const size_t pairs = size_t(model::kNumJoints) * model::kNumJoints;
  // resize of fresh zero pages writes nothing (ZeroPageAllocator's construct)
  part_ = decltype(part_)();
  partial_ = decltype(partial_)();
  part_.resize(size_t(kBlocks) * (size_t(kMaxFree) * kMaxFree + kMaxFree));
  moments_.assign(size_t(kBlocks) * kMomentsPerJoint * model::kNumJoints, 0.0);
  partial_.resize(size_t(kBlocks) * kPartialPerPair * pairs);
  touched_.assign(size_t(kBlocks) * pairs, 0);
}

MomentSink NormalEquations::block(int k, int nf, int tc) {
  const size_t nn = size_t(nf) * nf, pairs = size_t(model::kNumJoints) * model::kNumJoints;
  MomentSink S;
  S.A = &part_[size_t(k) * (nn + nf)];
  S.g = S.A + nn;
  for (int a = 0; a < nf; ++a) std::memset(S.A + size_t(a) * nf, 0, sizeof(double) * size_t(a + 1));
  std::memset(S.g, 0, sizeof(double) * size_t(nf));
  S.mom = &moments_[size_t(k) * kMomentsPerJoint * model::kNumJoints];
  S.pacc = &partial_[size_t(k) * kPartialPerPair * pairs];
  S.ptouched = &touched_[size_t(k) * pairs];
  std::memset(S.ptouched, 0, pairs);
  for (bool& b : S.btouched) b = false;
  S.nf = nf;
  S.tc = tc;
  return S;
}

void NormalEquations::sum(int nf, double* A, double* g) const {
  static_assert(kBlocks == 2, "the sum below is for 2 blocks");
  const size_t nn = size_t(nf) * nf;
  // A = P0 + P1 cell by cell, in one pass over the rows, two cells at a time (GCC vector extension:
  // the same additions per cell).
  typedef double V2 __attribute__((vector_size(16)));
  const auto ld = [](const double* p) {
    V2 v;
    std::memcpy(&v, p, sizeof(v));
    return v;
  };
  for (int a = 0; a < nf; ++a) {
    const size_t off = size_t(a) * nf, stride = nn + nf;
    double* o = A + off;
    const double* p0 = &part_[off];
    const double* p1 = p0 + stride;
    int b = 0;
    for (; b + 2 <= a + 1; b += 2) {
      const V2 v = ld(p0 + b) + ld(p1 + b);
      std::memcpy(o + b, &v, sizeof(v));
    }
    for (; b <= a; ++b) o[b] = p0[b] + p1[b];
  }
  for (int a = 0; a < nf; ++a) g[a] = part_[nn + a] + part_[(nn + nf) + nn + a];
}

void add_point(const Kinematics& kin, const PointTerm* pa, int na, const PointTerm* pb, int nb, const double Q[9],
               const double b[3], MomentSink& S) {
  const int nf = S.nf, tc = S.tc;
  double* A = S.A;
  double* g = S.g;
  double Y[3] = {0, 0, 0}, W = 0;  // P − W T_0 (about the pelvis), W
  int lca = -2;
  for (int side = 0; side < 2; ++side) {
    const PointTerm* p = side ? pb : pa;
    const int n = side ? nb : na;
    const double sg = side ? -1.0 : 1.0;
    for (int e = 0; e < n; ++e) {
      const double w = sg * p[e].w;
      W += w;
      for (int a = 0; a < 3; ++a) Y[a] += w * (p[e].y[a] - kin.tj[0][a]);
      lca = lca == -2 ? p[e].j : common_ancestor(lca, p[e].j);
    }
  }
  if (lca == -2) return;
  JointSums acc;
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];  // D[t][a][i] = dP_i/dθ_{slot t, a} of the partial joints
  for (int side = 0; side < 2; ++side) {
    const PointTerm* p = side ? pb : pa;
    const int n = side ? nb : na;
    const double sg = side ? -1.0 : 1.0;
    for (int e = 0; e < n; ++e)
      for (int k = p[e].j; k != lca; k = model::kJointParents[k]) {
        const int s = kin.slot(k);
        if (s >= 0) acc.add(s, k, sg * p[e].w, p[e].y, slots);
      }
  }
  acc.blocks(kin, D);
  const int ns = acc.ns;
  double WQ[9], Wb[3];
  for (int e = 0; e < 9; ++e) WQ[e] = W * Q[e];
  for (int a = 0; a < 3; ++a) Wb[a] = W * b[a];
  if (lca >= 0) {  // the common joints' moments
    double* M = S.bucket(lca);
    double QY[9], YQY[9], yb[3];
    mul_skew_right(Q, Y, QY);     // Q [P]×
    mul_skew_left_t(Y, QY, YQY);  // [P]×ᵀ Q [P]×
    cross(Y, b, yb);
    for (int e = 0; e < 9; ++e) M[kS0 + e] += W * WQ[e], M[kS1 + e] += W * QY[e], M[kS2 + e] += YQY[e];
    for (int a = 0; a < 3; ++a) M[kB0 + a] += Wb[a], M[kB1 + a] += yb[a];
  } else {  // no common joint: (t, t), g_t here (else from the root's bucket)
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c <= a; ++c) A[size_t(tc + a) * nf + tc + c] += W * WQ[3 * a + c];
      g[tc + a] += Wb[a];
    }
  }
  for (int t = 0; t < ns; ++t) {
    const int st = slots[t];
    const int kj = kin.free_joint(st);
    double QD[9];  // Q D_k
    mul33_nt(Q, D[t], QD);
    const int ct = 3 * st;
    {
      double B[9];
      mul33_tn_lower(D[t], QD, B);
      add_diagonal_block(A, nf, ct, B);
    }
    for (int u = 0; u < ns; ++u) {
      if (slots[u] <= st) continue;
      double B[9];
      mul33_tn(D[u], QD, B);
      add_block(A, nf, 3 * slots[u], ct, B);
    }
    if (lca >= 0) {
      double YQD[9];
      mul_skew_left(Y, QD, YQD);  // [P]× Q D_k
      double* UV = S.partial(kj, lca);
      for (int e = 0; e < 9; ++e) UV[e] += YQD[e], UV[9 + e] += W * QD[e];
    }
    double* At = A + size_t(tc) * nf + ct;
    for (int a = 0; a < 3; ++a, At += nf) {  // (t, k) = W Q D_k; g_k = D_kᵀ b
      At[0] += W * QD[3 * a], At[1] += W * QD[3 * a + 1], At[2] += W * QD[3 * a + 2];
      g[ct + a] += D[t][a][0] * b[0] + D[t][a][1] * b[1] + D[t][a][2] * b[2];
    }
  }
}

void JointMoments::flush(const Kinematics& kin, MomentSink& S) const {
  const int nf = S.nf, tc = S.tc;
  double* A = S.A;
  double* g = S.g;
  // T_0 = t: (t, t) and g_t only.
  for (int a = 0; a < 3; ++a) {
    A[size_t(tc + a) * nf + tc + a] += q[0][a];
    g[tc + a] += b[0][a];
  }
  for (int m = 1; m < model::kNumBodyJoints; ++m) {
    double* M = S.bucket(model::kJointParents[m]);
    const double qm[3] = {q[m][0], q[m][1], q[m][2] + qrel[m]};
    const double bm[3] = {b[m][0], b[m][1], b[m][2] + brel[m]};
    const double Y[3] = {kin.tj[m][0] - kin.tj[0][0], kin.tj[m][1] - kin.tj[0][1], kin.tj[m][2] - kin.tj[0][2]};
    const double Q[9] = {qm[0], 0, 0, 0, qm[1], 0, 0, 0, qm[2]};
    double QY[9], YQY[9], yb[3];
    mul_skew_right(Q, Y, QY);
    mul_skew_left_t(Y, QY, YQY);
    cross(Y, bm, yb);
    for (int e = 0; e < 9; ++e) M[kS0 + e] += Q[e], M[kS1 + e] += QY[e], M[kS2 + e] += YQY[e];
    for (int a = 0; a < 3; ++a) M[kB0 + a] += bm[a], M[kB1 + a] += yb[a];
    if (qrel[m] == 0) continue;
    // The relative row has no t dependence: take its (t, t), g_t and (t_z, k) = q (dT_m/dθ_k)_z out again.
    A[size_t(tc + 2) * nf + tc + 2] -= qrel[m];
    g[tc + 2] -= brel[m];
    double* At = A + size_t(tc + 2) * nf;
    for (int n = 1; n < kin.nanc[m]; ++n) {
      const int k = kin.anc[m][n];
      const int s = kin.slot(k);
      if (s < 0) continue;
      const double e0 = kin.tj[m][0] - kin.tj[k][0], e1 = kin.tj[m][1] - kin.tj[k][1];
      for (int a = 0; a < 3; ++a) {
        const double* w = kin.omega[k][a];
        At[3 * s + a] -= qrel[m] * (w[0] * e1 - w[1] * e0);  // (ω × (T_m − T_k))_z
      }
    }
  }
}

void finish(const Kinematics& kin, MomentSink& S) {
  const int nf = S.nf, tc = S.tc;
  double* A = S.A;
  double* g = S.g;
  const double(*tj)[3] = kin.tj;
  // (common l, partial k) blocks: walking up k's chain, U, V summed over the slots (k, c) with c
  // at or below l, then Ω_lᵀ (U − [T_l]× V) at every free l.
  for (int sk = 0; sk < kin.num_free(); ++sk) {
    const int k = kin.free_joint(sk);
    double U[9] = {}, V[9] = {};
    bool any = false;
    for (int n = 1; n < kin.nanc[k]; ++n) {
      const int l = kin.anc[k][n];
      const size_t slot_kc = size_t(k) * model::kNumJoints + l;
      if (S.ptouched[slot_kc]) {
        const double* UV = S.pacc + kPartialPerPair * slot_kc;
        for (int e = 0; e < 9; ++e) U[e] += UV[e], V[e] += UV[9 + e];
        any = true;
      }
      const int sl = kin.slot(l);
      if (!any || sl < 0) continue;
      double TV[9], W[9], B[9];
      const double tl[3] = {tj[l][0] - tj[0][0], tj[l][1] - tj[0][1], tj[l][2] - tj[0][2]};
      mul_skew_left(tl, V, TV);  // [T_l]× V
      for (int e = 0; e < 9; ++e) W[e] = U[e] - TV[e];
      mul33_tn(kin.omega[l], W, B);  // Ω_lᵀ W: rows l (after k in post-order), cols k
      add_block(A, nf, 3 * sl, 3 * sk, B);
    }
  }
  // Buckets summed up the tree (parent < child), then the common blocks.
  for (int j = model::kNumJoints - 1; j > 0; --j) {
    if (!S.btouched[j]) continue;
    const double* Mj = S.mom + kMomentsPerJoint * size_t(j);
    const int p = model::kJointParents[j];
    double* Mp = S.mom + kMomentsPerJoint * size_t(p);
    if (S.btouched[p]) {
      add_to(Mp, Mj, kMomentsPerJoint);
    } else {  // 0 + Mj: what the sum into a cleared bucket gives
      S.btouched[p] = true;
      for (int e = 0; e < kMomentsPerJoint; ++e) Mp[e] = 0.0 + Mj[e];
    }
  }
  if (!S.btouched[0]) return;  // no point
  for (int sk = 0; sk < kin.num_free(); ++sk) {
    const int k = kin.free_joint(sk);
    if (!S.btouched[k]) continue;  // no point with its c in k's subtree: zero blocks
    const double* M = S.mom + kMomentsPerJoint * size_t(k);
    const double(*Ok)[3] = kin.omega[k];  // Ω_k by columns: Ok[a] = ω_{k,a}
    const double tk[3] = {tj[k][0] - tj[0][0], tj[k][1] - tj[0][1], tj[k][2] - tj[0][2]};
    // H = S1 − S0 [T_k]× (the (t, k) block is −H Ω_k)
    double S0T[9], H[9];
    mul_skew_right(M + kS0, tk, S0T);
    for (int e = 0; e < 9; ++e) H[e] = M[kS1 + e] - S0T[e];
    // K = S2 − S1ᵀ [T_k]×: M_lk = K − [T_l]×ᵀ H
    double S1tT[9], K[9];
    mul_t_skew_right(M + kS1, tk, S1tT);
    for (int e = 0; e < 9; ++e) K[e] = M[kS2 + e] - S1tT[e];
    for (int n = 0; n < kin.nanc[k]; ++n) {
      const int l = kin.anc[k][n];
      const int sl = kin.slot(l);
      if (sl < 0) continue;
      double TlH[9], Mlk[9], MO[9], B[9];
      const double tl[3] = {tj[l][0] - tj[0][0], tj[l][1] - tj[0][1], tj[l][2] - tj[0][2]};
      mul_skew_left_t(tl, H, TlH);  // [T_l]×ᵀ H
      for (int e = 0; e < 9; ++e) Mlk[e] = K[e] - TlH[e];
      mul33_nt(Mlk, Ok, MO);  // M_lk Ω_k
      if (n == 0) {  // l = k: the diagonal block, lower triangle
        mul33_tn_lower(kin.omega[l], MO, B);
        add_diagonal_block(A, nf, 3 * sl, B);
      } else {
        mul33_tn(kin.omega[l], MO, B);  // Ω_lᵀ M_lk Ω_k: rows l (slot > sk in post-order), cols k
        add_block(A, nf, 3 * sl, 3 * sk, B);
      }
    }
    double HO[9];
    mul33_nt(H, Ok, HO);
    double tb[3], gb[3];
    cross(tk, M + kB0, tb);
    for (int a = 0; a < 3; ++a) gb[a] = M[kB1 + a] - tb[a];
    double* At = A + size_t(tc) * nf + 3 * sk;
    for (int a = 0; a < 3; ++a, At += nf) {
      At[0] -= HO[3 * a], At[1] -= HO[3 * a + 1], At[2] -= HO[3 * a + 2];
      g[3 * sk + a] += Ok[a][0] * gb[0] + Ok[a][1] * gb[1] + Ok[a][2] * gb[2];
    }
  }
  const double* M0 = S.mom;  // the root's bucket: every point
  for (int a = 0; a < 3; ++a) {
    for (int c = 0; c <= a; ++c) A[size_t(tc + a) * nf + tc + c] += M0[kS0 + 3 * a + c];
    g[tc + a] += M0[kB0 + a];
  }
}

}  // namespace track
}  // namespace mtc
