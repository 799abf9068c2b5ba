// model/evaluator.cpp — the allocation-free evaluator M(Ψ) of the body model: forward
// kinematics, posed joints, keypoints, skinned vertices and their Jacobians (body_model.h gives
// the frames, the posing equations and the Jacobian layout).
#include <cmath>
#include <cstring>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/rotation.h"
#include "model/body_model.h"

namespace mtc {
namespace model {

namespace {
constexpr int kMaxDepth = 16;
const double kC[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // model -> camera axes
}  // namespace

Status Evaluator::init(const BodyModel* model) {
  if (!model || model->num_vertices() == 0) return Status::Error("Evaluator::init: no model loaded");
  m_ = model;
  P_ = model->num_params();
  const int S = model->num_shape();
  jr_.assign(kNumJoints * 3, 0);
  djr_ = model->joints_dphi_;
  rl_.assign(kNumJoints * 9, 0);
  rg_.assign(kNumJoints * 9, 0);
  tj_.assign(kNumJoints * 3, 0);
  omega_.assign(kNumJoints * 9, 0);
  dtj_dphi_.assign(size_t(kNumJoints) * 3 * (S > 0 ? S : 1), 0);
  gphi_.assign(size_t(kNumJoints) * 3 * (S > 0 ? S : 1), 0);
  bj_.assign(kNumJoints * 3, 0);
  shaped_.assign(size_t(model->num_vertices()) * 3, 0);
  shaped_ok_ = false;
  acc_w_.assign(kNumJoints, 0);
  acc_y_.assign(kNumJoints * 3, 0);
  touched_.assign(kNumJoints, 0);
  anc_.assign(kNumJoints * kMaxDepth, -1);
  nanc_.assign(kNumJoints, 0);
  for (int j = 0; j < kNumJoints; ++j) {
    int n = 0;
    for (int a = j; a >= 0; a = kJointParents[a]) {
      if (n >= kMaxDepth) return Status::Error("Evaluator::init: skeleton deeper than kMaxDepth");
      anc_[j * kMaxDepth + n++] = a;
    }
    nanc_[j] = n;
  }
  return Status::Ok();
}

// Forward kinematics (see the header): rest joints J(φ), local/global rotations, joint positions,
// and for Jacobians the world rotation axes ω_{j,a} and dT_j/dφ.
void Evaluator::forward_(const Params& p, bool want_jac) {
  const int S = m_->num_shape();
  const double* J0 = m_->joints0_.data();
  for (int i = 0; i < kNumJoints * 3; ++i) {
    double v = J0[i];
    const double* d = djr_.data() + size_t(i) * S;
    for (int k = 0; k < S; ++k) v += d[k] * p.phi[k];
    jr_[i] = v;
  }
  double Jl[9];
  for (int j = 0; j < kNumJoints; ++j) {
    double* R = &rl_[9 * j];
    rodrigues(p.theta[j], R, want_jac ? Jl : nullptr);
    const int par = kJointParents[j];
    const double* Rp = par < 0 ? kC : &rg_[9 * par];
    mat_mul(Rp, R, &rg_[9 * j]);
    if (par < 0) {
      for (int a = 0; a < 3; ++a) tj_[a] = p.t[a];
    } else {
      double off[3], r[3];
      for (int a = 0; a < 3; ++a) off[a] = jr_[3 * j + a] - jr_[3 * par + a];
      mat_vec(Rp, off, r);
      for (int a = 0; a < 3; ++a) tj_[3 * j + a] = tj_[3 * par + a] + r[a];
    }
    if (want_jac) {
      // ω_{j,a} = Rp · Jl e_a, stored as omega_[9j + 3a + i].
      double RJ[9];
      mat_mul(Rp, Jl, RJ);
      for (int a = 0; a < 3; ++a)
        for (int i = 0; i < 3; ++i) omega_[9 * j + 3 * a + i] = RJ[3 * i + a];
      // dT_j/dφ = dT_p/dφ + Rp (dJ_j − dJ_p)   (Eq.: T_j = T_p + Rp (J_j − J_p))
      double* D = &dtj_dphi_[size_t(j) * 3 * S];
      if (par < 0) {
        for (int q = 0; q < 3 * S; ++q) D[q] = 0;
      } else {
        const double* Dp = &dtj_dphi_[size_t(par) * 3 * S];
        for (int k = 0; k < S; ++k) {
          double dj[3];
          for (int a = 0; a < 3; ++a) dj[a] = djr_[(3 * j + a) * S + k] - djr_[(3 * par + a) * S + k];
          double r[3];
          mat_vec(Rp, dj, r);
          for (int a = 0; a < 3; ++a) D[a * S + k] = Dp[a * S + k] + r[a];
        }
      }
    }
  }
  // b_j = T_j − Rg_j J_j (so a skinned point is Σ w (Rg x + b)); G^φ_j = dT_j/dφ − Rg_j dJ_j/dφ.
  for (int j = 0; j < kNumJoints; ++j) {
    double r[3];
    mat_vec(&rg_[9 * j], &jr_[3 * j], r);
    for (int a = 0; a < 3; ++a) bj_[3 * j + a] = tj_[3 * j + a] - r[a];
    if (want_jac) {
      const double* Rg = &rg_[9 * j];
      double* G = &gphi_[size_t(j) * 3 * S];
      const double* D = &dtj_dphi_[size_t(j) * 3 * S];
      for (int k = 0; k < S; ++k)
        for (int a = 0; a < 3; ++a) {
          double s = D[a * S + k];
          for (int b = 0; b < 3; ++b) s -= Rg[3 * a + b] * djr_[(3 * j + b) * S + k];
          G[a * S + k] = s;
        }
    }
  }
}

// Adds WEIGHT × (posed joint j) to OUT and its Jacobian rows (3 x P) to JAC.
void Evaluator::add_joint_(int j, double weight, double* out, double* jac) const {
  for (int a = 0; a < 3; ++a) out[a] += weight * tj_[3 * j + a];
  if (!jac) return;
  const int S = m_->num_shape();
  // θ of strict ancestors k: ω_{k,a} × (T_j − T_k)   (T_j does not depend on θ_j)
  for (int n = 1; n < nanc_[j]; ++n) {
    const int k = anc_[j * kMaxDepth + n];
    double u[3];
    for (int a = 0; a < 3; ++a) u[a] = tj_[3 * j + a] - tj_[3 * k + a];
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(&omega_[9 * k + 3 * a], u, c);
      for (int i = 0; i < 3; ++i) jac[i * P_ + 3 * k + a] += weight * c[i];
    }
  }
  const double* D = &dtj_dphi_[size_t(j) * 3 * S];
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < S; ++k) jac[i * P_ + kNumDof + k] += weight * D[i * S + k];
    jac[i * P_ + m_->col_t(i)] += weight;
  }
}

// Adds WEIGHT × (posed vertex v) to OUT and its Jacobian rows to JAC.
void Evaluator::add_vertex_(const Params& p, int v, double weight, double* out, double* jac) {
  const int V = m_->num_vertices(), S = m_->num_shape(), E = m_->num_expr();
  const float* sb = m_->shape_.data();
  const float* eb = m_->expr_.data();
  const int F = m_->num_expr_vertices();
  const int slot = m_->expr_slot_[v];
  double x[3];
  for (int a = 0; a < 3; ++a) {
    double s = m_->rest_[3 * v + a];
    for (int k = 0; k < S; ++k) s += p.phi[k] * sb[(size_t(k) * V + v) * 3 + a];
    if (slot >= 0)
      for (int k = 0; k < E; ++k) s += p.sigma[k] * eb[(size_t(k) * F + slot) * 3 + a];
    x[a] = s;
  }
  const int32_t* js = &m_->skin_j_[kMaxInfluences * v];
  const double* ws = &m_->skin_wd_[kMaxInfluences * v];
  double Mv[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  int ntouch = 0;
  for (int q = 0; q < kMaxInfluences; ++q) {
    const double w = ws[q];
    if (w == 0) continue;
    const int j = js[q];
    const double* Rg = &rg_[9 * j];
    double y[3];
    mat_vec(Rg, x, y);
    for (int a = 0; a < 3; ++a) y[a] += bj_[3 * j + a];  // y_j = Rg_j (x − J_j) + T_j
    for (int a = 0; a < 3; ++a) out[a] += weight * w * y[a];
    if (!jac) continue;
    for (int i = 0; i < 9; ++i) Mv[i] += w * Rg[i];
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j * kMaxDepth + n];
      if (!touched_[k]) {
        touched_[k] = 1;
        touch_list_[ntouch++] = k;
        acc_w_[k] = 0;
        acc_y_[3 * k] = acc_y_[3 * k + 1] = acc_y_[3 * k + 2] = 0;
      }
      acc_w_[k] += w;
      for (int a = 0; a < 3; ++a) acc_y_[3 * k + a] += w * y[a];
    }
    // φ through the joints: Σ w G^φ_j
    const double* G = &gphi_[size_t(j) * 3 * S];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < S; ++k) jac[i * P_ + kNumDof + k] += weight * w * G[i * S + k];
  }
  if (!jac) return;
  // θ_k: ω_{k,a} × (Σ_{i below k} w_i y_i − (Σ w_i) T_k)
  for (int n = 0; n < ntouch; ++n) {
    const int k = touch_list_[n];
    touched_[k] = 0;
    double u[3];
    for (int a = 0; a < 3; ++a) u[a] = acc_y_[3 * k + a] - acc_w_[k] * tj_[3 * k + a];
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(&omega_[9 * k + 3 * a], u, c);
      for (int i = 0; i < 3; ++i) jac[i * P_ + 3 * k + a] += weight * c[i];
    }
  }
  // φ through the vertex: Mv S_k(v); σ: Mv E_k(v); t: identity.
  for (int k = 0; k < S; ++k) {
    const float* s = sb + (size_t(k) * V + v) * 3;
    for (int i = 0; i < 3; ++i)
      jac[i * P_ + kNumDof + k] += weight * (Mv[3 * i] * s[0] + Mv[3 * i + 1] * s[1] + Mv[3 * i + 2] * s[2]);
  }
  if (slot >= 0)
    for (int k = 0; k < E; ++k) {
      const float* e = eb + (size_t(k) * F + slot) * 3;
      for (int i = 0; i < 3; ++i)
        jac[i * P_ + kNumDof + S + k] += weight * (Mv[3 * i] * e[0] + Mv[3 * i + 1] * e[1] + Mv[3 * i + 2] * e[2]);
    }
  for (int i = 0; i < 3; ++i) jac[i * P_ + m_->col_t(i)] += weight;
}

void Evaluator::joints(const Params& p, double* out, double* jac) {
  forward_(p, jac != nullptr);
  if (jac) std::memset(jac, 0, sizeof(double) * size_t(3 * kNumJoints) * P_);
  for (int j = 0; j < kNumJoints; ++j) {
    out[3 * j] = out[3 * j + 1] = out[3 * j + 2] = 0;
    add_joint_(j, 1.0, out + 3 * j, jac ? jac + size_t(3 * j) * P_ : nullptr);
  }
}

void Evaluator::keypoints(const Params& p, const int* ids, int n, double* out, double* jac) {
  forward_(p, jac != nullptr);
  if (jac) std::memset(jac, 0, sizeof(double) * size_t(3 * n) * P_);
  for (int q = 0; q < n; ++q) {
    double* o = out + 3 * q;
    double* jr = jac ? jac + size_t(3 * q) * P_ : nullptr;
    o[0] = o[1] = o[2] = 0;
    const int k = ids[q];
    if (k < 0 || k >= kNumKeypoints) continue;  // caller bug: reported as the origin
    const Term* t = nullptr;
    const int nj = m_->keypoint_joint_terms(k, &t);
    for (int i = 0; i < nj; ++i) add_joint_(t[i].index, t[i].weight, o, jr);
    const int nv = m_->keypoint_vertex_terms(k, &t);
    for (int i = 0; i < nv; ++i) add_vertex_(p, t[i].index, t[i].weight, o, jr);
  }
}

namespace {
// Linear blend skinning of the N-influence vertices ORDER[0..n) (BodyModel::skin_order_):
// x' = M x + b with M = Σ_q w_q Rg_{j_q} and b = Σ_q w_q b_{j_q} summed over the vertex's non-zero
// weights in increasing q from +0 — the operations, in the order, of a loop over every q that skips
// w == 0 — then x'_a = ((M_a0 x_0 + M_a1 x_1) + M_a2 x_2) + b_a.
template <int N>
void skin_group(const int32_t* order, int n, const uint8_t* qs, const int32_t* js, const double* ws, const double* rg,
                const double* bj, const double* x, double* out) {
  // With SSE2 (every x86-64) two of these sums per instruction, each lane one scalar sum (so every
  // rounding is the scalar one): rows 0 and 1 of M column by column (c0 = (M_00, M_10), c1, c2) with
  // (b_0, b_1); row 2 as (M_20, M_21) and (M_22, b_2).
  for (int i = 0; i < n; ++i) {
    const int v = order[i];
    const int code = qs[v];
#if !defined(__SSE2__)
    double M[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0};
    for (int k = 0; k < N; ++k) {
      const int q = kMaxInfluences * v + ((code >> (2 * k)) & 3);
      const double w = ws[q];
      const double* R = rg + 9 * js[q];
      const double* B = bj + 3 * js[q];
      for (int e = 0; e < 9; ++e) M[e] += w * R[e];
      for (int a = 0; a < 3; ++a) b[a] += w * B[a];
    }
    const double* xv = x + 3 * size_t(v);
    for (int a = 0; a < 3; ++a) out[3 * size_t(v) + a] = M[3 * a] * xv[0] + M[3 * a + 1] * xv[1] + M[3 * a + 2] * xv[2] + b[a];
#else
    __m128d c0 = _mm_setzero_pd(), c1 = c0, c2 = c0, b01 = c0, r2 = c0, m22b2 = c0;
    for (int k = 0; k < N; ++k) {
      const int q = kMaxInfluences * v + ((code >> (2 * k)) & 3);
      const __m128d w = _mm_set1_pd(ws[q]);
      const double* R = rg + 9 * js[q];
      const double* B = bj + 3 * js[q];
      c0 = _mm_add_pd(c0, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 0), R + 3)));
      c1 = _mm_add_pd(c1, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 1), R + 4)));
      c2 = _mm_add_pd(c2, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 2), R + 5)));
      b01 = _mm_add_pd(b01, _mm_mul_pd(w, _mm_loadu_pd(B)));
      r2 = _mm_add_pd(r2, _mm_mul_pd(w, _mm_loadu_pd(R + 6)));
      m22b2 = _mm_add_pd(m22b2, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 8), B + 2)));
    }
    const double* xv = x + 3 * size_t(v);
    double* o = out + 3 * size_t(v);
    // Rows 0, 1: ((M_a0 x_0 + M_a1 x_1) + M_a2 x_2) + b_a in both lanes at once.
    const __m128d x0 = _mm_set1_pd(xv[0]), x1 = _mm_set1_pd(xv[1]), x2 = _mm_set1_pd(xv[2]);
    __m128d o01 = _mm_add_pd(_mm_mul_pd(c0, x0), _mm_mul_pd(c1, x1));
    o01 = _mm_add_pd(_mm_add_pd(o01, _mm_mul_pd(c2, x2)), b01);
    _mm_storeu_pd(o, o01);
    double m2[2], mb[2];
    _mm_storeu_pd(m2, r2);
    _mm_storeu_pd(mb, m22b2);
    o[2] = m2[0] * xv[0] + m2[1] * xv[1] + mb[0] * xv[2] + mb[1];
#endif
  }
}
static_assert(kMaxInfluences == 4, "Evaluator::vertices calls skin_group<0..4>");
}  // namespace

void Evaluator::vertices(const Params& p, double* out, const int* jac_ids, int n_jac, double* jac) {
  forward_(p, jac != nullptr && n_jac > 0);
  if (out) {
    const int V = m_->num_vertices(), S = m_->num_shape(), E = m_->num_expr(), F = m_->num_expr_vertices();
    // Blend shapes (Σ φ_k S_k, Σ σ_k E_k) into the rest mesh, then skin: x' = Σ w (Rg x + b).
    double* x = shaped_.data();
    const bool same_shape = shaped_ok_ && std::memcmp(shaped_phi_, p.phi, sizeof(double) * size_t(S)) == 0 &&
                            std::memcmp(shaped_sigma_, p.sigma, sizeof(double) * size_t(E)) == 0;
    if (!same_shape) {  // else shaped_ already holds this blend (the same operations on the same φ, σ)
      const float* rest = m_->rest_.data();
      for (int i = 0; i < 3 * V; ++i) x[i] = rest[i];
      for (int k = 0; k < S; ++k) {
        const double c = p.phi[k];
        if (c == 0) continue;
        const float* s = m_->shape_.data() + size_t(k) * 3 * V;
        for (int i = 0; i < 3 * V; ++i) x[i] += c * s[i];
      }
      for (int k = 0; k < E; ++k) {
        const double c = p.sigma[k];
        if (c == 0) continue;
        const float* e = m_->expr_.data() + size_t(k) * 3 * F;
        const int32_t* fv = m_->expr_v_.data();
        for (int f = 0; f < F; ++f)
          for (int a = 0; a < 3; ++a) x[3 * fv[f] + a] += c * e[3 * f + a];
      }
      std::memcpy(shaped_phi_, p.phi, sizeof(double) * size_t(S));
      std::memcpy(shaped_sigma_, p.sigma, sizeof(double) * size_t(E));
      shaped_ok_ = true;
    }
    const int32_t* js = m_->skin_j_.data();
    const double* ws = m_->skin_wd_.data();
    const int32_t* order = m_->skin_order_.data();
    const uint8_t* qs = m_->skin_q_.data();
    const int* g = m_->skin_group_;
    skin_group<0>(order + g[0], g[1] - g[0], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<1>(order + g[1], g[2] - g[1], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<2>(order + g[2], g[3] - g[2], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<3>(order + g[3], g[4] - g[3], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<4>(order + g[4], g[5] - g[4], qs, js, ws, rg_.data(), bj_.data(), x, out);
  }
  if (jac && n_jac > 0) {
    std::memset(jac, 0, sizeof(double) * size_t(3 * n_jac) * P_);
    for (int q = 0; q < n_jac; ++q) {
      double o[3] = {0, 0, 0};
      const int v = jac_ids[q];
      if (v < 0 || v >= m_->num_vertices()) continue;
      add_vertex_(p, v, 1.0, o, jac + size_t(3 * q) * P_);
    }
  }
}

}  // namespace model
}  // namespace mtc
