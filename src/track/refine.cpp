#include <cstdlib>
#include <cstdio>
// track/refine.cpp — stage 3 refinement (paper Sec. 3.4, Eqs. 3.12–3.16); see refine.h.
#include "track/refine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "core/rotation.h"
#include "core/timing.h"
#include "measure/measurements.h"

namespace mtc {
namespace track {

namespace {
constexpr double kCmPerM = 100.0;  // Eq. 3.15 in centimetres (Adam's unit)
const double kC[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // model -> camera axes (model/body_model.h)
using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Weight of a part's group in F_POF (App. D: body 25, left hand 1, right hand 1).
// Per-vertex sums over its skinning influences q, for each touched free joint k (slot s):
// Y_k = Σ w_q y_q and W_k = Σ w_q over the influences that k moves; blocks() turns them into the
// Jacobian blocks D[t][a] = ω_{k,a} × (Y_k − W_k T_k) (vertex_sparse_, vertex_partial_).
struct JointSums {
  int ns = 0, kj[model::kNumJoints];
  double Y[model::kNumJoints][3], W[model::kNumJoints];
  void add(int s, int k, double w, const double* y, int* slots) {
    int t = 0;
    while (t < ns && slots[t] != s) ++t;
    if (t == ns) {
      slots[ns++] = s;
      kj[t] = k;
      Y[t][0] = Y[t][1] = Y[t][2] = W[t] = 0;
    }
    for (int a = 0; a < 3; ++a) Y[t][a] += w * y[a];
    W[t] += w;
  }
  void blocks(const double (*tj)[3], const double (*omega)[3][3], double (*D)[3][3]) const {
    for (int t = 0; t < ns; ++t) {
      const int k = kj[t];
      const double e[3] = {Y[t][0] - W[t] * tj[k][0], Y[t][1] - W[t] * tj[k][1], Y[t][2] - W[t] * tj[k][2]};
      for (int a = 0; a < 3; ++a) cross(omega[k][a], e, D[t][a]);
    }
  }
};

double group_weight(fit::Group g, const TrackOptions& o) {
  return (g == fit::Group::kHandL || g == fit::Group::kHandR) ? o.w_pof_hand : o.w_pof_body;
}
}  // namespace

TrackOptions::TrackOptions() {
  // 10 (was 15): with w_theta_prior the LM stops before 15 in about half its solves; capped at 10
  // make eval-track-bars still passes every row, on this code and on a rounding-only variant
  // (franck inside the frame −41.2 / −39.9 / −51.1 % instead of −47.5 / −45.5 / −44.0 %; 17.6
  // instead of 20.7 iterations a frame on the synthetic bench; docs/track.md "Session 6, nullspace").
  lm.max_iterations = 10;
  // Flow at full resolution with a 7 px Gaussian window (not OpenCV's 15 px box at half
  // resolution): on the synthetic check (track_eval --mode oracle) the person's flow over a
  // static background is pulled towards zero by the background inside the window — the flow
  // destinations recovered 4.1 -> 3.1 px of stage 2's median vertex error at half resolution,
  // 4.0 -> 1.6 px at full resolution with 2 rounds (docs/track.md).
  flow.downscale = 1;
  flow.params.winsize = 7;
  flow.params.gaussian_window = true;
  // ...except for a large person: a flow ROI of 150000 px or more (e.g. 390x390; franck.mp4 scaled
  // to 640x480, the make bench-capture clip, is 150000+ px in every frame) runs at half resolution,
  // a quarter of the flow. The synthetic checks (~210x410 px) and franck at its 360x288 (<= 103680
  // px, the frame) never reach it, so their output is that of full resolution; franck at 640x480
  // got smoother (inside the frame −32.1 % -> −32.5 %, stage 3 63 -> 37 ms CPU; docs/track.md
  // "Session 5, sweep").
  flow.half_resolution_min_roi_px = 150000;
  // Round 1's flow at half resolution, round 2's at full (docs/track.md "Session 5, sweep").
  round1_half_resolution = true;
  lm.function_tolerance = 1e-6;  // 1e-3: 1.7 fewer iterations, same synthetic accuracy, but franck.mp4 got jerkier
  lm.parameter_tolerance = 1e-8;
  lm.gradient_tolerance = 1e-10;
  lm.envelope_cholesky = true;  // the unknowns are ordered children-first (Tracker::post_order_)
  // The body mesh is closed and wound outwards, so back faces never win the depth test (on the
  // synthetic bench: 3 pixels differed in 60 rasterizations): culling them halves the triangles
  // drawn (render/raster.h).
  raster.cull_back_faces = true;
}

TrackOptions TrackOptions::fast() {
  TrackOptions o;
  o.flow.downscale = 2;
  o.flow.params.winsize = 5;
  o.flow.params.gaussian_window = true;
  o.rounds = 1;
  return o;
}

// The LM problem of Eq. 3.16 over x = (θ of the free joints, t); everything else fixed at base_.
class Tracker::Problem : public fit::LmProblem {
 public:
  explicit Problem(Tracker* t) : t_(t) {}
  int num_residuals() const override { return t_->last_num_residuals(); }
  int num_parameters() const override { return t_->last_num_parameters(); }
  bool evaluate(const double* x, double* r, double* J) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last(x, r, J);
    ms_eval += ms_between(a, Clock::now());
    ++evals;
    return ok;
  }
  // The LM gets JᵀJ and Jᵀr from the compact F_tex Jacobians (no dense m x n J).
  bool has_normal_equations() const override { return true; }
  bool evaluate_normal(const double* x, double* r, double* A, double* g) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last_normal(x, r, A, g);
    ms_eval += ms_between(a, Clock::now());
    ++evals;
    return ok;
  }
  // Trial points: r only (evaluate_last without J: vertex positions, no Jacobian blocks, same
  // values as evaluate_last_normal's r); a rejected step then costs ~1/5 of a full evaluation.
  bool has_residuals() const override { return true; }
  bool evaluate_residuals(const double* x, double* r) override {
    const auto a = Clock::now();
    const bool ok = t_->evaluate_last(x, r, nullptr);
    ms_eval += ms_between(a, Clock::now());
    ++res_evals;
    return ok;
  }
  double ms_eval = 0;
  int evals = 0, res_evals = 0;

 private:
  Tracker* t_;
};

int Tracker::last_num_residuals() const {
  return 2 * n_tex_ + model::kNumBodyJoints + (opt_.w_dz_rel > 0 ? model::kNumBodyJoints - 1 : 0) +
         (opt_.w_stage2 > 0 ? 3 * model::kNumBodyJoints : 0) + 3 * n_unseen_ + 3 * n_parts_ + 2 * n_face_ + 3 * n_prior_;
}

void Tracker::pack(const model::Params& p, double* x) const {
  for (int s = 0; s < n_free_joints_; ++s)
    for (int a = 0; a < 3; ++a) x[3 * s + a] = p.theta[free_joint_[s]][a];
  for (int a = 0; a < 3; ++a) x[3 * n_free_joints_ + a] = p.t[a];
}

// Forward kinematics of cur_ = base_ with x; same recursion as model::Evaluator (Rg_j = Rg_p R(θ_j),
// T_j = T_p + Rg_p (J_j − J_p), root: Rg_0 = C R(θ_0), T_0 = t), plus ω of the free joints.
void Tracker::forward_(const double* x, bool want_jac) {
  tex_cache_hit_ = want_jac && tex_cache_ok_ &&
                   std::memcmp(x, tex_cache_x_, sizeof(double) * size_t(last_num_parameters())) == 0;
  cur_ = base_;
  for (int s = 0; s < n_free_joints_; ++s)
    for (int a = 0; a < 3; ++a) cur_.theta[free_joint_[s]][a] = x[3 * s + a];
  for (int a = 0; a < 3; ++a) cur_.t[a] = x[3 * n_free_joints_ + a];
  for (int j = 0; j < model::kNumJoints; ++j) {
    double R[9], Jl[9];
    const bool jac_j = want_jac && slot_[j] >= 0;
    rodrigues(cur_.theta[j], R, jac_j ? Jl : nullptr);
    const int par = model::kJointParents[j];
    const double* Rp = par < 0 ? kC : rg_[par];
    mat_mul(Rp, R, rg_[j]);
    if (par < 0) {
      for (int a = 0; a < 3; ++a) tj_[0][a] = cur_.t[a];
    } else {
      double off[3], o[3];
      for (int a = 0; a < 3; ++a) off[a] = jrest_[j][a] - jrest_[par][a];
      mat_vec(Rp, off, o);
      for (int a = 0; a < 3; ++a) tj_[j][a] = tj_[par][a] + o[a];
    }
    if (jac_j) {
      double RJ[9];
      mat_mul(Rp, Jl, RJ);
      for (int a = 0; a < 3; ++a)
        for (int i = 0; i < 3; ++i) omega_[j][a][i] = RJ[3 * i + a];
    }
  }
}

template <class F>
void Tracker::for_each_influence_(int v, F&& f) const {
  const int32_t* js = m_->skin_joints() + model::kMaxInfluences * size_t(v);
  const float* ws = m_->skin_weights() + model::kMaxInfluences * size_t(v);
  const double* x = &shaped_[3 * size_t(v)];
  double wsum = 0;
  for (int q = 0; q < model::kMaxInfluences; ++q) wsum += ws[q];
  for (int q = 0; q < model::kMaxInfluences; ++q) {
    if (ws[q] == 0) continue;
    const int j = js[q];
    const double d[3] = {x[0] - jrest_[j][0], x[1] - jrest_[j][1], x[2] - jrest_[j][2]};
    f(j, double(ws[q]), wsum, d);
  }
}

// WEIGHT × posed vertex v (LBS: Σ_q w_q (Rg_j (x − J_j) + T_j)) into X; its free-column
// Jacobian into dX (3 rows of stride nf) when non-null, MARK[s] = 1 for the free joints s written.
void Tracker::add_vertex_(int v, double weight, double* X, double* dX, uint8_t* mark) const {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  for_each_influence_(v, [&](int j, double wq, double wsum, const double d[3]) {
    const double w = weight * wq / wsum;
    double y[3];
    mat_vec(rg_[j], d, y);
    for (int a = 0; a < 3; ++a) y[a] += tj_[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!dX) return;
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j][n];
      const int s = slot_[k];
      if (s < 0) continue;
      if (mark) mark[s] = 1;
      const double e[3] = {y[0] - tj_[k][0], y[1] - tj_[k][1], y[2] - tj_[k][2]};
      for (int a = 0; a < 3; ++a) {
        double c[3];
        cross(omega_[k][a], e, c);
        for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += w * c[i];
      }
    }
    for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += w;
  });
}

// WEIGHT × posed joint m into X, Jacobian into dX (ω_k × (T_m − T_k) for the ancestors k).
void Tracker::add_joint_(int m, double weight, double* X, double* dX, uint8_t* mark) const {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  for (int a = 0; a < 3; ++a) X[a] += weight * tj_[m][a];
  if (!dX) return;
  for (int n = 1; n < nanc_[m]; ++n) {
    const int k = anc_[m][n];
    const int s = slot_[k];
    if (s < 0) continue;
    if (mark) mark[s] = 1;
    const double e[3] = {tj_[m][0] - tj_[k][0], tj_[m][1] - tj_[k][1], tj_[m][2] - tj_[k][2]};
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(omega_[k][a], e, c);
      for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += weight * c[i];
    }
  }
  for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += weight;
}

// The columns a point's Jacobian can touch, ascending: 3 s + a for the free joints s with MARK[s]
// (cleared here), then the translation's 3; into COLS, returns their number.
int Tracker::take_columns_(uint8_t* mark, int* cols) const {
  int k = 0;
  for (int s = 0; s < n_free_joints_; ++s)
    if (mark[s]) {
      mark[s] = 0;
      for (int a = 0; a < 3; ++a) cols[k++] = 3 * s + a;
    }
  for (int a = 0; a < 3; ++a) cols[k++] = 3 * n_free_joints_ + a;
  return k;
}

// Skinning influences of the round's F_tex vertices (tex_infl_; fixed during the LM: φ, σ and the
// vertex set do not change in it): for each vertex its influences with a nonzero weight, in the
// model's order, with w_q / Σ w and the rest offset x − J_j (model frame) as vertex_sparse_ and
// vertex_partial_ formed them per call, and the lowest common ancestor of their joints.
void Tracker::prepare_tex_() {
  for (int i = 0; i < n_tex_; ++i) {
    TexInfluences& t = tex_infl_[size_t(i)];
    int lca = -1;
    t.n = 0;
    for_each_influence_(tex_ids_[i], [&](int j, double wq, double wsum, const double d[3]) {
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
  tex_cache_ok_ = false;  // new vertices, destinations or fixed parameters
}

// Posed F_tex vertex I (tex_infl_) into X and its Jacobian in sparse form: for the NS touched free
// joints SLOTS[k], D[k][a][i] = dX_i / dθ_{slot,a}; dX/dt = I (skinning weights sum to 1). Same maths
// as add_vertex_, regrouped: Σ_q w_q ω_{k,a} × (y_q − T_k) = ω_{k,a} × (Y_k − W_k T_k) with Y_k =
// Σ w_q y_q and W_k = Σ w_q over the influences q that have k as an ancestor (one cross product per
// joint).
int Tracker::vertex_sparse_(int i, double* X, int* slots, double (*D)[3][3], bool jac) const {
  const TexInfluences& t = tex_infl_[size_t(i)];
  JointSums acc;
  X[0] = X[1] = X[2] = 0;
  for (int q = 0; q < t.n; ++q) {
    const int j = t.j[q];
    const double w = t.w[q];
    double y[3];
    mat_vec(rg_[j], t.d[q], y);
    for (int a = 0; a < 3; ++a) y[a] += tj_[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!jac) continue;
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j][n];
      const int s = slot_[k];
      if (s < 0) continue;
      acc.add(s, k, w, y, slots);
    }
  }
  acc.blocks(tj_, omega_, D);
  return acc.ns;
}

// Posed F_tex vertex I into X (HAVE_X: X is given, the residual-only evaluation's at this x), the
// lowest common ancestor LCA of its skinning joints, and the Jacobian blocks of its "partial" free
// joints only (below the LCA, moving some of the skinning joints): D[k][a] = ω_{k,a} × (Y_k − W_k T_k)
// as in vertex_sparse_, for the returned number of them (slots in SLOTS). The common joints (the
// LCA and its ancestors) need no per-vertex block (tex_normal_'s moments); with HAVE_X the
// influences of the LCA itself (no partial joint) are not posed at all.
int Tracker::vertex_partial_(int i, double* X, int* lca_out, int* slots, double (*D)[3][3], bool have_x) const {
  const TexInfluences& t = tex_infl_[size_t(i)];
  const int lca = t.lca;
  *lca_out = lca;
  JointSums acc;
  if (!have_x) X[0] = X[1] = X[2] = 0;
  for (int q = 0; q < t.n; ++q) {
    const int j = t.j[q];
    if (have_x && j == lca) continue;
    const double w = t.w[q];
    double y[3];
    mat_vec(rg_[j], t.d[q], y);
    for (int a = 0; a < 3; ++a) y[a] += tj_[j][a];
    if (!have_x)
      for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    for (int k = j; k != lca; k = model::kJointParents[k]) {
      const int s = slot_[k];
      if (s < 0) continue;
      acc.add(s, k, w, y, slots);
    }
  }
  acc.blocks(tj_, omega_, D);
  return acc.ns;
}

// Eq. 3.14 residual pair of F_tex vertex I at its posed position X (camera frame): r = sqrt(2 w_tex
// stride) g (Π(X) − v'_i) into R2; W gets (a00, a01, a11), the symmetric 2 x 2 factor with
// dr = W dΠ (robust weight and its derivative).
double Tracker::tex_residual_(int i, const double X[3], double r2[2], double w[3], double e[2]) const {
  const double s_tex = s_tex_;  // sqrt(2 w_tex stride), set by init()
  double uv[2];
  cam_.project(X, uv);
  // Robust F_tex: ρ(s) = c² log(1 + s / c²) of s = |Π(v) − v'|² (Cauchy, scale c =
  // tex_robust_px; 0 = the paper's plain squares). Residual pair r̃ = g(s) e with g = sqrt(ρ(s)/s),
  // so |r̃|² = ρ(s); exact Jacobian dr̃ = g de + 2 g'(s) e (eᵀ de).
  const double e0 = uv[0] - tex_dest_[2 * i], e1 = uv[1] - tex_dest_[2 * i + 1];
  double g = 1, dg = 0, drho = 1;
  if (opt_.tex_robust_px > 0) {
    const double c2 = opt_.tex_robust_px * opt_.tex_robust_px, sq = e0 * e0 + e1 * e1;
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

// Eq. 3.14 rows of F_tex vertex I into R2[0..1]; with COLS non-null also its Jacobian in compact
// form: the NC = return value columns COLS (ascending: the touched free joints' θ, then t) and
// rows J2[0..nc), J2[nc..2nc). Returns -1 when the vertex is behind the camera.
int Tracker::tex_vertex_(int i, double* r2, int* cols, double* J2) const {
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];
  double X[3];
  const int ns = vertex_sparse_(i, X, slots, D, cols != nullptr);
  if (!(X[2] > opt_.raster.near_z)) return -1;
  double wr[3];
  if (!cols) {  // residual only: kept for a full evaluation at the same x (tex_normal_)
    TexPoint& p = tex_cache_[size_t(i)];
    p.k = tex_residual_(i, X, r2, p.w, p.e);
    for (int a = 0; a < 3; ++a) p.X[a] = X[a];
    p.r2[0] = r2[0], p.r2[1] = r2[1];
    return 0;
  }
  tex_residual_(i, X, r2, wr, nullptr);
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
  const int tc = 3 * n_free_joints_;
  for (int a = 0; a < 3; ++a, ++c) {  // dX/dt = I
    const double du = P[a], dv = P[3 + a];
    cols[c] = tc + a;
    J0[c] = a00 * du + a01 * dv;
    J1[c] = a01 * du + a11 * dv;
  }
  return nc;
}

// Rows 2i, 2i+1 of R and J (dense, may be null) for the F_tex vertices [i0, i1). False when a
// vertex is behind the camera.
bool Tracker::tex_rows_(int i0, int i1, double* r, double* J) const {
  const int nf = last_num_parameters();
  int cols[kMaxFree];
  double J2[2 * kMaxFree];
  for (int i = i0; i < i1; ++i) {
    const int nc = tex_vertex_(i, r + 2 * i, J ? cols : nullptr, J2);
    if (nc < 0) return false;
    if (!J) continue;
    double* J0 = J + size_t(2 * i) * nf;
    double* J1 = J0 + nf;
    std::memset(J0, 0, sizeof(double) * 2 * size_t(nf));
    for (int c = 0; c < nc; ++c) J0[cols[c]] = J2[c], J1[cols[c]] = J2[nc + c];
  }
  return true;
}

namespace {
// 3 x 3 helpers, row-major, written out. The products with a skew matrix [v]× skip its zeros: each
// entry is the same two products and one subtraction mul33 / mul33_tn of the full [v]× formed
// (x·0 added to a nonzero sum leaves it as it is), so the values are those of the full products.
inline void mul33(const double* A, const double* B, double* C) {  // A B
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    C[3 * i] = a0 * B[0] + a1 * B[3] + a2 * B[6];
    C[3 * i + 1] = a0 * B[1] + a1 * B[4] + a2 * B[7];
    C[3 * i + 2] = a0 * B[2] + a1 * B[5] + a2 * B[8];
  }
}
inline void mul33_nt(const double* A, const double (*B)[3], double* C) {  // A Bᵀ, B given by rows
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    for (int j = 0; j < 3; ++j) C[3 * i + j] = a0 * B[j][0] + a1 * B[j][1] + a2 * B[j][2];
  }
}
inline void mul33_tn(const double (*A)[3], const double* B, double* C) {  // Aᵀ B, Aᵀ given by rows (A[i] = column i)
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i][0], a1 = A[i][1], a2 = A[i][2];
    C[3 * i] = a0 * B[0] + a1 * B[3] + a2 * B[6];
    C[3 * i + 1] = a0 * B[1] + a1 * B[4] + a2 * B[7];
    C[3 * i + 2] = a0 * B[2] + a1 * B[5] + a2 * B[8];
  }
}
inline void mul33_tn_lower(const double (*A)[3], const double* B, double* C) {  // the lower triangle of Aᵀ B
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i][0], a1 = A[i][1], a2 = A[i][2];
    for (int j = 0; j <= i; ++j) C[3 * i + j] = a0 * B[j] + a1 * B[3 + j] + a2 * B[6 + j];
  }
}
inline void mul_skew_right(const double* A, const double v[3], double* C) {  // A [v]×: row i = A_i × v
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    C[3 * i] = a1 * v[2] - a2 * v[1];
    C[3 * i + 1] = a2 * v[0] - a0 * v[2];
    C[3 * i + 2] = a0 * v[1] - a1 * v[0];
  }
}
inline void mul_skew_left(const double v[3], const double* B, double* C) {  // [v]× B: column j = v × B_j
  for (int j = 0; j < 3; ++j) {
    const double b0 = B[j], b1 = B[3 + j], b2 = B[6 + j];
    C[j] = v[1] * b2 - v[2] * b1;
    C[3 + j] = v[2] * b0 - v[0] * b2;
    C[6 + j] = v[0] * b1 - v[1] * b0;
  }
}
inline void mul_skew_left_t(const double v[3], const double* B, double* C) {  // [v]×ᵀ B: column j = B_j × v
  for (int j = 0; j < 3; ++j) {
    const double b0 = B[j], b1 = B[3 + j], b2 = B[6 + j];
    C[j] = v[2] * b1 - v[1] * b2;
    C[3 + j] = v[0] * b2 - v[2] * b0;
    C[6 + j] = v[1] * b0 - v[0] * b1;
  }
}
inline void mul_t_skew_right(const double* A, const double v[3], double* C) {  // Aᵀ [v]×: row i = (column i of A) × v
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i], a1 = A[3 + i], a2 = A[6 + i];
    C[3 * i] = a1 * v[2] - a2 * v[1];
    C[3 * i + 1] = a2 * v[0] - a0 * v[2];
    C[3 * i + 2] = a0 * v[1] - a1 * v[0];
  }
}
// DST[e] += SRC[e], e < N, two at a time (GCC vector extension; the same addition per element).
inline void add_to(double* dst, const double* src, int n) {
  typedef double V2 __attribute__((vector_size(16)));
  int e = 0;
  for (; e + 2 <= n; e += 2) {
    V2 a, b;
    std::memcpy(&a, dst + e, sizeof(a));
    std::memcpy(&b, src + e, sizeof(b));
    a += b;
    std::memcpy(dst + e, &a, sizeof(a));
  }
  for (; e < n; ++e) dst[e] += src[e];
}
// Moments of one joint's bucket (see tex_normal_): S0 = Σ Q, S1 = Σ Q [X]×, S2 = Σ [X]×ᵀ Q [X]×,
// b0 = Σ b, b1 = Σ X × b, with X (and every T_k) taken about the pelvis T_0.
constexpr int kS0 = 0, kS1 = 9, kS2 = 18, kB0 = 27, kB1 = 30;
}  // namespace

// F_tex vertices [i0, i1) into the lower triangle of A and g (not cleared; row stride NF), equal to
// Σ Jᵀ J and Σ Jᵀ r of their rows up to rounding, at a cost linear in the tree depth per vertex.
// A vertex's rows are J = G dX/dx (G = W dΠ/dX, 2 x 3) with Q = GᵀG, b = Gᵀ r. For a joint k that is
// an ancestor of every skinning joint of the vertex ("common": the ancestors of their lowest common
// ancestor c), dX/dθ_k = −[X − T_k]× Ω_k (Ω_k: columns ω_{k,a}), so for two common joints l (an
// ancestor of k) the block Σ_v D_lᵀ Q D_k = Ω_lᵀ (S2 − S1ᵀ[T_k]× − [T_l]×ᵀ S1 + [T_l]×ᵀ S0 [T_k]×) Ω_k
// needs only the moments S0, S1, S2 summed over the vertices whose c lies in k's subtree: each
// vertex adds to the bucket of its c, buckets are summed up the tree, then every (ancestor, joint)
// pair is formed once. Likewise (t, k) = −(S1 − S0 [T_k]×) Ω_k, (t, t) = S0, g_k = Ω_kᵀ (b1 − T_k ×
// b0), g_t = b0. Joints below c that move only some of the skinning joints ("partial", LBS blends
// across a joint) get their blocks with each other, with t and g explicitly from their D, and with
// the common joints through per-(partial joint, c) sums U, V formed once after the loop.
// Symmetric blocks on A's diagonal (and Q) are formed in their lower triangle only; the products
// with skew matrices skip its zeros (mul_skew_*): the same values as the full products.
bool Tracker::tex_normal_(int i0, int i1, double* r, double* A, double* g, double* mom, double* pacc,
                          uint8_t* ptouched, double* r_other) {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  // A bucket is cleared when a vertex first adds to it (btouched); untouched ones stay out of the
  // tree sums and the common blocks below (their moments and blocks are zeros).
  bool btouched[model::kNumJoints] = {};
  std::memset(ptouched, 0, size_t(model::kNumJoints) * model::kNumJoints);
  const bool hit = tex_cache_hit_;  // forward_: a residual-only evaluation at this x came just before
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];  // D[t][a][i] = dX_i/dθ_{slot t, a}
  for (int i = i0; i < i1; ++i) {
    double X[3];
    int lca;
    double w[3], P[6], e[2], k;
    if (hit) {  // X, r, W, e, ρ' from the residual-only evaluation at this x (the same values)
      const TexPoint& p = tex_cache_[size_t(i)];
      for (int a = 0; a < 3; ++a) X[a] = p.X[a], w[a] = p.w[a];
      e[0] = p.e[0], e[1] = p.e[1], k = p.k;
      r[2 * i] = p.r2[0], r[2 * i + 1] = p.r2[1];
    }
    const int ns = vertex_partial_(i, X, &lca, slots, D, hit);
    if (!hit) {
      if (!(X[2] > opt_.raster.near_z)) return false;
      k = tex_residual_(i, X, r + 2 * i, w, e);
    }
    cam_.project_jacobian(X, P);  // P[1] = P[3] = 0
    // The vertex's moment terms side by side as the bucket holds them (Q, Q [X]×, [X]×ᵀ Q [X]×, b, X × b):
    // one elementwise sum into the bucket (add_to).
    double QQ[kMomentsPerJoint];
    double* Q = QQ + kS0;
    double* bq = QQ + kB0;
    if (opt_.tex_irls) {
      // IRLS curvature of the robust F_tex (what Ceres uses for a loss with negative second
      // derivative): Q = K PᵀP, b = K Pᵀ e with K = 2 w_tex stride ρ'(s). b is the exact gradient
      // (the same as Gᵀ r below); Q omits the negative curvature of ρ along e where GᵀG (G = W P,
      // W = dr̃/de) overstates the curvature of the outliers (ρ/s > ρ' across e, a positive square
      // along e), so the steps are longer and the LM needs fewer of them (docs/track.md).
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
    double* M = mom + kMomentsPerJoint * size_t(lca);
    if (!btouched[lca]) {
      btouched[lca] = true;
      std::memset(M, 0, sizeof(double) * kMomentsPerJoint);
    }
    // Moments about the pelvis T_0 (translation-invariant maths, smaller numbers to cancel).
    const double Xc[3] = {X[0] - tj_[0][0], X[1] - tj_[0][1], X[2] - tj_[0][2]};
    mul_skew_right(Q, Xc, QQ + kS1);              // Q [X]×
    mul_skew_left_t(Xc, QQ + kS1, QQ + kS2);      // [X]×ᵀ Q [X]×
    cross(Xc, bq, QQ + kB1);
    add_to(M, QQ, kMomentsPerJoint);
    // Partial joints k: blocks with the other partial ones explicitly; with a common joint l
    // (an ancestor of c) D_lᵀ Q D_k = Ω_lᵀ ([X]× − [T_l]×) Q D_k, accumulated as U = Σ [X]× Q D_k,
    // V = Σ Q D_k in the slot (k, c) and formed after the loop; (t, k) = Q D_k, g_k = D_kᵀ b here.
    for (int t = 0; t < ns; ++t) {
      const int st = slots[t];
      const int kj = free_joint_[st];
      double XV[kPartialPerPair];  // [X]× Q D_k, Q D_k: the terms of U, V (one sum into them)
      double* QD = XV + 9;  // Q D_k (D_k[i][a] = dX_i/dθ_{k,a} = D[t][a][i])
      mul33_nt(Q, D[t], QD);
      const int ct = 3 * st;
      {  // D_kᵀ Q D_k: the diagonal block, lower triangle
        double B[9];
        mul33_tn_lower(D[t], QD, B);
        for (int a = 0; a < 3; ++a)
          for (int c = 0; c <= a; ++c) A[size_t(ct + a) * nf + ct + c] += B[3 * a + c];
      }
      for (int u = 0; u < ns; ++u) {
        if (slots[u] <= st) continue;  // each partial pair once, rows = higher slot
        double B[9];
        mul33_tn(D[u], QD, B);  // D_uᵀ Q D_t: rows u, cols t
        double* Ar = A + size_t(3 * slots[u]) * nf + ct;
        for (int a = 0; a < 3; ++a, Ar += nf) Ar[0] += B[3 * a], Ar[1] += B[3 * a + 1], Ar[2] += B[3 * a + 2];
      }
      mul_skew_left(Xc, QD, XV);  // [X]× Q D_k
      const size_t slot_kc = size_t(kj) * model::kNumJoints + lca;
      double* UV = pacc + kPartialPerPair * slot_kc;
      if (!ptouched[slot_kc]) {
        ptouched[slot_kc] = 1;
        std::memset(UV, 0, sizeof(double) * kPartialPerPair);
      }
      add_to(UV, XV, kPartialPerPair);
      double* At = A + size_t(tc) * nf + ct;
      for (int a = 0; a < 3; ++a, At += nf) {  // (t, k) = Q D_k; g_k = D_kᵀ b
        At[0] += QD[3 * a], At[1] += QD[3 * a + 1], At[2] += QD[3 * a + 2];
        g[ct + a] += D[t][a][0] * bq[0] + D[t][a][1] * bq[1] + D[t][a][2] * bq[2];
      }
    }
  }
  // The other terms' rows (Eqs. 3.15, 3.5, 3.9; other_moments_) into the same buckets and sums.
  if (r_other && !other_moments_(r_other, MomentSink{mom, btouched, pacc, ptouched, A, g})) return false;
  // (common l, partial k) blocks: walking up k's chain, U, V summed over the slots (k, c) with c
  // at or below l, then Ω_lᵀ (U − [T_l]× V) at every free l.
  for (int sk = 0; sk < n_free_joints_; ++sk) {
    const int k = free_joint_[sk];
    double U[9] = {}, V[9] = {};
    bool any = false;
    for (int n = 1; n < nanc_[k]; ++n) {
      const int l = anc_[k][n];
      const size_t slot_kc = size_t(k) * model::kNumJoints + l;
      if (ptouched[slot_kc]) {
        const double* UV = pacc + kPartialPerPair * slot_kc;
        for (int e = 0; e < 9; ++e) U[e] += UV[e], V[e] += UV[9 + e];
        any = true;
      }
      const int sl = slot_[l];
      if (!any || sl < 0) continue;
      double TV[9], W[9], B[9];
      const double tl[3] = {tj_[l][0] - tj_[0][0], tj_[l][1] - tj_[0][1], tj_[l][2] - tj_[0][2]};
      mul_skew_left(tl, V, TV);  // [T_l]× V
      for (int e = 0; e < 9; ++e) W[e] = U[e] - TV[e];
      mul33_tn(omega_[l], W, B);  // Ω_lᵀ W: rows l (after k in post-order), cols k
      double* Ar = A + size_t(3 * sl) * nf + 3 * sk;
      for (int a = 0; a < 3; ++a, Ar += nf) Ar[0] += B[3 * a], Ar[1] += B[3 * a + 1], Ar[2] += B[3 * a + 2];
    }
  }
  // Buckets summed up the tree (parent < child), then the common blocks.
  for (int j = model::kNumJoints - 1; j > 0; --j) {
    if (!btouched[j]) continue;
    const double* Mj = mom + kMomentsPerJoint * size_t(j);
    const int p = model::kJointParents[j];
    double* Mp = mom + kMomentsPerJoint * size_t(p);
    if (btouched[p]) {
      add_to(Mp, Mj, kMomentsPerJoint);
    } else {  // 0 + Mj: what the sum into a cleared bucket gives
      btouched[p] = true;
      for (int e = 0; e < kMomentsPerJoint; ++e) Mp[e] = 0.0 + Mj[e];
    }
  }
  if (!btouched[0]) return true;  // no vertex
  for (int sk = 0; sk < n_free_joints_; ++sk) {
    const int k = free_joint_[sk];
    if (!btouched[k]) continue;  // no vertex with its c in k's subtree: zero blocks
    const double* M = mom + kMomentsPerJoint * size_t(k);
    const double(*Ok)[3] = omega_[k];  // Ω_k by columns: Ok[a] = ω_{k,a}
    const double tk[3] = {tj_[k][0] - tj_[0][0], tj_[k][1] - tj_[0][1], tj_[k][2] - tj_[0][2]};
    // H = S1 − S0 [T_k]× (so the (t, k) block is −H Ω_k and M_lk = S2 − S1ᵀ[T_k] − [T_l]ᵀ H ... below)
    double S0T[9], H[9];
    mul_skew_right(M + kS0, tk, S0T);
    for (int e = 0; e < 9; ++e) H[e] = M[kS1 + e] - S0T[e];
    // K = S2 − S1ᵀ [T_k]×: M_lk = K − [T_l]×ᵀ H
    double S1tT[9], K[9];
    mul_t_skew_right(M + kS1, tk, S1tT);
    for (int e = 0; e < 9; ++e) K[e] = M[kS2 + e] - S1tT[e];
    for (int n = 0; n < nanc_[k]; ++n) {
      const int l = anc_[k][n];
      const int sl = slot_[l];
      if (sl < 0) continue;
      double TlH[9], Mlk[9], MO[9], B[9];
      const double tl[3] = {tj_[l][0] - tj_[0][0], tj_[l][1] - tj_[0][1], tj_[l][2] - tj_[0][2]};
      mul_skew_left_t(tl, H, TlH);  // [T_l]×ᵀ H
      for (int e = 0; e < 9; ++e) Mlk[e] = K[e] - TlH[e];
      mul33_nt(Mlk, Ok, MO);  // M_lk Ω_k
      const int rr = 3 * sl, cc = 3 * sk;
      if (n == 0) {  // l = k: the diagonal block, lower triangle
        mul33_tn_lower(omega_[l], MO, B);
        for (int a = 0; a < 3; ++a)
          for (int c = 0; c <= a; ++c) A[size_t(rr + a) * nf + cc + c] += B[3 * a + c];
      } else {
        mul33_tn(omega_[l], MO, B);  // Ω_lᵀ M_lk Ω_k: rows l (slot > sk in post-order), cols k
        double* Ar = A + size_t(rr) * nf + cc;
        for (int a = 0; a < 3; ++a, Ar += nf) Ar[0] += B[3 * a], Ar[1] += B[3 * a + 1], Ar[2] += B[3 * a + 2];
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
  const double* M0 = mom;  // the root's bucket: every vertex
  for (int a = 0; a < 3; ++a) {
    for (int c = 0; c <= a; ++c) A[size_t(tc + a) * nf + tc + c] += M0[kS0 + 3 * a + c];
    g[tc + a] += M0[kB0 + a];
  }
  return true;
}

bool Tracker::evaluate_last(const double* x, double* r, double* J) {
  const bool want = J != nullptr;
  forward_(x, want);
  const int nf = last_num_parameters();

  // Eq. 3.14 (tex_rows_) and the other terms' rows in two fixed tasks of one pool job: task 0 the
  // other rows and the first kTexShare0 of the F_tex vertices, task 1 the rest (about equal work;
  // every row is computed the same way whatever the thread count). A residual-only evaluation keeps
  // its F_tex values (tex_cache_) for a full evaluation at the same x.
  if (!want) tex_cache_ok_ = false;
  const int split = int(int64_t(n_tex_) * kTexShare0 / 256);
  const int row = 2 * n_tex_;
  auto task = [&](int c) {
    bool ok = true;
    if (c == 0) ok = other_rows_(r + row, want ? J + size_t(row) * nf : nullptr);
    ok = ok && tex_rows_(c == 0 ? 0 : split, c == 0 ? split : n_tex_, r, J);
    chunk_ok_[c] = ok ? 1 : 0;
  };
  if (pool_) pool_->parallel_for(2, task);
  else for (int c = 0; c < 2; ++c) task(c);
  if (!chunk_ok_[0] || !chunk_ok_[1]) return false;
  if (!want) {
    std::memcpy(tex_cache_x_, x, sizeof(double) * size_t(nf));
    tex_cache_ok_ = true;
  }
  return true;
}

bool Tracker::evaluate_last_normal(const double* x, double* r, double* A, double* g) {
  forward_(x, true);
  const int nf = last_num_parameters();
  const size_t nn = size_t(nf) * nf;
  // kTexBlocks fixed tasks, each into its own partial (A, g): task k the k-th block of F_tex
  // vertices, task 0 also the other terms' rows (into the same moments: other_moments_), so its
  // block is smaller by what they cost, kOtherRowsVertices F_tex vertices per point (each joint,
  // POF part and face point; a fixed estimate from callgrind counts). The partials are summed in
  // task order: the same sums whatever the thread count.
  static_assert(kTexBlocks == 2, "the split and the sum below are for 2 blocks");
  const int row = 2 * n_tex_;
  const int other = int(kOtherRowsVertices * (model::kNumBodyJoints + n_parts_ + n_face_));
  const int split = std::max(0, std::min(n_tex_, (n_tex_ - other + 1) / 2));
  auto task = [&](int k) {
    double* Ak = &tex_part_[size_t(k) * (nn + nf)];
    double* gk = Ak + nn;
    for (int a = 0; a < nf; ++a) std::memset(Ak + size_t(a) * nf, 0, sizeof(double) * size_t(a + 1));
    std::memset(gk, 0, sizeof(double) * size_t(nf));
    const size_t pairs = size_t(model::kNumJoints) * model::kNumJoints;
    const bool ok = tex_normal_(k == 0 ? 0 : split, k == 0 ? split : n_tex_, r, Ak, gk,
                                &moments_[size_t(k) * kMomentsPerJoint * model::kNumJoints],
                                &partial_acc_[size_t(k) * kPartialPerPair * pairs], &partial_touched_[size_t(k) * pairs],
                                k == 0 ? r + row : nullptr);
    chunk_ok_[k] = ok ? 1 : 0;
  };
  if (pool_) pool_->parallel_for(kTexBlocks, task);
  else for (int k = 0; k < kTexBlocks; ++k) task(k);
  for (int k = 0; k < kTexBlocks; ++k)
    if (!chunk_ok_[k]) return false;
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
    const double* p0 = &tex_part_[off];
    const double* p1 = p0 + stride;
    int b = 0;
    for (; b + 2 <= a + 1; b += 2) {
      const V2 v = ld(p0 + b) + ld(p1 + b);
      std::memcpy(o + b, &v, sizeof(v));
    }
    for (; b <= a; ++b) o[b] = p0[b] + p1[b];
  }
  for (int a = 0; a < nf; ++a) g[a] = tex_part_[nn + a] + tex_part_[(nn + nf) + nn + a];
  return true;
}

// Rows of F_Δz, F_POF and F^F (after the F_tex rows) into R and, when non-null, the dense J. Each
// row is formed over the columns its joint chains can touch only (take_columns_). The LM's JᵀJ, Jᵀr
// of these rows come from other_moments_ instead (this row-by-row form into (A, g), quadratic in
// the chain length, was evaluate_last_normal's task 0 until session 6).
// The point Jacobians pjac_, kjac_ are kept zero between calls (only touched columns cleared).
bool Tracker::other_rows_(double* r, double* J) {
  const bool want = J != nullptr;
  const int nf = last_num_parameters();
  double* pj = pjac_.data();
  uint8_t* pm = want ? pmark_.data() : nullptr;
  int* cand = other_cand_.data();  // candidate columns of the current point / row
  int* cols = other_nz_.data();    // a row's nonzero columns
  double* vals = other_val_.data();
  int row = 0;
  // Row RW: VALS[e] for the columns CAND[e], e < K, into J (exact zeros dropped).
  const auto emit = [&](int rw, int k) {
    int n = 0;
    for (int e = 0; e < k; ++e)
      if (vals[e] != 0.0) {
        cols[n] = cand[e];
        vals[n++] = vals[e];
      }
    double* Jr = J + size_t(rw) * nf;
    std::memset(Jr, 0, sizeof(double) * size_t(nf));
    for (int e = 0; e < n; ++e) Jr[cols[e]] = vals[e];
  };
  // NR rows from RW on over the same K candidate columns, values vals[t * kMaxFree + e], into J.
  const auto emit_rows = [&](int rw, int nr, int k) {
    for (int t = 0; t < nr; ++t) {
      double* Jr = J + size_t(rw + t) * nf;
      std::memset(Jr, 0, sizeof(double) * size_t(nf));
      for (int e = 0; e < k; ++e) Jr[cand[e]] = vals[t * kMaxFree + e];
    }
  };
  const auto clear_pj = [&](int k) {
    for (int e = 0; e < k; ++e)
      for (int a = 0; a < 3; ++a) pj[a * nf + cand[e]] = 0;
  };

  // Eq. 3.15: r = sqrt(2 w_Δz) (J_m^{+z} − J_m^z(i)), centimetres.
  const double s_dz = std::sqrt(2.0 * opt_.w_dz) * kCmPerM;
  for (int m = 0; m < model::kNumBodyJoints; ++m, ++row) {
    double X[3] = {0, 0, 0};
    add_joint_(m, 1.0, X, want ? pj : nullptr, pm);
    r[row] = s_dz * (X[2] - prev_jz_[m]);
    if (!want) continue;
    const int k = take_columns_(pm, cand);
    for (int e = 0; e < k; ++e) vals[e] = s_dz * pj[2 * nf + cand[e]];
    emit(row, k);
    clear_pj(k);
  }
  // Optional (not in the paper): r = sqrt(2 w_Δz,rel) ((J_m^z − J_0^z) − (same at i)), m = 1..21, cm.
  if (opt_.w_dz_rel > 0) {
    const double s_rel = std::sqrt(2.0 * opt_.w_dz_rel) * kCmPerM;
    for (int m = 1; m < model::kNumBodyJoints; ++m, ++row) {
      double X[3] = {0, 0, 0};
      add_joint_(m, 1.0, X, want ? pj : nullptr, pm);
      add_joint_(0, -1.0, X, want ? pj : nullptr, pm);
      r[row] = s_rel * (X[2] - (prev_jz_[m] - prev_jz_[0]));
      if (!want) continue;
      const int k = take_columns_(pm, cand);
      for (int e = 0; e < k; ++e) vals[e] = s_rel * pj[2 * nf + cand[e]];
      emit(row, k);
      clear_pj(k);
    }
  }

  // Optional (not in the paper): r = sqrt(2 w_s2) (J_m^+ − J_m(Ψ_{i+1})), m = 0..21, x y z, cm.
  // Three rows r = scale (J_m^+ − target) in x, y, z and their Jacobian (shared by the two terms below).
  const auto joint_rows = [&](int m, double scale, const double* target) {
    double X[3] = {0, 0, 0};
    add_joint_(m, 1.0, X, want ? pj : nullptr, pm);
    for (int a = 0; a < 3; ++a) r[row + a] = scale * (X[a] - target[a]);
    if (want) {
      const int k = take_columns_(pm, cand);
      for (int a = 0; a < 3; ++a)
        for (int e = 0; e < k; ++e) vals[a * kMaxFree + e] = scale * pj[a * nf + cand[e]];
      emit_rows(row, 3, k);
      clear_pj(k);
    }
    row += 3;
  };
  if (opt_.w_stage2 > 0) {
    const double s_s2 = std::sqrt(2.0 * opt_.w_stage2) * kCmPerM;
    for (int m = 0; m < model::kNumBodyJoints; ++m) joint_rows(m, s_s2, s2_j_[m]);
  }

  // Optional (not in the paper): F_Δz's smoothness extended to x, y for the joints no F_tex
  // vertex moves (outside the frame): r = sqrt(2 w) (J_m^{x,y} − J_m^{x,y}(i)), cm.
  if (n_unseen_ > 0) {
    const double s_u = std::sqrt(2.0 * opt_.w_dxy_unseen) * kCmPerM;
    for (int q = 0; q < n_unseen_; ++q) joint_rows(unseen_[q], s_u, prev_j_[unseen_[q]]);
  }

  // Layout keypoints used by F_POF and F^F (model keypoint terms, model/body_model.h); keypoint s's
  // touched free joints in kmark_[s] (kept until the end, then its kjac_ columns are cleared).
  const int nj = model::kNumJoints;
  uint8_t* um = pmark_.data();  // a row's union of keypoint marks (pj is not used below)
  if (n_kp_ > 0) {
    for (int s = 0; s < n_kp_; ++s) {
      double* X = &kp_[3 * size_t(s)];
      X[0] = X[1] = X[2] = 0;
      double* dX = want ? &kjac_[3 * size_t(s) * nf] : nullptr;
      uint8_t* km = want ? &kmark_[size_t(s) * nj] : nullptr;
      const int k = kp_ids_[s];
      for (int q = 0; q < kpn_[k]; ++q) {
        const model::Term* terms = nullptr;
        const int njt = m_->keypoint_joint_terms(kpm_[k][q], &terms);
        for (int e = 0; e < njt; ++e) add_joint_(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX, km);
        const int nv = m_->keypoint_vertex_terms(kpm_[k][q], &terms);
        for (int e = 0; e < nv; ++e) add_vertex_(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX, km);
      }
    }
  }
  const auto clear_kjac = [&]() {
    if (!want) return;
    for (int s = 0; s < n_kp_; ++s) {
      const int k = take_columns_(&kmark_[size_t(s) * nj], cand);
      double* D = &kjac_[3 * size_t(s) * nf];
      for (int e = 0; e < k; ++e)
        for (int a = 0; a < 3; ++a) D[a * nf + cand[e]] = 0;
    }
  };

  // Eq. 3.5 (and its hand versions) in 3.16: r = sqrt(w c) (P̃ − P̂), P̃ = d / |d|, d = K_n − K_m.
  for (int q = 0; q < n_parts_; ++q, row += 3) {
    const int a = part_a_[q], b = part_b_[q];
    double d[3], u[3];
    for (int k = 0; k < 3; ++k) d[k] = kp_[3 * b + k] - kp_[3 * a + k];
    const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(L > 1e-9)) {
      clear_kjac();
      return false;
    }
    for (int k = 0; k < 3; ++k) u[k] = d[k] / L;
    const double w = part_w_[q];
    for (int k = 0; k < 3; ++k) r[row + k] = w * (u[k] - part_dir_[q][k]);
    if (!want) continue;
    double G[9];  // w dP̃/dd = w (I − u uᵀ) / |d|
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
    const double* KA = &kjac_[3 * size_t(a) * nf];
    const double* KB = &kjac_[3 * size_t(b) * nf];
    for (int j = 0; j < n_free_joints_; ++j) um[j] = kmark_[size_t(a) * nj + j] | kmark_[size_t(b) * nj + j];
    const int kc = take_columns_(um, cand);
    for (int e = 0; e < kc; ++e) {  // column c of G (K_n − K_m)'s Jacobian; the difference once per c
      const int c = cand[e];
      const double dd[3] = {KB[c] - KA[c], KB[nf + c] - KA[nf + c], KB[2 * nf + c] - KA[2 * nf + c]};
      for (int i = 0; i < 3; ++i) {
        double sum = 0;
        for (int k = 0; k < 3; ++k) sum += G[3 * i + k] * dd[k];
        vals[i * kMaxFree + e] = sum;
      }
    }
    emit_rows(row, 3, kc);
  }

  // Eq. 3.9 inside 3.16 (F^F): r = sqrt(2 w_F c) (Π(K_f) − k̂_f), pixels; then the optional body
  // 2D anchor, same form with w_2d_body.
  for (int f = 0; f < n_face_; ++f, row += 2) {
    const int s = face_slot_[f];
    const double* X = &kp_[3 * size_t(s)];
    if (!(X[2] > opt_.raster.near_z)) {
      clear_kjac();
      return false;
    }
    double uv[2];
    cam_.project(X, uv);
    const double w = face_w_[f];
    r[row] = w * (uv[0] - face_px_[f][0]);
    r[row + 1] = w * (uv[1] - face_px_[f][1]);
    if (!want) continue;
    double P[6];
    cam_.project_jacobian(X, P);
    const double* D = &kjac_[3 * size_t(s) * nf];
    for (int j = 0; j < n_free_joints_; ++j) um[j] = kmark_[size_t(s) * nj + j];
    const int kc = take_columns_(um, cand);
    for (int e = 0; e < kc; ++e) {
      const int c = cand[e];
      vals[e] = w * (P[0] * D[c] + P[1] * D[nf + c] + P[2] * D[2 * nf + c]);
      vals[kMaxFree + e] = w * (P[3] * D[c] + P[4] * D[nf + c] + P[5] * D[2 * nf + c]);
    }
    emit_rows(row, 2, kc);
  }
  clear_kjac();
  // Optional (not in the paper): r = sqrt(2 w_theta_prior) (θ_k − θ_k(Ψ_{i+1})), every free joint k, rad.
  if (n_prior_ > 0) {
    const double s = std::sqrt(2.0 * opt_.w_theta_prior);
    for (int sl = 0; sl < n_prior_; ++sl) {
      const int j = free_joint_[sl];
      for (int a = 0; a < 3; ++a, ++row) {
        r[row] = s * (cur_.theta[j][a] - s2_theta_[j][a]);
        if (!want) continue;
        double* Jr = J + size_t(row) * nf;
        std::memset(Jr, 0, sizeof(double) * size_t(nf));
        Jr[3 * sl + a] = s;
      }
    }
  }
  return true;
}

// ---- The other rows' normal equations from moments (task 0 of evaluate_last_normal) ----
// Every row of F_Δz (Eq. 3.15), F_Δz,rel, F_s2, the unseen smoothness, F_POF (Eq. 3.5 in 3.16) and
// F^F (Eq. 3.9 in 3.16) is G dP/dx for a "point" P = Σ_c w_c y_c over point terms c (a posed joint
// T_m, or one skinning influence y_q = Rg_j (x − J_j) + T_j of a keypoint's vertex) and a row
// factor G (1 x 3, 3 x 3 or 2 x 3): Q = GᵀG, b = Gᵀr. Term c moves with θ of its joint j_c and j_c's
// ancestors (T_m: j = parent(m), as add_joint_; or j = m, the same Jacobian since ω_m × (T_m − T_m)
// = 0; j = -1: with t only). With W = Σ_c w_c: dP/dt = W I, and for a joint k that moves every term
// ("common": the terms' lowest common ancestor c and its ancestors) dP/dθ_k = −[P − W T_k]× Ω_k. So,
// as a vertex of tex_normal_ (whose W = 1), a point adds S0 += W² Q, S1 += W Q [P]×, S2 += [P]×ᵀ Q
// [P]×, b0 += W b, b1 += P × b (about the pelvis) to the bucket of c, in the same buckets as the
// F_tex vertices of its block; the tree sums and the (ancestor, joint) blocks are formed once for
// both. Joints below c that move some terms only ("partial") are explicit as in tex_normal_, with
// (t, k) = W Q D_k and V += W Q D_k.
// - A joint T_m (m > 0) is one term at c = parent(m), W = 1 (no cancellation in θ_m's column): its
//   F_Δz, F_Δz,rel, F_s2 and unseen rows fold into one Q, b. T_0 = t: its rows go to (t, t), g_t.
// - F_Δz,rel's d = T_m − T_0 has the θ-Jacobian of T_m and no t dependence: it is added as part of
//   T_m, then its t blocks are taken out explicitly ((t, t) −= Q, g_t −= b, (t, k) −= Q D_k along
//   m's chain; Q = q e_z e_zᵀ, so the z row only).
// - A POF direction d = K_b − K_a (Eq. 3.5) is a point with the terms of K_b and those of K_a negated,
//   the keypoints' joints attached at themselves (j = m): W = 0 for joint keypoints, so a part's
//   moments are S2's and b1 = d × b only, and a part between a joint and its child has no partial
//   joint at all.
// - A face keypoint (Eq. 3.9; and the optional body 2D anchor) is a point whose terms' weights need
//   not sum to 1 (W is the sum).
// Same sums as JᵀJ, Jᵀr of evaluate_last's dense rows up to rounding (tests/test_track.cpp).
namespace {
// Lowest common ancestor of joints A, B (-1: the t-only "joint" above the root; parent < child).
inline int common_ancestor(int a, int b) {
  while (a != b) {
    if (a > b) a = model::kJointParents[a];
    else b = model::kJointParents[b];
  }
  return a;
}
}  // namespace

// The point terms of layout keypoint K (Σ_q kpw_ · model keypoint, each Σ joint terms + Σ vertex
// terms, as other_rows_ adds them) into OUT; returns their number. A joint term T_m gets j = m when
// JOINTS_AT_SELF, else parent(m).
int Tracker::point_terms_(int k, bool joints_at_self, PointTerm* out) const {
  int n = 0;
  for (int q = 0; q < kpn_[k]; ++q) {
    const model::Term* terms = nullptr;
    const int njt = m_->keypoint_joint_terms(kpm_[k][q], &terms);
    for (int e = 0; e < njt; ++e) {
      const int m = terms[e].index;
      PointTerm& p = out[n++];
      p.j = joints_at_self ? m : model::kJointParents[m];
      p.joint = true;
      p.w = kpw_[k][q] * terms[e].weight;
      for (int a = 0; a < 3; ++a) p.y[a] = tj_[m][a];
    }
    const int nv = m_->keypoint_vertex_terms(kpm_[k][q], &terms);
    for (int e = 0; e < nv; ++e) {
      for_each_influence_(terms[e].index, [&](int j, double wq, double wsum, const double d[3]) {
        PointTerm& p = out[n++];
        p.j = j;
        p.joint = false;
        p.w = kpw_[k][q] * terms[e].weight * wq / wsum;
        mat_vec(rg_[j], d, p.y);
        for (int a = 0; a < 3; ++a) p.y[a] += tj_[j][a];
      });
    }
  }
  return n;
}

// Joint C's bucket of S, cleared when first used (tex_normal_'s convention).
double* Tracker::MomentSink::bucket(int c) const {
  double* M = mom + kMomentsPerJoint * size_t(c);
  if (!btouched[c]) {
    btouched[c] = true;
    std::memset(M, 0, sizeof(double) * kMomentsPerJoint);
  }
  return M;
}

// The point P = Σ PA's terms − Σ PB's terms with row factor Q = GᵀG, b = Gᵀr (see above) into S.
void Tracker::point_normal_(const PointTerm* pa, int na, const PointTerm* pb, int nb, const double Q[9],
                            const double b[3], const MomentSink& S) const {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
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
      for (int a = 0; a < 3; ++a) Y[a] += w * (p[e].y[a] - tj_[0][a]);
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
        const int s = slot_[k];
        if (s >= 0) acc.add(s, k, sg * p[e].w, p[e].y, slots);
      }
  }
  acc.blocks(tj_, omega_, D);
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
    const int kj = free_joint_[st];
    double QD[9];  // Q D_k
    mul33_nt(Q, D[t], QD);
    const int ct = 3 * st;
    {
      double B[9];
      mul33_tn_lower(D[t], QD, B);
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c <= a; ++c) A[size_t(ct + a) * nf + ct + c] += B[3 * a + c];
    }
    for (int u = 0; u < ns; ++u) {
      if (slots[u] <= st) continue;
      double B[9];
      mul33_tn(D[u], QD, B);
      double* Ar = A + size_t(3 * slots[u]) * nf + ct;
      for (int a = 0; a < 3; ++a, Ar += nf) Ar[0] += B[3 * a], Ar[1] += B[3 * a + 1], Ar[2] += B[3 * a + 2];
    }
    if (lca >= 0) {
      double YQD[9];
      mul_skew_left(Y, QD, YQD);  // [P]× Q D_k
      const size_t slot_kc = size_t(kj) * model::kNumJoints + lca;
      double* UV = S.pacc + kPartialPerPair * slot_kc;
      if (!S.ptouched[slot_kc]) {
        S.ptouched[slot_kc] = 1;
        std::memset(UV, 0, sizeof(double) * kPartialPerPair);
      }
      for (int e = 0; e < 9; ++e) UV[e] += YQD[e], UV[9 + e] += W * QD[e];
    }
    double* At = A + size_t(tc) * nf + ct;
    for (int a = 0; a < 3; ++a, At += nf) {  // (t, k) = W Q D_k; g_k = D_kᵀ b
      At[0] += W * QD[3 * a], At[1] += W * QD[3 * a + 1], At[2] += W * QD[3 * a + 2];
      g[ct + a] += D[t][a][0] * b[0] + D[t][a][1] * b[1] + D[t][a][2] * b[2];
    }
  }
}

// The rows of other_rows_ (after the F_tex rows): R as other_rows_ gives it (the same values), and
// their JᵀJ, Jᵀr as moments into S's buckets (formed by tex_normal_ with its vertices' ones), the
// partial and t-only blocks into S.A, S.g (see above): a point costs O(tree depth), not O(columns²).
bool Tracker::other_moments_(double* r, const MomentSink& S) {
  if (!other_rows_(r, nullptr)) return false;  // r and the keypoints kp_
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  double* A = S.A;
  double* g = S.g;
  const int nb = model::kNumBodyJoints;
  // Row offsets as other_rows_ lays them out.
  const int r_dz = 0, r_rel = nb, r_s2 = r_rel + (opt_.w_dz_rel > 0 ? nb - 1 : 0);
  const int r_u = r_s2 + (opt_.w_stage2 > 0 ? 3 * nb : 0), r_pof = r_u + 3 * n_unseen_, r_face = r_pof + 3 * n_parts_;
  // Joint rows (Eq. 3.15 and the optional ones), one diagonal Q, b per joint: G = s e_zᵀ (F_Δz,
  // F_Δz,rel) or s I (F_s2, unseen).
  {
    double Qj[model::kNumBodyJoints][3] = {}, bj[model::kNumBodyJoints][3] = {};
    double qrel[model::kNumBodyJoints] = {}, brel[model::kNumBodyJoints] = {};  // F_Δz,rel's (z)
    const double s_dz = std::sqrt(2.0 * opt_.w_dz) * kCmPerM;
    for (int m = 0; m < nb; ++m) Qj[m][2] += s_dz * s_dz, bj[m][2] += s_dz * r[r_dz + m];
    if (opt_.w_stage2 > 0) {
      const double s = std::sqrt(2.0 * opt_.w_stage2) * kCmPerM;
      for (int m = 0; m < nb; ++m)
        for (int a = 0; a < 3; ++a) Qj[m][a] += s * s, bj[m][a] += s * r[r_s2 + 3 * m + a];
    }
    if (n_unseen_ > 0) {
      const double s = std::sqrt(2.0 * opt_.w_dxy_unseen) * kCmPerM;
      for (int q = 0; q < n_unseen_; ++q)
        for (int a = 0; a < 3; ++a) Qj[unseen_[q]][a] += s * s, bj[unseen_[q]][a] += s * r[r_u + 3 * q + a];
    }
    if (opt_.w_dz_rel > 0) {
      const double s = std::sqrt(2.0 * opt_.w_dz_rel) * kCmPerM;
      for (int m = 1; m < nb; ++m) qrel[m] = s * s, brel[m] = s * r[r_rel + m - 1];
    }
    // T_0 = t: (t, t) and g_t only.
    for (int a = 0; a < 3; ++a) {
      A[size_t(tc + a) * nf + tc + a] += Qj[0][a];
      g[tc + a] += bj[0][a];
    }
    for (int m = 1; m < nb; ++m) {
      double* M = S.bucket(model::kJointParents[m]);
      const double q[3] = {Qj[m][0], Qj[m][1], Qj[m][2] + qrel[m]};
      const double b[3] = {bj[m][0], bj[m][1], bj[m][2] + brel[m]};
      const double Y[3] = {tj_[m][0] - tj_[0][0], tj_[m][1] - tj_[0][1], tj_[m][2] - tj_[0][2]};
      const double Q[9] = {q[0], 0, 0, 0, q[1], 0, 0, 0, q[2]};
      double QY[9], YQY[9], yb[3];
      mul_skew_right(Q, Y, QY);
      mul_skew_left_t(Y, QY, YQY);
      cross(Y, b, yb);
      for (int e = 0; e < 9; ++e) M[kS0 + e] += Q[e], M[kS1 + e] += QY[e], M[kS2 + e] += YQY[e];
      for (int a = 0; a < 3; ++a) M[kB0 + a] += b[a], M[kB1 + a] += yb[a];
      if (qrel[m] == 0) continue;
      // F_Δz,rel has no t dependence: take its (t, t), g_t and (t_z, k) = q (dT_m/dθ_k)_z out again.
      A[size_t(tc + 2) * nf + tc + 2] -= qrel[m];
      g[tc + 2] -= brel[m];
      double* At = A + size_t(tc + 2) * nf;
      for (int n = 1; n < nanc_[m]; ++n) {
        const int k = anc_[m][n];
        const int s = slot_[k];
        if (s < 0) continue;
        const double e0 = tj_[m][0] - tj_[k][0], e1 = tj_[m][1] - tj_[k][1];
        for (int a = 0; a < 3; ++a) {
          const double* w = omega_[k][a];
          At[3 * s + a] -= qrel[m] * (w[0] * e1 - w[1] * e0);  // (ω × (T_m − T_k))_z
        }
      }
    }
  }
  // The keypoints' point terms (joints at themselves: used by the POF parts below; a face or body
  // 2D point at a joint keypoint gets its own terms, joints at their parents).
  int nt = 0;
  for (int s = 0; s < n_kp_; ++s) {
    kp_t0_[s] = nt;
    kp_tn_[s] = point_terms_(kp_ids_[s], true, &kp_terms_[size_t(nt)]);
    nt += kp_tn_[s];
  }
  // Eq. 3.5: d = K_b − K_a, G = w (I − u uᵀ) / |d| (symmetric), Q = G², b = G r.
  for (int q = 0; q < n_parts_; ++q) {
    const int a = part_a_[q], bb = part_b_[q];
    double d[3];
    for (int k = 0; k < 3; ++k) d[k] = kp_[3 * bb + k] - kp_[3 * a + k];
    const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double u[3] = {d[0] / L, d[1] / L, d[2] / L};
    const double w = part_w_[q];
    double G[9], Q[9], b[3];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
    mul33(G, G, Q);
    const double* rr = r + r_pof + 3 * q;
    for (int i = 0; i < 3; ++i) b[i] = G[3 * i] * rr[0] + G[3 * i + 1] * rr[1] + G[3 * i + 2] * rr[2];
    point_normal_(&kp_terms_[size_t(kp_t0_[bb])], kp_tn_[bb], &kp_terms_[size_t(kp_t0_[a])], kp_tn_[a], Q, b, S);
  }
  // Eq. 3.9: G = w dΠ/dX (2 x 3) at the keypoint (and the optional body 2D anchor).
  PointTerm* own = &kp_terms_[size_t(nt)];  // a keypoint's terms with its joints at their parents
  for (int f = 0; f < n_face_; ++f) {
    const int s = face_slot_[f];
    double P[6];
    cam_.project_jacobian(&kp_[3 * size_t(s)], P);
    const double w = face_w_[f];
    const double r0 = r[r_face + 2 * f], r1 = r[r_face + 2 * f + 1];
    double Q[9], b[3];
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < 3; ++k) Q[3 * i + k] = w * w * (P[i] * P[k] + P[3 + i] * P[3 + k]);
      b[i] = w * (P[i] * r0 + P[3 + i] * r1);
    }
    const PointTerm* pt = &kp_terms_[size_t(kp_t0_[s])];
    int n = kp_tn_[s];
    bool joints = false;
    for (int e = 0; e < n; ++e) joints |= pt[e].joint;
    if (joints) {  // W != 0: a joint term at its own joint would cancel in θ_m's column only to rounding
      n = point_terms_(kp_ids_[s], false, own);
      pt = own;
    }
    point_normal_(pt, n, nullptr, 0, Q, b, S);
  }
  // The θ prior (w_theta_prior): J = s I on the free joints' θ columns, so s² on A's diagonal, s r in g.
  if (n_prior_ > 0) {
    const double s = std::sqrt(2.0 * opt_.w_theta_prior);
    const int r_prior = r_face + 2 * n_face_;
    for (int q = 0; q < n_prior_; ++q)
      for (int a = 0; a < 3; ++a) {
        const int c = 3 * q + a;
        A[size_t(c) * nf + c] += s * s;
        g[c] += s * r[r_prior + 3 * q + a];
      }
  }
  return true;
}

Status Tracker::init(const model::BodyModel* model, const fit::Layout& layout, const PinholeCamera& cam,
                     int max_width, int max_height, const TrackOptions& opt, ThreadPool* pool) {
  if (!model || model->num_vertices() <= 0) return Status::Error("track: init needs a loaded body model");
  if (cam.width <= 0 || cam.height <= 0 || cam.width > max_width || cam.height > max_height)
    return Status::Errorf("track: camera frame %dx%d outside the planned maximum %dx%d", cam.width, cam.height,
                          max_width, max_height);
  if (opt.vertex_stride < 1 || opt.atlas_size < 8 || opt.rounds < 1)
    return Status::Errorf("track: bad options (vertex_stride %d, atlas_size %d, rounds %d)", opt.vertex_stride,
                          opt.atlas_size, opt.rounds);
  if (layout.num_joints != model::kNumJoints || layout.num_keypoints > fit::kMaxKeypoints ||
      layout.num_parts > fit::kMaxParts)
    return Status::Errorf("track: layout has %d joints / %d keypoints / %d parts; expected %d joints", layout.num_joints,
                          layout.num_keypoints, layout.num_parts, model::kNumJoints);
  m_ = model;
  layout_ = layout;
  cam_ = cam;
  opt_ = opt;
  s_tex_ = std::sqrt(2.0 * opt_.w_tex * opt_.vertex_stride);
  V_ = model->num_vertices();
  MTC_TRY(ev_.init(model));
  MTC_TRY(ev_tex_.init(model));
  MTC_TRY(raster_.init(max_width, max_height, V_));
  MTC_TRY(raster_tex_.init(max_width, max_height, V_));
  // The model's UVs have v up (OBJ); render/texture.h wants v down.
  const int nuv = model->num_uvs();
  uv_flipped_.resize(2 * size_t(nuv));
  for (int i = 0; i < nuv; ++i) {
    uv_flipped_[2 * i] = model->uvs()[2 * i];
    uv_flipped_[2 * i + 1] = 1.0f - model->uvs()[2 * i + 1];
  }
  render::UvView uv{uv_flipped_.data(), nuv, model->triangle_uvs()};
  MTC_TRY(mapper_.init(opt.atlas_size, opt.atlas_size, 3, model->num_triangles(), model->triangles(), V_, uv, pool));
  mapper_.make_atlas(&atlas_);
  flow::TargetOptions flow_opt = opt.flow;
  flow_opt.vertex_stride = opt.vertex_stride;  // F_tex reads only these: the flow is evaluated for them alone
  MTC_TRY(targets_.init(max_width, max_height, V_, flow_opt, pool));
  synth_.reserve(max_width, max_height, 3);

  // Ancestors (self first, root last) and which joints may be freed.
  for (int j = 1; j < model::kNumJoints; ++j)
    if (model::kJointParents[j] >= j) return Status::Error("track: joint parents must precede their children");
  main_joint_.assign(size_t(model->num_vertices()), 0);
  for (int v = 0; v < model->num_vertices(); ++v) {
    const int32_t* js = model->skin_joints() + model::kMaxInfluences * size_t(v);
    const float* ws = model->skin_weights() + model::kMaxInfluences * size_t(v);
    int best = 0;
    for (int q = 1; q < model::kMaxInfluences; ++q)
      if (ws[q] > ws[best]) best = q;
    main_joint_[size_t(v)] = js[best];
  }
  for (int j = 0; j < model::kNumJoints; ++j) {
    nanc_[j] = 0;
    for (int k = j; k >= 0; k = model::kJointParents[k]) anc_[j][nanc_[j]++] = k;
    joint_can_free_[j] = layout.joint_stage[j] >= 0;
  }
  // Post-order of the joint tree (parent < child): children in index order, then the joint.
  {
    int n = 0, stack[model::kNumJoints], next_child[model::kNumJoints], top = 0;
    for (int j = 0; j < model::kNumJoints; ++j) next_child[j] = j + 1;
    stack[top++] = 0;
    while (top > 0) {
      const int j = stack[top - 1];
      int c = next_child[j];
      while (c < model::kNumJoints && model::kJointParents[c] != j) ++c;
      if (c < model::kNumJoints) {
        next_child[j] = c + 1;
        stack[top++] = c;
      } else {
        post_order_[n++] = j;
        --top;
      }
    }
    if (n != model::kNumJoints) return Status::Errorf("track: joint tree reaches %d of %d joints", n, model::kNumJoints);
  }
  // Layout keypoint -> model keypoints (fit/source.h meas_kind / side / row).
  for (int k = 0; k < layout.num_keypoints; ++k) {
    kpn_[k] = 0;
    const int kind = layout.meas_kind[k], row = layout.meas_row[k], side = layout.meas_side[k];
    if (kind == 0 && row >= 0 && row < model::kNumBodyKp) {
      kpm_[k][0] = row, kpw_[k][0] = 1, kpn_[k] = 1;
    } else if (kind == 0 && (row == measure::kMidShoulder || row == measure::kMidHip)) {
      const bool sh = row == measure::kMidShoulder;
      kpm_[k][0] = sh ? model::kLeftShoulder : model::kLeftHip;
      kpm_[k][1] = sh ? model::kRightShoulder : model::kRightHip;
      kpw_[k][0] = kpw_[k][1] = 0.5;
      kpn_[k] = 2;
    } else if (kind == 1 && (side == 0 || side == 1) && row >= 0 && row < model::kNumHandKp) {
      kpm_[k][0] = model::hand_kp(model::Side(side)) + row, kpw_[k][0] = 1, kpn_[k] = 1;
    } else if (kind == 2 && row >= 0 && row < model::kNumFaceKp) {
      kpm_[k][0] = model::kKpFace + row, kpw_[k][0] = 1, kpn_[k] = 1;
    }
  }
  // Expression rows of the face vertices (the shaped rest mesh of a frame).
  expr_slot_.assign(V_, -1);
  for (int f = 0; f < model->num_expr_vertices(); ++f) expr_slot_[size_t(model->expr_vertices()[f])] = f;

  max_tex_ = (V_ + opt.vertex_stride - 1) / opt.vertex_stride;
  verts_.assign(3 * size_t(V_), 0.0);
  verts_tex_.assign(3 * size_t(V_), 0.0);
  need_.assign(size_t(opt.atlas_size) * opt.atlas_size, 0);
  shaped_.assign(3 * size_t(V_), 0.0);
  vpx_.assign(2 * size_t(V_), 0.0);
  dest_.assign(2 * size_t(V_), 0.0);
  vis_.assign(V_, 0);
  ok_.assign(V_, 0);
  tex_ids_.assign(max_tex_, 0);
  tex_dest_.assign(2 * size_t(max_tex_), 0.0);
  kp_.assign(3 * size_t(fit::kMaxKeypoints), 0.0);
  kjac_.assign(3 * size_t(fit::kMaxKeypoints) * kMaxFree, 0.0);
  pjac_.assign(3 * size_t(kMaxFree), 0.0);
  chunk_ok_.assign(size_t(kTexBlocks + 1), 1);
  tex_infl_.assign(size_t(max_tex_), TexInfluences());
  tex_cache_.assign(size_t(max_tex_), TexPoint());
  tex_cache_ok_ = tex_cache_hit_ = false;
  tex_part_.assign(size_t(kTexBlocks) * (size_t(kMaxFree) * kMaxFree + kMaxFree), 0.0);
  other_nz_.assign(kMaxFree, 0);
  other_cand_.assign(kMaxFree, 0);
  pmark_.assign(model::kNumJoints, 0);
  kmark_.assign(size_t(fit::kMaxKeypoints) * model::kNumJoints, 0);
  moments_.assign(size_t(kTexBlocks) * kMomentsPerJoint * model::kNumJoints, 0.0);
  partial_acc_.assign(size_t(kTexBlocks) * kPartialPerPair * model::kNumJoints * model::kNumJoints, 0.0);
  partial_touched_.assign(size_t(kTexBlocks) * model::kNumJoints * model::kNumJoints, 0);
  other_val_.assign(3 * size_t(kMaxFree), 0.0);
  {  // other_moments_: the point terms of every layout keypoint at most, and one keypoint's again
    size_t terms = 0, most = 0;
    for (int k = 0; k < layout.num_keypoints; ++k) {
      size_t n = 0;
      for (int q = 0; q < kpn_[k]; ++q) {
        const model::Term* t = nullptr;
        n += size_t(model->keypoint_joint_terms(kpm_[k][q], &t));
        n += size_t(model::kMaxInfluences) * model->keypoint_vertex_terms(kpm_[k][q], &t);
      }
      terms += n;
      most = std::max(most, n);
    }
    kp_terms_.assign(terms + most + 1, PointTerm{});
  }
  pool_ = pool;
  for (int k = 0; k < fit::kMaxKeypoints; ++k) kp_slot_[k] = -1;
  const int max_m = 2 * max_tex_ + 8 * model::kNumBodyJoints + 3 * layout.num_parts + 2 * layout.num_keypoints +
                    (opt_.w_theta_prior > 0 ? 3 * model::kNumJoints : 0);  // + the θ prior
  lm_.set_pool(pool);  // the envelope Cholesky's long trailing rows (the spine, root, t) partly on the pool
  return lm_.init(max_m, kMaxFree, /*dense_jacobian=*/false);  // Problem gives JᵀJ, Jᵀr (no m x n J: 13 MB)
}

void Tracker::mesh_view(const double* verts, render::MeshView* mv) const {
  mv->vertices = verts;
  mv->num_vertices = V_;
  mv->triangles = m_->triangles();
  mv->num_triangles = m_->num_triangles();
}

Status Tracker::refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                       const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                       TrackReport* report) {
  if (!m_) return Status::Error("track: refine before init");
  if (!psi_plus_out) return Status::Error("track: refine needs an output");
  for (const ImageU8* im : {&prev_frame, &frame})
    if (im->width() != cam_.width || im->height() != cam_.height || im->channels() != 3)
      return Status::Errorf("track: %s frame is %dx%dx%d, expected %dx%dx3 (the tracker's camera)",
                            im == &frame ? "current" : "previous", im->width(), im->height(), im->channels(),
                            cam_.width, cam_.height);
  TrackReport rep;
  render::MeshView mv, mv_tex;
  mesh_view(verts_.data(), &mv);
  mesh_view(verts_tex_.data(), &mv_tex);

  base_ = psi_stage2;
  std::memcpy(base_.phi, prev_psi_plus.phi, sizeof(base_.phi));  // φ_{i+1}^+ = φ_i^+

  // Eq. 3.12: T_i from I_i and M(Ψ_i^+): its z-buffer here (the texels themselves once the
  // synthetic image says which it reads, below); beside it, as a second task, the first round's
  // mesh M(Ψ_{i+1}), its raster and the texels its synthetic image reads (need_). Two fixed
  // tasks, each with its own evaluator and rasterizer.
  Clock::time_point t0 = Clock::now();
  std::fill(need_.begin(), need_.end(), uint8_t(0));
  std::fill(atlas_.valid.data(), atlas_.valid.data() + atlas_.valid.size(), uint8_t(0));
  atlas_.num_valid = 0;
  {
    Status st[2];
    auto task = [&](int k) {
      if (k == 0) {
        ev_tex_.vertices(prev_psi_plus, verts_tex_.data(), nullptr, 0, nullptr);
        render::RasterOptions zbuf = opt_.raster;
        zbuf.depth_only = true;  // T_i reads the z-buffer alone
        st[0] = raster_tex_.rasterize(cam_, mv_tex, zbuf);
      } else {
        ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);
        st[1] = raster_.rasterize(cam_, mv, opt_.raster);
        if (st[1].ok()) mapper_.mark_needed(raster_, need_.data());
      }
    };
    if (pool_) pool_->parallel_for(2, task);
    else for (int k = 0; k < 2; ++k) task(k);
    for (const Status& e : st) MTC_TRY(e);
  }
  ev_.joints(prev_psi_plus, &tj_[0][0], nullptr);
  for (int m = 0; m < model::kNumBodyJoints; ++m) prev_jz_[m] = tj_[m][2];
  std::memcpy(&prev_j_[0][0], &tj_[0][0], sizeof(prev_j_));
  rep.ms_texture = ms_between(t0, Clock::now());
  // Rest joints J(φ) and the shaped rest mesh (φ, σ fixed during the LM).
  ev_.joints(base_, &tj_[0][0], nullptr);
  std::memcpy(&jrest_[0][0], ev_.rest_joints(), sizeof(jrest_));
  std::memcpy(&s2_j_[0][0], &tj_[0][0], sizeof(s2_j_));  // stage 2's joints J_m(Ψ_{i+1}), camera frame
  // The same blend ev_ made for M(Ψ_{i+1}) in the second task above (same operations on the same φ, σ).
  std::memcpy(shaped_.data(), ev_.blended_rest(), sizeof(double) * 3 * size_t(V_));

  // Observations: parts of F_POF (weights by group), face points of F^F, free hand joints.
  n_parts_ = n_face_ = n_kp_ = 0;
  bool hand_seen[2] = {false, false};
  if (obs) {
    const fit::Layout& L = layout_;
    auto slot_of = [&](int k) {
      if (kp_slot_[k] < 0) {
        kp_slot_[k] = n_kp_;
        kp_ids_[n_kp_++] = k;
      }
      return kp_slot_[k];
    };
    for (int p = 0; p < L.num_parts; ++p) {
      const fit::PartDef& pd = L.parts[p];
      double c = obs->dir_conf[p];
      double d[3] = {obs->dir[p][0], obs->dir[p][1], obs->dir[p][2]};
      if (obs->upper_body) {
        bool down = false;
        for (int i = 0; i < L.num_down_parts; ++i) down |= L.down_parts[i] == p;
        if (down) c = 1, d[0] = 0, d[1] = 1, d[2] = 0;  // Section 4.5
      }
      const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if (!(c >= opt_.min_confidence) || !(len > 1e-6) || kpn_[pd.parent_kp] == 0 || kpn_[pd.child_kp] == 0) continue;
      if (!opt_.free_hands && (pd.group == fit::Group::kHandL || pd.group == fit::Group::kHandR)) continue;
      part_a_[n_parts_] = slot_of(pd.parent_kp);
      part_b_[n_parts_] = slot_of(pd.child_kp);
      for (int k = 0; k < 3; ++k) part_dir_[n_parts_][k] = d[k] / len;
      part_w_[n_parts_] = std::sqrt(group_weight(pd.group, opt_) * c);
      if (pd.group == fit::Group::kHandL) hand_seen[0] = true;
      if (pd.group == fit::Group::kHandR) hand_seen[1] = true;
      ++n_parts_;
    }
    // F^F over the face keypoints, then (w_2d_body > 0 only) the body keypoints' 2D anchor.
    for (int pass = 0; pass < 2; ++pass) {
      const double w = pass == 0 ? opt_.w_face : opt_.w_2d_body;
      if (!(w > 0)) continue;
      for (int k = 0; k < L.num_keypoints; ++k) {
        const double c = obs->kp_conf[k];
        const fit::Group g = L.kp_group[k];
        const bool face = g == fit::Group::kFace;
        const bool body = g == fit::Group::kTorso || g == fit::Group::kLimb || g == fit::Group::kFoot;
        if ((pass == 0 ? !face : !body) || !(c >= opt_.min_confidence) || kpn_[k] == 0) continue;
        if (pass == 1 && obs->upper_body && L.meas_kind[k] == 0 && L.meas_row[k] >= model::kLeftKnee &&
            L.meas_row[k] < model::kNumBodyKp)
          continue;  // legs are not measured in upper-body footage (Section 4.5)
        if (!std::isfinite(obs->kp[k][0]) || !std::isfinite(obs->kp[k][1])) continue;
        face_slot_[n_face_] = slot_of(k);
        face_px_[n_face_][0] = obs->kp[k][0];
        face_px_[n_face_][1] = obs->kp[k][1];
        face_w_[n_face_] = std::sqrt(2.0 * w * c);
        ++n_face_;
        if (pass == 0) ++rep.face_points;
        else ++rep.body_points;
      }
    }
    for (int i = 0; i < n_kp_; ++i) kp_slot_[kp_ids_[i]] = -1;
  }
  rep.pof_parts = n_parts_;
  // Unknowns in post-order of the kinematic tree (every joint after its descendants, the root
  // and t last): a joint's θ only meets those of its ancestors and descendants in JᵀJ, so with this
  // order the envelope Cholesky of the LM touches little more than each subtree.
  n_free_joints_ = 0;
  for (int j = 0; j < model::kNumJoints; ++j) slot_[j] = -1;
  for (int q = 0; q < model::kNumJoints; ++q) {
    const int j = post_order_[q];
    const int hand = layout_.joint_is_hand[j];  // 0 body, 1 left, 2 right
    const bool free = j < model::kNumBodyJoints || (hand > 0 && hand_seen[hand - 1] && joint_can_free_[j]);
    if (!free) continue;
    slot_[j] = n_free_joints_;
    free_joint_[n_free_joints_++] = j;
  }
  rep.free_params = last_num_parameters();
  n_prior_ = opt_.w_theta_prior > 0 ? n_free_joints_ : 0;  // θ prior rows: every free joint (w_theta_prior)
  std::memcpy(&s2_theta_[0][0], &psi_stage2.theta[0][0], sizeof(s2_theta_));

  *psi_plus_out = base_;
  // Each round: synthetic image at the current estimate, flow, LM (round 1 is the paper's).
  for (int round = 0; round < opt_.rounds; ++round) {
    if (round > 0) base_ = *psi_plus_out;
    t0 = Clock::now();
    // Eq. 3.13: the synthetic image R(M(Ψ_{i+1}), T_i) over I_{i+1}, and its flow to I_{i+1}.
    int prev_bounds[4];  // round > 0: synth_ is round - 1's image, != frame only inside its raster's bounds
    raster_.covered_bounds(&prev_bounds[0], &prev_bounds[1], &prev_bounds[2], &prev_bounds[3]);
    if (round > 0) {  // round 0's mesh, raster and needed texels were made beside T_i's above
      ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);
      MTC_TRY(raster_.rasterize(cam_, mv, opt_.raster, pool_));
      mapper_.mark_needed(raster_, need_.data(), pool_);
    }
    const Clock::time_point te = Clock::now();
    MTC_TRY(mapper_.extract_needed(prev_frame, cam_, mv_tex, raster_tex_, need_.data(), &atlas_, opt_.raster));
    const Clock::time_point tr = Clock::now();
    rep.ms_texture += ms_between(te, tr);
    if (round == 0)
      MTC_TRY(mapper_.render(raster_, atlas_, &frame, &synth_, nullptr));
    else
      MTC_TRY(mapper_.render_again(raster_, atlas_, frame, prev_bounds, &synth_));
    Clock::time_point t1 = Clock::now();
    rep.ms_synth += ms_between(t0, te) + ms_between(tr, t1);
    std::memcpy(vpx_.data(), raster_.vertex_pixels(), sizeof(double) * 2 * size_t(V_));
    std::memcpy(vis_.data(), raster_.vertex_visible(), size_t(V_));
    rep.visible = 0;
    for (int n = 0; n < V_; ++n) rep.visible += vis_[n];
    const double fcpu0 = thread_cpu_ms(), fpcpu0 = process_cpu_ms();
    Status st = targets_.compute(synth_, frame, vpx_.data(), vis_.data(), V_, dest_.data(), ok_.data(), &rep.flow_kept,
                                 round == 0 && opt_.rounds > 1 && opt_.round1_half_resolution);
    if (!st.ok()) return st.prepend("track: flow of the synthetic image: ");
    rep.cpu_ms_flow += thread_cpu_ms() - fcpu0;
    rep.cpu_ms_flow_all += process_cpu_ms() - fpcpu0;
    t0 = Clock::now();
    rep.ms_flow += ms_between(t1, t0);
    if (targets_.last_downscale() == 2) ++rep.half_res_flows;

    n_tex_ = 0;
    for (int n = 0; n < V_; n += opt_.vertex_stride) {
      if (!ok_[n]) continue;
      tex_ids_[n_tex_] = n;
      tex_dest_[2 * n_tex_] = dest_[2 * size_t(n)];
      tex_dest_[2 * n_tex_ + 1] = dest_[2 * size_t(n) + 1];
      ++n_tex_;
    }
    rep.tex_vertices = n_tex_;
    prepare_tex_();  // (also when the round stops here: evaluate_last() follows tex_ids_)
    if (n_tex_ < opt_.min_tex_vertices) break;
    // Not in the paper: joints no F_tex vertex moves (fewer than min_joint_evidence with their
    // main skinning joint in the parent's subtree: a limb outside the frame, franck.mp4's arms
    // and legs) get F_Δz's smoothness in x, y, z (w_dxy_unseen) — freed on the weak POF / F_Δz
    // terms alone they swing far more than stage 2 (refine.h).
    int evidence[model::kNumJoints] = {};
    for (int i = 0; i < n_tex_; ++i) ++evidence[main_joint_[size_t(tex_ids_[i])]];
    for (int j = model::kNumJoints - 1; j > 0; --j) evidence[model::kJointParents[j]] += evidence[j];
    n_unseen_ = 0;
    if (opt_.w_dxy_unseen > 0)
      for (int m = 1; m < model::kNumBodyJoints; ++m)
        if (evidence[model::kJointParents[m]] < opt_.min_joint_evidence) unseen_[n_unseen_++] = m;
    rep.unseen_joints = n_unseen_;
    // Eq. 3.16, initialised from Ψ_{i+1} (first round) or the previous round.
    double x[kMaxFree];
    pack(base_, x);
    Problem problem(this);
    const double cpu0 = thread_cpu_ms();
    fit::LmOptions lm_opt = opt_.lm;  // round 1's own iteration budget (refine.h)
    if (round == 0 && opt_.round1_max_iterations > 0) lm_opt.max_iterations = opt_.round1_max_iterations;
    MTC_TRY(lm_.solve(problem, lm_opt, x, &rep.lm));
    rep.cpu_ms_lm += thread_cpu_ms() - cpu0;
    rep.lm_residual_evaluations += problem.res_evals;
    rep.lm_iterations += rep.lm.iterations;
    rep.ms_lm_eval += problem.ms_eval;
    rep.lm_evaluations += problem.evals;
    rep.ms_lm += ms_between(t0, Clock::now());
    if (rep.lm.termination == fit::LmTermination::kInvalidStart ||
        rep.lm.termination == fit::LmTermination::kNumericalFailure)
      break;
    for (int s = 0; s < n_free_joints_; ++s)
      for (int a = 0; a < 3; ++a) psi_plus_out->theta[free_joint_[s]][a] = x[3 * s + a];
    for (int a = 0; a < 3; ++a) psi_plus_out->t[a] = x[3 * n_free_joints_ + a];
    rep.refined = true;
  }
  if (report) *report = rep;
  return Status::Ok();
}

}  // namespace track
}  // namespace mtc
