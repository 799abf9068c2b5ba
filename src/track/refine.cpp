// track/refine.cpp — stage 3 refinement (paper Sec. 3.4, Eqs. 3.12–3.16); see refine.h.
#include "track/refine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "core/rotation.h"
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
double group_weight(fit::Group g, const TrackOptions& o) {
  return (g == fit::Group::kHandL || g == fit::Group::kHandR) ? o.w_pof_hand : o.w_pof_body;
}
}  // namespace

TrackOptions::TrackOptions() {
  lm.max_iterations = 15;
  // Flow at full resolution with a 7 px Gaussian window (not OpenCV's 15 px box at half
  // resolution): on the synthetic check (track_eval --mode oracle) the person's flow over a
  // static background is pulled towards zero by the background inside the window — the flow
  // destinations recovered 4.1 -> 3.1 px of stage 2's median vertex error at half resolution,
  // 4.0 -> 1.6 px at full resolution with 2 rounds (docs/track.md).
  flow.downscale = 1;
  flow.params.winsize = 7;
  flow.params.gaussian_window = true;
  lm.function_tolerance = 1e-6;  // 1e-3: 1.7 fewer iterations, same synthetic accuracy, but franck.mp4 got jerkier
  lm.parameter_tolerance = 1e-8;
  lm.gradient_tolerance = 1e-10;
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
  double ms_eval = 0;
  int evals = 0;

 private:
  Tracker* t_;
};

int Tracker::last_num_residuals() const {
  return 2 * n_tex_ + model::kNumBodyJoints + (opt_.w_dz_rel > 0 ? model::kNumBodyJoints - 1 : 0) +
         (opt_.w_stage2 > 0 ? 3 * model::kNumBodyJoints : 0) + 3 * n_unseen_ + 3 * n_parts_ + 2 * n_face_;
}

void Tracker::pack(const model::Params& p, double* x) const {
  for (int s = 0; s < n_free_joints_; ++s)
    for (int a = 0; a < 3; ++a) x[3 * s + a] = p.theta[free_joint_[s]][a];
  for (int a = 0; a < 3; ++a) x[3 * n_free_joints_ + a] = p.t[a];
}

// Forward kinematics of cur_ = base_ with x; same recursion as model::Evaluator (Rg_j = Rg_p R(θ_j),
// T_j = T_p + Rg_p (J_j − J_p), root: Rg_0 = C R(θ_0), T_0 = t), plus ω of the free joints.
void Tracker::forward_(const double* x, bool want_jac) {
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

// WEIGHT × posed vertex v (LBS: Σ_q w_q (Rg_j (x − J_j) + T_j)) into X; its free-column
// Jacobian into dX (3 rows of stride nf) when non-null.
void Tracker::add_vertex_(int v, double weight, double* X, double* dX) const {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  const int32_t* js = m_->skin_joints() + model::kMaxInfluences * size_t(v);
  const float* ws = m_->skin_weights() + model::kMaxInfluences * size_t(v);
  const double* x = &shaped_[3 * size_t(v)];
  double wsum = 0;
  for (int q = 0; q < model::kMaxInfluences; ++q) wsum += ws[q];
  for (int q = 0; q < model::kMaxInfluences; ++q) {
    if (ws[q] == 0) continue;
    const int j = js[q];
    const double w = weight * double(ws[q]) / wsum;
    double d[3], y[3];
    for (int a = 0; a < 3; ++a) d[a] = x[a] - jrest_[j][a];
    mat_vec(rg_[j], d, y);
    for (int a = 0; a < 3; ++a) y[a] += tj_[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!dX) continue;
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j][n];
      const int s = slot_[k];
      if (s < 0) continue;
      const double e[3] = {y[0] - tj_[k][0], y[1] - tj_[k][1], y[2] - tj_[k][2]};
      for (int a = 0; a < 3; ++a) {
        double c[3];
        cross(omega_[k][a], e, c);
        for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += w * c[i];
      }
    }
    for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += w;
  }
}

// WEIGHT × posed joint m into X, Jacobian into dX (ω_k × (T_m − T_k) for the ancestors k).
void Tracker::add_joint_(int m, double weight, double* X, double* dX) const {
  const int nf = last_num_parameters(), tc = 3 * n_free_joints_;
  for (int a = 0; a < 3; ++a) X[a] += weight * tj_[m][a];
  if (!dX) return;
  for (int n = 1; n < nanc_[m]; ++n) {
    const int k = anc_[m][n];
    const int s = slot_[k];
    if (s < 0) continue;
    const double e[3] = {tj_[m][0] - tj_[k][0], tj_[m][1] - tj_[k][1], tj_[m][2] - tj_[k][2]};
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(omega_[k][a], e, c);
      for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += weight * c[i];
    }
  }
  for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += weight;
}

// Posed vertex v into X and its Jacobian in sparse form: for the NS touched free joints SLOTS[k],
// D[k][a][i] = dX_i / dθ_{slot,a}; dX/dt = I (skinning weights sum to 1). Same maths as add_vertex_.
int Tracker::vertex_sparse_(int v, double* X, int* slots, double (*D)[3][3], bool jac) const {
  const int32_t* js = m_->skin_joints() + model::kMaxInfluences * size_t(v);
  const float* ws = m_->skin_weights() + model::kMaxInfluences * size_t(v);
  const double* x = &shaped_[3 * size_t(v)];
  double wsum = 0;
  for (int q = 0; q < model::kMaxInfluences; ++q) wsum += ws[q];
  int ns = 0;
  X[0] = X[1] = X[2] = 0;
  for (int q = 0; q < model::kMaxInfluences; ++q) {
    if (ws[q] == 0) continue;
    const int j = js[q];
    const double w = double(ws[q]) / wsum;
    double d[3], y[3];
    for (int a = 0; a < 3; ++a) d[a] = x[a] - jrest_[j][a];
    mat_vec(rg_[j], d, y);
    for (int a = 0; a < 3; ++a) y[a] += tj_[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!jac) continue;
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j][n];
      const int s = slot_[k];
      if (s < 0) continue;
      int t = 0;
      while (t < ns && slots[t] != s) ++t;
      if (t == ns) {
        slots[ns++] = s;
        for (int a = 0; a < 3; ++a) D[t][a][0] = D[t][a][1] = D[t][a][2] = 0;
      }
      const double e[3] = {y[0] - tj_[k][0], y[1] - tj_[k][1], y[2] - tj_[k][2]};
      for (int a = 0; a < 3; ++a) {
        double c[3];
        cross(omega_[k][a], e, c);
        for (int i = 0; i < 3; ++i) D[t][a][i] += w * c[i];
      }
    }
  }
  return ns;
}

// Eq. 3.14 rows of the F_tex vertices [i0, i1): r = sqrt(2 w_tex stride) g (Π(v_n^+) − v'_n), rows
// 2i, 2i+1 of R and J (J may be null). False when a vertex is behind the camera.
bool Tracker::tex_rows_(int i0, int i1, double* r, double* J) const {
  const int nf = last_num_parameters();
  const double s_tex = std::sqrt(2.0 * opt_.w_tex * opt_.vertex_stride);
  int slots[model::kNumJoints];
  double D[model::kNumJoints][3][3];
  for (int i = i0; i < i1; ++i) {
    const int row = 2 * i;
    double X[3];
    const int ns = vertex_sparse_(tex_ids_[i], X, slots, D, J != nullptr);
    if (!(X[2] > opt_.raster.near_z)) return false;
    double uv[2];
    cam_.project(X, uv);
    // Robust F_tex: ρ(s) = c² log(1 + s / c²) of s = |Π(v) − v'|² (Cauchy, scale c =
    // tex_robust_px; 0 = the paper's plain squares). Residual pair r̃ = g(s) e with g = sqrt(ρ(s)/s),
    // so |r̃|² = ρ(s); exact Jacobian dr̃ = g de + 2 g'(s) e (eᵀ de).
    const double e0 = uv[0] - tex_dest_[2 * i], e1 = uv[1] - tex_dest_[2 * i + 1];
    double g = 1, dg = 0;
    if (opt_.tex_robust_px > 0) {
      const double c2 = opt_.tex_robust_px * opt_.tex_robust_px, sq = e0 * e0 + e1 * e1;
      if (sq > 1e-12) {
        const double rho = c2 * std::log1p(sq / c2), drho = 1 / (1 + sq / c2);
        g = std::sqrt(rho / sq);
        dg = (drho / sq - rho / (sq * sq)) / (2 * g);  // d/ds sqrt(ρ/s)
      } else {
        g = 1, dg = -1 / (4 * c2);  // series: ρ/s ≈ 1 − s/(2c²)
      }
    }
    r[row] = s_tex * g * e0;
    r[row + 1] = s_tex * g * e1;
    if (!J) continue;
    double P[6];
    cam_.project_jacobian(X, P);  // [du/dX du/dY du/dZ; dv/dX dv/dY dv/dZ]
    double* J0 = J + size_t(row) * nf;
    double* J1 = J0 + nf;
    std::memset(J0, 0, sizeof(double) * 2 * size_t(nf));
    const double a00 = s_tex * (g + 2 * dg * e0 * e0), a01 = s_tex * 2 * dg * e0 * e1;
    const double a11 = s_tex * (g + 2 * dg * e1 * e1);
    for (int k = 0; k < ns; ++k)
      for (int a = 0; a < 3; ++a) {
        const double* d = D[k][a];
        const double du = P[0] * d[0] + P[1] * d[1] + P[2] * d[2];
        const double dv = P[3] * d[0] + P[4] * d[1] + P[5] * d[2];
        J0[3 * slots[k] + a] = a00 * du + a01 * dv;
        J1[3 * slots[k] + a] = a01 * du + a11 * dv;
      }
    const int tc = 3 * n_free_joints_;
    for (int a = 0; a < 3; ++a) {  // dX/dt = I
      const double du = P[a], dv = P[3 + a];
      J0[tc + a] = a00 * du + a01 * dv;
      J1[tc + a] = a01 * du + a11 * dv;
    }
  }
  return true;
}

bool Tracker::evaluate_last(const double* x, double* r, double* J) {
  const bool want = J != nullptr;
  forward_(x, want);
  const int nf = last_num_parameters();
  double* pj = pjac_.data();
  int row = 0;

  // Eq. 3.14 (tex_rows_), in fixed chunks of kTexChunk vertices over the pool: every row is
  // computed the same way whatever the thread count.
  {
    const int chunks = (n_tex_ + kTexChunk - 1) / kTexChunk;
    auto task = [&](int c) {
      const int i0 = c * kTexChunk, i1 = std::min(n_tex_, i0 + kTexChunk);
      chunk_ok_[c] = tex_rows_(i0, i1, r, J) ? 1 : 0;
    };
    if (pool_ && chunks > 1) pool_->parallel_for(chunks, task);
    else for (int c = 0; c < chunks; ++c) task(c);
    for (int c = 0; c < chunks; ++c)
      if (!chunk_ok_[c]) return false;
    row = 2 * n_tex_;
  }

  // Eq. 3.15: r = sqrt(2 w_Δz) (J_m^{+z} − J_m^z(i)), centimetres.
  const double s_dz = std::sqrt(2.0 * opt_.w_dz) * kCmPerM;
  for (int m = 0; m < model::kNumBodyJoints; ++m, ++row) {
    double X[3] = {0, 0, 0};
    if (want) std::memset(pj, 0, sizeof(double) * 3 * size_t(nf));
    add_joint_(m, 1.0, X, want ? pj : nullptr);
    r[row] = s_dz * (X[2] - prev_jz_[m]);
    if (!want) continue;
    double* Jr = J + size_t(row) * nf;
    for (int c = 0; c < nf; ++c) Jr[c] = s_dz * pj[2 * nf + c];
  }
  // Optional (not in the paper): r = sqrt(2 w_Δz,rel) ((J_m^z − J_0^z) − (same at i)), m = 1..21, cm.
  if (opt_.w_dz_rel > 0) {
    const double s_rel = std::sqrt(2.0 * opt_.w_dz_rel) * kCmPerM;
    for (int m = 1; m < model::kNumBodyJoints; ++m, ++row) {
      double X[3] = {0, 0, 0};
      if (want) std::memset(pj, 0, sizeof(double) * 3 * size_t(nf));
      add_joint_(m, 1.0, X, want ? pj : nullptr);
      add_joint_(0, -1.0, X, want ? pj : nullptr);
      r[row] = s_rel * (X[2] - (prev_jz_[m] - prev_jz_[0]));
      if (!want) continue;
      double* Jr = J + size_t(row) * nf;
      for (int c = 0; c < nf; ++c) Jr[c] = s_rel * pj[2 * nf + c];
    }
  }

  // Optional (not in the paper): r = sqrt(2 w_s2) (J_m^+ − J_m(Ψ_{i+1})), m = 0..21, x y z, cm.
  if (opt_.w_stage2 > 0) {
    const double s_s2 = std::sqrt(2.0 * opt_.w_stage2) * kCmPerM;
    for (int m = 0; m < model::kNumBodyJoints; ++m, row += 3) {
      double X[3] = {0, 0, 0};
      if (want) std::memset(pj, 0, sizeof(double) * 3 * size_t(nf));
      add_joint_(m, 1.0, X, want ? pj : nullptr);
      for (int a = 0; a < 3; ++a) r[row + a] = s_s2 * (X[a] - s2_j_[m][a]);
      if (!want) continue;
      for (int a = 0; a < 3; ++a) {
        double* Jr = J + size_t(row + a) * nf;
        for (int c = 0; c < nf; ++c) Jr[c] = s_s2 * pj[a * nf + c];
      }
    }
  }

  // Optional (not in the paper): F_Δz's smoothness extended to x, y for the joints no F_tex
  // vertex moves (outside the frame): r = sqrt(2 w) (J_m^{x,y} − J_m^{x,y}(i)), cm.
  if (n_unseen_ > 0) {
    const double s_u = std::sqrt(2.0 * opt_.w_dxy_unseen) * kCmPerM;
    for (int q = 0; q < n_unseen_; ++q, row += 3) {
      const int m = unseen_[q];
      double X[3] = {0, 0, 0};
      if (want) std::memset(pj, 0, sizeof(double) * 3 * size_t(nf));
      add_joint_(m, 1.0, X, want ? pj : nullptr);
      for (int a = 0; a < 3; ++a) r[row + a] = s_u * (X[a] - prev_j_[m][a]);
      if (!want) continue;
      for (int a = 0; a < 3; ++a) {
        double* Jr = J + size_t(row + a) * nf;
        for (int c = 0; c < nf; ++c) Jr[c] = s_u * pj[a * nf + c];
      }
    }
  }

  // Layout keypoints used by F_POF and F^F (model keypoint terms, model/body_model.h).
  if (n_kp_ > 0) {
    if (want) std::memset(kjac_.data(), 0, sizeof(double) * 3 * size_t(n_kp_) * nf);
    for (int s = 0; s < n_kp_; ++s) {
      double* X = &kp_[3 * size_t(s)];
      X[0] = X[1] = X[2] = 0;
      double* dX = want ? &kjac_[3 * size_t(s) * nf] : nullptr;
      const int k = kp_ids_[s];
      for (int q = 0; q < kpn_[k]; ++q) {
        const model::Term* terms = nullptr;
        const int nj = m_->keypoint_joint_terms(kpm_[k][q], &terms);
        for (int e = 0; e < nj; ++e) add_joint_(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX);
        const int nv = m_->keypoint_vertex_terms(kpm_[k][q], &terms);
        for (int e = 0; e < nv; ++e) add_vertex_(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX);
      }
    }
  }

  // Eq. 3.5 (and its hand versions) in 3.16: r = sqrt(w c) (P̃ − P̂), P̃ = d / |d|, d = K_n − K_m.
  for (int q = 0; q < n_parts_; ++q, row += 3) {
    const int a = part_a_[q], b = part_b_[q];
    double d[3], u[3];
    for (int k = 0; k < 3; ++k) d[k] = kp_[3 * b + k] - kp_[3 * a + k];
    const double L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(L > 1e-9)) return false;
    for (int k = 0; k < 3; ++k) u[k] = d[k] / L;
    const double w = part_w_[q];
    for (int k = 0; k < 3; ++k) r[row + k] = w * (u[k] - part_dir_[q][k]);
    if (!want) continue;
    double G[9];  // w dP̃/dd = w (I − u uᵀ) / |d|
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) G[3 * i + k] = w * ((i == k ? 1.0 : 0.0) - u[i] * u[k]) / L;
    const double* A = &kjac_[3 * size_t(a) * nf];
    const double* B = &kjac_[3 * size_t(b) * nf];
    for (int i = 0; i < 3; ++i) {
      double* Jr = J + size_t(row + i) * nf;
      for (int c = 0; c < nf; ++c) {
        double s = 0;
        for (int k = 0; k < 3; ++k) s += G[3 * i + k] * (B[k * nf + c] - A[k * nf + c]);
        Jr[c] = s;
      }
    }
  }

  // Eq. 3.9 inside 3.16 (F^F): r = sqrt(2 w_F c) (Π(K_f) − k̂_f), pixels; then the optional body
  // 2D anchor, same form with w_2d_body.
  for (int f = 0; f < n_face_; ++f, row += 2) {
    const int s = face_slot_[f];
    const double* X = &kp_[3 * size_t(s)];
    if (!(X[2] > opt_.raster.near_z)) return false;
    double uv[2];
    cam_.project(X, uv);
    const double w = face_w_[f];
    r[row] = w * (uv[0] - face_px_[f][0]);
    r[row + 1] = w * (uv[1] - face_px_[f][1]);
    if (!want) continue;
    double P[6];
    cam_.project_jacobian(X, P);
    const double* D = &kjac_[3 * size_t(s) * nf];
    double* J0 = J + size_t(row) * nf;
    double* J1 = J0 + nf;
    for (int c = 0; c < nf; ++c) {
      J0[c] = w * (P[0] * D[c] + P[1] * D[nf + c] + P[2] * D[2 * nf + c]);
      J1[c] = w * (P[3] * D[c] + P[4] * D[nf + c] + P[5] * D[2 * nf + c]);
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
  V_ = model->num_vertices();
  MTC_TRY(ev_.init(model));
  MTC_TRY(raster_.init(max_width, max_height, V_));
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
  MTC_TRY(targets_.init(max_width, max_height, V_, opt.flow, pool));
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
  chunk_ok_.assign(size_t(max_tex_ / kTexChunk + 1), 1);
  pool_ = pool;
  for (int k = 0; k < fit::kMaxKeypoints; ++k) kp_slot_[k] = -1;
  const int max_m = 2 * max_tex_ + 8 * model::kNumBodyJoints + 3 * layout.num_parts + 2 * layout.num_keypoints;
  return lm_.init(max_m, kMaxFree);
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
  render::MeshView mv;
  mesh_view(verts_.data(), &mv);

  // Eq. 3.12: T_i from I_i and M(Ψ_i^+).
  Clock::time_point t0 = Clock::now();
  ev_.vertices(prev_psi_plus, verts_.data(), nullptr, 0, nullptr);
  MTC_TRY(raster_.rasterize(cam_, mv, opt_.raster));
  MTC_TRY(mapper_.extract(prev_frame, cam_, mv, raster_, &atlas_, opt_.raster));
  ev_.joints(prev_psi_plus, &tj_[0][0], nullptr);
  for (int m = 0; m < model::kNumBodyJoints; ++m) prev_jz_[m] = tj_[m][2];
  std::memcpy(&prev_j_[0][0], &tj_[0][0], sizeof(prev_j_));
  rep.ms_texture = ms_between(t0, Clock::now());

  base_ = psi_stage2;
  std::memcpy(base_.phi, prev_psi_plus.phi, sizeof(base_.phi));  // φ_{i+1}^+ = φ_i^+
  // Rest joints J(φ) and the shaped rest mesh (φ, σ fixed during the LM).
  ev_.joints(base_, &tj_[0][0], nullptr);
  std::memcpy(&jrest_[0][0], ev_.rest_joints(), sizeof(jrest_));
  std::memcpy(&s2_j_[0][0], &tj_[0][0], sizeof(s2_j_));  // stage 2's joints J_m(Ψ_{i+1}), camera frame
  {
    const int S = m_->num_shape(), E = m_->num_expr(), F = m_->num_expr_vertices();
    const float* rest = m_->rest_vertices();
    for (size_t i = 0; i < 3 * size_t(V_); ++i) shaped_[i] = rest[i];
    for (int k = 0; k < S; ++k) {
      const double c = base_.phi[k];
      if (c == 0) continue;
      const float* s = m_->shape_basis() + size_t(k) * 3 * V_;
      for (size_t i = 0; i < 3 * size_t(V_); ++i) shaped_[i] += c * s[i];
    }
    for (int k = 0; k < E; ++k) {
      const double c = base_.sigma[k];
      if (c == 0) continue;
      const float* e = m_->expr_basis() + size_t(k) * 3 * F;
      const int32_t* fv = m_->expr_vertices();
      for (int f = 0; f < F; ++f)
        for (int a = 0; a < 3; ++a) shaped_[3 * size_t(fv[f]) + a] += c * e[3 * f + a];
    }
  }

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

  *psi_plus_out = base_;
  // Each round: synthetic image at the current estimate, flow, LM (round 1 is the paper's).
  for (int round = 0; round < opt_.rounds; ++round) {
    if (round > 0) base_ = *psi_plus_out;
    t0 = Clock::now();
    // Eq. 3.13: the synthetic image R(M(Ψ_{i+1}), T_i) over I_{i+1}, and its flow to I_{i+1}.
    ev_.vertices(base_, verts_.data(), nullptr, 0, nullptr);
    MTC_TRY(raster_.rasterize(cam_, mv, opt_.raster));
    MTC_TRY(mapper_.render(raster_, atlas_, &frame, &synth_, nullptr));
    Clock::time_point t1 = Clock::now();
    rep.ms_synth += ms_between(t0, t1);
    std::memcpy(vpx_.data(), raster_.vertex_pixels(), sizeof(double) * 2 * size_t(V_));
    std::memcpy(vis_.data(), raster_.vertex_visible(), size_t(V_));
    rep.visible = 0;
    for (int n = 0; n < V_; ++n) rep.visible += vis_[n];
    Status st = targets_.compute(synth_, frame, vpx_.data(), vis_.data(), V_, dest_.data(), ok_.data(), &rep.flow_kept);
    if (!st.ok()) return st.prepend("track: flow of the synthetic image: ");
    t0 = Clock::now();
    rep.ms_flow += ms_between(t1, t0);

    n_tex_ = 0;
    for (int n = 0; n < V_; n += opt_.vertex_stride) {
      if (!ok_[n]) continue;
      tex_ids_[n_tex_] = n;
      tex_dest_[2 * n_tex_] = dest_[2 * size_t(n)];
      tex_dest_[2 * n_tex_ + 1] = dest_[2 * size_t(n) + 1];
      ++n_tex_;
    }
    rep.tex_vertices = n_tex_;
    if (n_tex_ < opt_.min_tex_vertices) break;
    // Free joints of this round. Not in the paper: a body joint other than the root is free only
    // when at least min_joint_evidence F_tex vertices move with it (main skinning joint in its
    // subtree); others keep stage 2's θ — a limb outside the frame (franck.mp4's arms and legs)
    // has no flow to refine it, and freeing it lets it swing on the weak POF/F_Δz terms alone.
    int evidence[model::kNumJoints] = {};
    for (int i = 0; i < n_tex_; ++i) ++evidence[main_joint_[size_t(tex_ids_[i])]];
    for (int j = model::kNumJoints - 1; j > 0; --j) evidence[model::kJointParents[j]] += evidence[j];
    n_free_joints_ = 0;
    for (int j = 0; j < model::kNumJoints; ++j) {
      slot_[j] = -1;
      const int hand = layout_.joint_is_hand[j];  // 0 body, 1 left, 2 right
      bool free = j < model::kNumBodyJoints || (hand > 0 && hand_seen[hand - 1] && joint_can_free_[j]);
      if (opt_.w_dxy_unseen <= 0 && j > 0 && j < model::kNumBodyJoints && evidence[j] < opt_.min_joint_evidence)
        free = false;
      if (!free) continue;
      slot_[j] = n_free_joints_;
      free_joint_[n_free_joints_++] = j;
    }
    rep.free_params = last_num_parameters();
    n_unseen_ = 0;
    if (opt_.w_dxy_unseen > 0)
      for (int m = 1; m < model::kNumBodyJoints; ++m)
        if (evidence[model::kJointParents[m]] < opt_.min_joint_evidence) unseen_[n_unseen_++] = m;
    rep.unseen_joints = n_unseen_;
    // Eq. 3.16, initialised from Ψ_{i+1} (first round) or the previous round.
    double x[kMaxFree];
    pack(base_, x);
    Problem problem(this);
    MTC_TRY(lm_.solve(problem, opt_.lm, x, &rep.lm));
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
