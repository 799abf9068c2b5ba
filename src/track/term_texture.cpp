// track/term_texture.cpp — F_tex (Eq. 3.14): row count, rows and normal-equation contribution.
#include "track/term_texture.h"

#include <cmath>
#include <cstring>

namespace mtc {
namespace track {

void TextureTerm::init(const TrackOptions& opt, const PinholeCamera& cam, int max_vertices) {
  cam_ = cam;
  s_tex_ = std::sqrt(2.0 * opt.w_tex * opt.vertex_stride);
  robust_px_ = opt.tex_robust_px;
  irls_ = opt.tex_irls;
  near_z_ = opt.raster.near_z;
  n_ = 0;
  ids_.assign(size_t(max_vertices), 0);
  dest_.assign(2 * size_t(max_vertices), 0.0);
  infl_.assign(size_t(max_vertices), Influences());
  cache_.assign(size_t(max_vertices), Cached());
  cache_ok_ = cache_hit_ = false;
}

void TextureTerm::select(const uint8_t* ok, const double* dest, int num_vertices, int stride) {
  n_ = 0;
  for (int n = 0; n < num_vertices; n += stride) {
    if (!ok[n]) continue;
    ids_[size_t(n_)] = n;
    dest_[2 * size_t(n_)] = dest[2 * size_t(n)];
    dest_[2 * size_t(n_) + 1] = dest[2 * size_t(n) + 1];
    ++n_;
  }
}

void TextureTerm::prepare(const Kinematics& kin) {
  for (int i = 0; i < n_; ++i) {
    Influences& t = infl_[size_t(i)];
    int lca = -1;
    t.n = 0;
    kin.for_each_influence(ids_[size_t(i)], [&](int j, double wq, double wsum, const double d[3]) {
      t.j[t.n] = j;
      t.w[t.n] = wq / wsum;
      for (int a = 0; a < 3; ++a) t.d[t.n][a] = d[a];
      ++t.n;
      if (lca < 0) {
        lca = j;
        return;
      }
      while (j != lca) {  // parent < child: walk the larger index up
        if (j > lca) j = model::kJointParents[j];
        else lca = model::kJointParents[lca];
      }
    });
    t.lca = lca < 0 ? 0 : lca;
  }
  cache_ok_ = false;  // new vertices, destinations or fixed parameters
}

void TextureTerm::keep(const double* x, int nf) {
  std::memcpy(cache_x_, x, sizeof(double) * size_t(nf));
  cache_ok_ = true;
}

void TextureTerm::use(const double* x, int nf, bool full) {
  cache_hit_ = full && cache_ok_ && std::memcmp(x, cache_x_, sizeof(double) * size_t(nf)) == 0;
}

// Posed vertex I into X and its Jacobian in sparse form: for the NS touched free joints SLOTS[k],
// D[k][a][i] = dX_i / dθ_{slot,a}; dX/dt = I (skinning weights sum to 1). The maths of
// Kinematics::add_vertex, regrouped: Σ_q w_q ω_{k,a} × (y_q − T_k) = ω_{k,a} × (Y_k − W_k T_k).
int TextureTerm::sparse_(const Kinematics& kin, int i, double* X, int* slots, double (*D)[3][3], bool jac) const {
  const Influences& t = infl_[size_t(i)];
  JointSums acc;
  X[0] = X[1] = X[2] = 0;
  for (int q = 0; q < t.n; ++q) {
    const int j = t.j[q];
    const double w = t.w[q];
    double y[3];
    mat_vec(kin.rg[j], t.d[q], y);
    for (int a = 0; a < 3; ++a) y[a] += kin.tj[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!jac) continue;
    for (int n = 0; n < kin.nanc[j]; ++n) {
      const int k = kin.anc[j][n];
      const int s = kin.slot(k);
      if (s < 0) continue;
      acc.add(s, k, w, y, slots);
    }
  }
  acc.blocks(kin, D);
  return acc.ns;
}

// Posed vertex I into X (HAVE_X: X is given, the cached one), the lowest common ancestor LCA of its
// skinning joints, and the Jacobian blocks of its partial free joints only (below the LCA), as in
// sparse_. The common joints need no per-vertex block (their moments); with HAVE_X the influences
// of the LCA itself (no partial joint) are not posed at all.
int TextureTerm::partial_(const Kinematics& kin, int i, double* X, int* lca_out, int* slots, double (*D)[3][3],
                          bool have_x) const {
  const Influences& t = infl_[size_t(i)];
  const int lca = t.lca;
  *lca_out = lca;
  JointSums acc;
  if (!have_x) X[0] = X[1] = X[2] = 0;
  for (int q = 0; q < t.n; ++q) {
    const int j = t.j[q];
    if (have_x && j == lca) continue;
    const double w = t.w[q];
    double y[3];
    mat_vec(kin.rg[j], t.d[q], y);
    for (int a = 0; a < 3; ++a) y[a] += kin.tj[j][a];
    if (!have_x)
      for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    for (int k = j; k != lca; k = model::kJointParents[k]) {
      const int s = kin.slot(k);
      if (s < 0) continue;
      acc.add(s, k, w, y, slots);
    }
  }
  acc.blocks(kin, D);
  return acc.ns;
}

// The residual pair of vertex I at its posed position X (camera frame) into R2; W gets (a00, a01,
// a11), the symmetric 2 x 2 factor with dr = W dΠ; E the error Π(X) − v'. Returns 2 w_tex stride ρ'(s).
double TextureTerm::residual_(int i, const double X[3], double r2[2], double w[3], double e[2]) const {
  const double s_tex = s_tex_;
  double uv[2];
  cam_.project(X, uv);
  const double e0 = uv[0] - dest_[2 * size_t(i)], e1 = uv[1] - dest_[2 * size_t(i) + 1];
  double g = 1, dg = 0, drho = 1;
  if (robust_px_ > 0) {
    const double c2 = robust_px_ * robust_px_, sq = e0 * e0 + e1 * e1;
    if (sq > 1e-12) {
      const double rho = c2 * std::log1p(sq / c2);
      drho = 1 / (1 + sq / c2);
      g = std::sqrt(rho / sq);
      dg = (drho / sq - rho / (sq * sq)) / (2 * g);  // d/ds sqrt(ρ/s)
    } else {
      g = 1, dg = -1 / (4 * c2);  // series: ρ/s ≈ 1 − s/(2c²)
      drho = 1 / (1 + sq / c2);
    }
  }
  if (e) e[0] = e0, e[1] = e1;
  r2[0] = s_tex * g * e0;
  r2[1] = s_tex * g * e1;
  w[0] = s_tex * (g + 2 * dg * e0 * e0);
  w[1] = s_tex * 2 * dg * e0 * e1;
  w[2] = s_tex * (g + 2 * dg * e1 * e1);
  return s_tex * s_tex * drho;
}

// The rows of vertex I into R2[0..1]; with COLS non-null also its Jacobian in compact form: the
// NC = return value columns COLS (ascending: the touched free joints' θ, then t) and rows
// J2[0..nc), J2[nc..2nc). Returns -1 when the vertex is behind the camera.
int TextureTerm::vertex_(const Kinematics& kin, int i, double* r2, int* cols, double* J2) const {
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];
  double X[3];
  const int ns = sparse_(kin, i, X, slots, D, cols != nullptr);
  if (!(X[2] > near_z_)) return -1;
  double wr[3];
  if (!cols) {  // residual only: kept for a full evaluation at the same x
    Cached& p = cache_[size_t(i)];
    p.k = residual_(i, X, r2, p.w, p.e);
    for (int a = 0; a < 3; ++a) p.X[a] = X[a];
    p.r2[0] = r2[0], p.r2[1] = r2[1];
    return 0;
  }
  residual_(i, X, r2, wr, nullptr);
  const double a00 = wr[0], a01 = wr[1], a11 = wr[2];
  // Slots ascending (insertion sort of the few touched joints, D along), so COLS ascend.
  int order[model::kNumJoints];
  for (int k = 0; k < ns; ++k) {
    int q = k;
    while (q > 0 && slots[order[q - 1]] > slots[k]) {
      order[q] = order[q - 1];
      --q;
    }
    order[q] = k;
  }
  double P[6];
  cam_.project_jacobian(X, P);  // [du/dX du/dY du/dZ; dv/dX dv/dY dv/dZ]
  const int nc = 3 * ns + 3;
  double* J0 = J2;
  double* J1 = J2 + nc;
  int c = 0;
  for (int q = 0; q < ns; ++q) {
    const int k = order[q];
    for (int a = 0; a < 3; ++a, ++c) {
      const double* d = D[k][a];
      const double du = P[0] * d[0] + P[1] * d[1] + P[2] * d[2];
      const double dv = P[3] * d[0] + P[4] * d[1] + P[5] * d[2];
      cols[c] = 3 * slots[k] + a;
      J0[c] = a00 * du + a01 * dv;
      J1[c] = a01 * du + a11 * dv;
    }
  }
  const int tc = kin.t_column();
  for (int a = 0; a < 3; ++a, ++c) {  // dX/dt = I
    const double du = P[a], dv = P[3 + a];
    cols[c] = tc + a;
    J0[c] = a00 * du + a01 * dv;
    J1[c] = a01 * du + a11 * dv;
  }
  return nc;
}

bool TextureTerm::residuals(const Kinematics& kin, int i0, int i1, double* r, double* J) const {
  const int nf = kin.num_params();
  int cols[kMaxFree];
  double J2[2 * kMaxFree];
  for (int i = i0; i < i1; ++i) {
    const int nc = vertex_(kin, i, r + 2 * i, J ? cols : nullptr, J2);
    if (nc < 0) return false;
    if (!J) continue;
    double* J0 = J + size_t(2 * i) * nf;
    double* J1 = J0 + nf;
    std::memset(J0, 0, sizeof(double) * 2 * size_t(nf));
    for (int c = 0; c < nc; ++c) J0[cols[c]] = J2[c], J1[cols[c]] = J2[nc + c];
  }
  return true;
}

// Each vertex's rows are J = G dX/dx (G = W dΠ/dX, 2 x 3), one point of normal_equations.h with
// W = 1 at the lowest common ancestor c of its skinning joints. Its partial joints (below c) get
// their blocks here; the common ones come from the buckets (finish()).
bool TextureTerm::add_normal(const Kinematics& kin, int i0, int i1, double* r, MomentSink& S) const {
  const int nf = S.nf, tc = S.tc;
  double* A = S.A;
  double* g = S.g;
  const bool hit = cache_hit_;  // a residual-only evaluation at this x came just before
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];  // D[t][a][i] = dX_i/dθ_{slot t, a}
  for (int i = i0; i < i1; ++i) {
    double X[3];
    int lca;
    double w[3], P[6], e[2], k;
    if (hit) {  // X, r, W, e, ρ' from the residual-only evaluation at this x (the same values)
      const Cached& p = cache_[size_t(i)];
      for (int a = 0; a < 3; ++a) X[a] = p.X[a], w[a] = p.w[a];
      e[0] = p.e[0], e[1] = p.e[1], k = p.k;
      r[2 * i] = p.r2[0], r[2 * i + 1] = p.r2[1];
    }
    const int ns = partial_(kin, i, X, &lca, slots, D, hit);
    if (!hit) {
      if (!(X[2] > near_z_)) return false;
      k = residual_(i, X, r + 2 * i, w, e);
    }
    cam_.project_jacobian(X, P);  // P[1] = P[3] = 0
    // The vertex's moment terms side by side as the bucket holds them (Q, Q [X]×, [X]×ᵀ Q [X]×, b,
    // X × b): one elementwise sum into the bucket (add_to).
    double QQ[kMomentsPerJoint];
    double* Q = QQ + kS0;
    double* bq = QQ + kB0;
    if (irls_) {
      // IRLS curvature of the robust F_tex: Q = K PᵀP, b = K Pᵀ e with K = 2 w_tex stride ρ'(s). b is
      // the exact gradient (the same as Gᵀ r below); Q omits the negative curvature of ρ along e.
      for (int a = 0; a < 3; ++a) {
        for (int c = 0; c < 3; ++c) Q[3 * a + c] = k * (P[a] * P[c] + P[3 + a] * P[3 + c]);
        bq[a] = k * (P[a] * e[0] + P[3 + a] * e[1]);
      }
    } else {
      // G = W P (the products with P's two zeros skipped), Q = GᵀG (symmetric: 6 entries).
      const double G[6] = {w[0] * P[0],
                           w[1] * P[4],
                           w[0] * P[2] + w[1] * P[5],
                           w[1] * P[0],
                           w[2] * P[4],
                           w[1] * P[2] + w[2] * P[5]};
      Q[0] = G[0] * G[0] + G[3] * G[3];
      Q[1] = Q[3] = G[0] * G[1] + G[3] * G[4];
      Q[2] = Q[6] = G[0] * G[2] + G[3] * G[5];
      Q[4] = G[1] * G[1] + G[4] * G[4];
      Q[5] = Q[7] = G[1] * G[2] + G[4] * G[5];
      Q[8] = G[2] * G[2] + G[5] * G[5];
      const double r0 = r[2 * i], r1 = r[2 * i + 1];
      for (int a = 0; a < 3; ++a) bq[a] = G[a] * r0 + G[3 + a] * r1;
    }
    double* M = S.bucket(lca);
    // Moments about the pelvis T_0 (translation-invariant maths, smaller numbers to cancel).
    const double Xc[3] = {X[0] - kin.tj[0][0], X[1] - kin.tj[0][1], X[2] - kin.tj[0][2]};
    mul_skew_right(Q, Xc, QQ + kS1);          // Q [X]×
    mul_skew_left_t(Xc, QQ + kS1, QQ + kS2);  // [X]×ᵀ Q [X]×
    cross(Xc, bq, QQ + kB1);
    add_to(M, QQ, kMomentsPerJoint);
    // Partial joints k: blocks with the other partial ones explicitly; with a common joint l
    // D_lᵀ Q D_k = Ω_lᵀ ([X]× − [T_l]×) Q D_k, accumulated as U = Σ [X]× Q D_k, V = Σ Q D_k in the
    // slot (k, c) and formed in finish(); (t, k) = Q D_k, g_k = D_kᵀ b here.
    for (int t = 0; t < ns; ++t) {
      const int st = slots[t];
      const int kj = kin.free_joint(st);
      double XV[kPartialPerPair];  // [X]× Q D_k, Q D_k: the terms of U, V (one sum into them)
      double* QD = XV + 9;         // Q D_k (D_k[i][a] = dX_i/dθ_{k,a} = D[t][a][i])
      mul33_nt(Q, D[t], QD);
      const int ct = 3 * st;
      {  // D_kᵀ Q D_k: the diagonal block, lower triangle
        double B[9];
        mul33_tn_lower(D[t], QD, B);
        add_diagonal_block(A, nf, ct, B);
      }
      for (int u = 0; u < ns; ++u) {
        if (slots[u] <= st) continue;  // each partial pair once, rows = higher slot
        double B[9];
        mul33_tn(D[u], QD, B);  // D_uᵀ Q D_t: rows u, cols t
        add_block(A, nf, 3 * slots[u], ct, B);
      }
      mul_skew_left(Xc, QD, XV);  // [X]× Q D_k
      add_to(S.partial(kj, lca), XV, kPartialPerPair);
      double* At = A + size_t(tc) * nf + ct;
      for (int a = 0; a < 3; ++a, At += nf) {  // (t, k) = Q D_k; g_k = D_kᵀ b
        At[0] += QD[3 * a], At[1] += QD[3 * a + 1], At[2] += QD[3 * a + 2];
        g[ct + a] += D[t][a][0] * bq[0] + D[t][a][1] * bq[1] + D[t][a][2] * bq[2];
      }
    }
  }
  return true;
}

}  // namespace track
}  // namespace mtc
