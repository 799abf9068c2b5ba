// fit/fitter.cpp — see fitter.h for the objective, units and weights.
#include "fit/fitter.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "core/rotation.h"

namespace mtc {
namespace fit {

namespace {
// Residual rows of the largest stage (FitProblem::setup's m_): 2 per 2D keypoint (Eqs. 3.4,
// 3.7–3.9), 3 per POF part (Eq. 3.5), the body prior and both hand priors (Eq. 3.6), R_φ and R_σ
// (Eq. 3.10). FitProblem::init refuses a source whose layout or priors exceed these.
constexpr int kMaxBodyPriorDim = 3 * (model::kNumBodyJoints - 1);  // θ_1..θ_21
constexpr int kMaxHandPriorDim = 3 * model::kJointsPerHand;        // one hand's 20 joints
constexpr int kMaxRows = 2 * kMaxKeypoints + 3 * kMaxParts + kMaxBodyPriorDim + 2 * kMaxHandPriorDim +
                         model::kMaxShape + model::kMaxExpr + kMaxBodyPriorDim;  // + joint limits
const double kC[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // model frame -> camera frame (Y, Z flip)

bool stage_has_group(int stage, Group g) {
  if (stage == 0) return g == Group::kTorso;
  if (stage == 1) return g == Group::kTorso || g == Group::kLimb;
  return true;
}
bool is_leg_kp(const Layout& L, int k) {  // keypoints only the legs place (upper-body mode)
  for (int i = 1; i < L.num_down_parts; ++i) {
    const PartDef& p = L.parts[L.down_parts[i]];
    if (p.child_kp == k) return true;
  }
  return false;
}
}  // namespace

FitWeights FitWeights::matched_to_noise(double sigma_2d_crop_px, double sigma_deg) {
  FitWeights w;
  const double s2 = std::max(1e-3, sigma_2d_crop_px), sr = std::max(1e-3, sigma_deg * M_PI / 180);
  for (double& x : w.w2d) x = 1 / (2 * s2 * s2);
  w.pof_body = w.pof_hand = 2 / (sr * sr);
  w.prior_body = w.prior_hand = 0.5;
  w.phi = 0.5;
  return w;
}

FitWeights FitWeights::for_landmark_nets() {
  FitWeights w;
  w.pof_body = 500;
  w.prior_body = 20;
  w.gravity_torso = 5000;  // with a known gravity only (docs/fit.md "Gravity")
  w.gravity_legs = 100;
  return w;
}

FitOptions::FitOptions() {
  for (int s = 0; s < 3; ++s) {
    lm_stage[s].max_iterations = s < 2 ? 15 : 60;
    lm_stage[s].function_tolerance = 1e-6;
    lm_stage[s].parameter_tolerance = 1e-8;
    lm_stage[s].gradient_tolerance = 1e-8;
  }
  lm_warm = lm_stage[2];
  lm_warm.max_iterations = 15;
}

// The LM problem of one stage: active columns, residual blocks, and the source evaluation.
class FitProblem : public LmProblem {
 public:
  Status init(KeypointSource* src) {
    src_ = src;
    const Layout& L = src->layout();
    P_ = L.num_params();
    if (P_ > kMaxParams || L.num_keypoints > kMaxKeypoints || L.num_parts > kMaxParts)
      return Status::Errorf("fit: source layout %d params / %d keypoints / %d parts exceeds the "
                            "planned %d / %d / %d", P_, L.num_keypoints, L.num_parts, kMaxParams,
                            kMaxKeypoints, kMaxParts);
    if (L.num_shape > model::kMaxShape || L.num_expr > model::kMaxExpr)
      return Status::Errorf("fit: source layout has %d shape / %d expression coefficients, at most %d / %d",
                            L.num_shape, L.num_expr, model::kMaxShape, model::kMaxExpr);
    const int body_dim = src->body_prior().dim, hand_dim[2] = {src->hand_prior(0).dim, src->hand_prior(1).dim};
    if (body_dim > kMaxBodyPriorDim || hand_dim[0] > kMaxHandPriorDim || hand_dim[1] > kMaxHandPriorDim)
      return Status::Errorf("fit: source priors of %d (body) / %d, %d (hands) dofs exceed the planned %d / %d",
                            body_dim, hand_dim[0], hand_dim[1], kMaxBodyPriorDim, kMaxHandPriorDim);
    const LimitDef ld = src->body_limits();
    if (ld.dim > kMaxBodyPriorDim || ld.first_dof < 0 || ld.first_dof + ld.dim > 3 * L.num_joints)
      return Status::Errorf("fit: source joint limits on dofs [%d, %d) exceed the planned %d body dofs", ld.first_dof,
                            ld.first_dof + ld.dim, kMaxBodyPriorDim);
    jx_ = static_cast<double*>(std::malloc(sizeof(double) * 3 * kMaxKeypoints * size_t(P_)));
    if (!jx_) return Status::Error("fit: out of memory planning the keypoint Jacobian");
    return Status::Ok();
  }
  ~FitProblem() override { std::free(jx_); }

  // Selects the stage: which columns are free, which terms are on. psi_full is the point the
  // inactive parameters are held at (kept by reference).
  void setup(int stage, const FitFrame& f, const FitWeights& w, const PinholeCamera& cam,
             bool shape_free, double* psi_full) {
    const Layout& L = src_->layout();
    f_ = &f;
    w_ = &w;
    cam_ = &cam;
    psi_ = psi_full;
    n_ = 0;
    for (int j = 0; j < L.num_joints; ++j)
      if (L.joint_stage[j] >= 0 && L.joint_stage[j] <= stage)
        for (int c = 0; c < 3; ++c) cols_[n_++] = L.col_theta(j) + c;
    phi_on_ = shape_free && stage == 2 && L.num_shape > 0;
    if (phi_on_)
      for (int k = 0; k < L.num_shape; ++k) cols_[n_++] = L.col_phi(k);
    bool face_seen = false;
    for (int k = 0; k < L.num_keypoints; ++k)
      face_seen |= L.kp_group[k] == Group::kFace && f.kp_conf[k] >= w.min_confidence;
    n_expr_ = std::min(L.num_expr, L.num_expr_fit);
    sigma_on_ = stage == 2 && n_expr_ > 0 && face_seen;
    sig0_ = L.col_sigma(0);
    if (sigma_on_)
      for (int k = 0; k < n_expr_; ++k) cols_[n_++] = L.col_sigma(k);
    for (int c = 0; c < 3; ++c) cols_[n_++] = L.col_t() + c;
    std::fill(col_slot_, col_slot_ + P_, -1);
    for (int a = 0; a < n_; ++a) col_slot_[cols_[a]] = a;

    // 2D terms: seen keypoints of the stage's groups (legs dropped in upper-body mode; body
    // keypoints the face term duplicates dropped once the face is in the objective).
    n2d_ = 0;
    const bool face_term = stage == 2 && face_seen;
    for (int k = 0; k < L.num_keypoints; ++k) {
      if (f.kp_conf[k] < w.min_confidence || !stage_has_group(stage, L.kp_group[k])) continue;
      if (f.upper_body && is_leg_kp(L, k)) continue;
      if (face_term && L.kp_face_duplicate[k]) continue;
      kp2d_[n2d_++] = k;
    }
    // POF terms; in upper-body mode the torso and legs point down (Section 4.5).
    npart_ = 0;
    for (int p = 0; p < L.num_parts; ++p) {
      if (!stage_has_group(stage, L.parts[p].group)) continue;
      bool down = false;
      if (f.upper_body)
        for (int i = 0; i < L.num_down_parts; ++i) down |= L.down_parts[i] == p;
      if (!down && f.dir_conf[p] < w.min_confidence) continue;
      part_[npart_] = p;
      part_down_[npart_++] = down;
    }
    // Gravity prior: the torso (and, with its own weight, the legs) pulled towards the known
    // down direction of the world in the camera frame (FitFrame::gravity_down).
    // Those parts are the layout's down parts (the torso, the legs' upper and lower segments).
    ngrav_ = 0;
    for (int i = 0; f.has_gravity && i < L.num_down_parts; ++i) {
      const int p = L.down_parts[i];
      const bool torso = L.parts[p].group == Group::kTorso;
      const double wg = torso ? w.gravity_torso : w.gravity_legs;
      if (wg > 0 && stage_has_group(stage, L.parts[p].group) && (torso || !f.upper_body)) grav_[ngrav_++] = {p, wg};
    }
    // Keypoints to evaluate: 2D ones and part endpoints.
    nids_ = 0;
    std::fill(kp_slot_, kp_slot_ + kMaxKeypoints, -1);
    auto need = [&](int k) {
      if (kp_slot_[k] < 0) { kp_slot_[k] = nids_; ids_[nids_++] = k; }
    };
    for (int i = 0; i < n2d_; ++i) need(kp2d_[i]);
    for (int i = 0; i < npart_; ++i) {
      need(L.parts[part_[i]].parent_kp);
      need(L.parts[part_[i]].child_kp);
    }
    for (int i = 0; i < ngrav_; ++i) {
      need(L.parts[grav_[i].part].parent_kp);
      need(L.parts[grav_[i].part].child_kp);
    }
    // Person crop scale s = 368 / crop_px.
    double crop = f.crop_px;
    if (crop <= 0) {
      double lo[2] = {1e30, 1e30}, hi[2] = {-1e30, -1e30};
      for (int k = 0; k < L.num_keypoints; ++k) {
        if (f.kp_conf[k] < w.min_confidence) continue;
        if (L.kp_group[k] != Group::kTorso && L.kp_group[k] != Group::kLimb) continue;
        for (int a = 0; a < 2; ++a) {
          lo[a] = std::min(lo[a], f.kp[k][a]);
          hi[a] = std::max(hi[a], f.kp[k][a]);
        }
      }
      crop = hi[0] > lo[0] ? 1.2 * std::max(hi[0] - lo[0], hi[1] - lo[1]) : 0;
      if (crop < 32) crop = std::max(cam.width, cam.height) > 0 ? std::max(cam.width, cam.height) : 368;
    }
    scale_ = w.crop_size / crop;
    kappa_2d_ = kappa_pof_ = 1;
    body_prior_ = src_->body_prior();
    hand_prior_[0] = src_->hand_prior(0);
    hand_prior_[1] = src_->hand_prior(1);
    prior_on_body_ = stage >= 1;
    prior_boost_ = stage == 1 ? w.limb_stage_prior_boost : 1;
    prior_on_hand_[0] = stage == 2;
    prior_on_hand_[1] = stage == 2;
    // Joint limits: one row per free body dof that has limits (none when w_lim is 0).
    nlim_ = 0;
    limits_ = src_->body_limits();
    if (w.limits_body > 0)
      for (int i = 0; i < limits_.dim; ++i)
        if (col_slot_[limits_.first_dof + i] >= 0) lim_[nlim_++] = i;
    m_ = 2 * n2d_ + 3 * (npart_ + ngrav_) + (prior_on_body_ ? body_prior_.dim : 0) + nlim_ +
         (prior_on_hand_[0] ? hand_prior_[0].dim : 0) + (prior_on_hand_[1] ? hand_prior_[1].dim : 0) +
         (phi_on_ ? L.num_shape : 0) + (sigma_on_ ? n_expr_ : 0);
  }

  int num_residuals() const override { return m_; }
  int num_parameters() const override { return n_; }
  const int* cols() const { return cols_; }
  int num_2d() const { return n2d_; }
  const int* kp2d() const { return kp2d_; }

  void gather(const double* psi_full, double* x) const {
    for (int a = 0; a < n_; ++a) x[a] = psi_full[cols_[a]];
  }
  void scatter(const double* x, double* psi_full) const {
    for (int a = 0; a < n_; ++a) psi_full[cols_[a]] = x[a];
    if (sigma_on_)  // bounded σ (FitWeights::sigma_min/max); unbounded: unchanged
      for (int k = 0; k < n_expr_; ++k) {
        double& v = psi_full[sig0_ + k];
        v = v < w_->sigma_min ? w_->sigma_min : (v > w_->sigma_max ? w_->sigma_max : v);
      }
  }

  // Trial points: r alone (the same values as with J; the keypoints without their Jacobian).
  bool has_residuals() const override { return true; }
  bool evaluate_residuals(const double* x, double* r) override { return evaluate(x, r, nullptr); }

  bool evaluate(const double* x, double* r, double* J) override {
    const Layout& L = src_->layout();
    std::memcpy(work_, psi_, sizeof(double) * P_);
    scatter(x, work_);
    src_->keypoints(work_, ids_, nids_, X_, J ? jx_ : nullptr);
    if (J) {
      // Active columns each evaluated keypoint depends on (its Jacobian rows are sparse:
      // ancestors' θ, φ, t), so the rows below touch only those; the rest are zeroed once.
      std::memset(J, 0, sizeof(double) * size_t(m_) * size_t(n_));
      for (int q = 0; q < nids_; ++q) {
        const double* J3 = jx_ + int64_t(3 * q) * P_;
        int k = 0;
        for (int a = 0; a < n_; ++a) {
          const int c = cols_[a];
          if (J3[c] != 0.0 || J3[P_ + c] != 0.0 || J3[2 * P_ + c] != 0.0) nzc_[q][k++] = int16_t(a);
        }
        nnz_[q] = k;
      }
    }
    int row = 0;
    const FitWeights& w = *w_;
    // ---- 2D keypoints, Eqs. 3.4 / 3.7 / 3.8 / 3.9, Cauchy-robustified.
    const double d2 = w.robust_scale * w.robust_scale;
    for (int i = 0; i < n2d_; ++i) {
      const int k = kp2d_[i], q = kp_slot_[k];
      const double* Xk = X_ + 3 * q;
      if (!(Xk[2] > 1e-3)) return false;  // behind the camera: outside the domain
      double uv[2], Jp[6];
      cam_->project(Xk, uv);
      cam_->project_jacobian(Xk, Jp);
      const double e[2] = {scale_ * (uv[0] - f_->kp[k][0]), scale_ * (uv[1] - f_->kp[k][1])};
      const double s2 = e[0] * e[0] + e[1] * e[1];
      double alpha, dalpha;  // α = sqrt(ρ(s2)/s2), dα/ds2
      const double z = s2 / d2;
      if (z < 1e-6) {
        alpha = 1 - z / 4;
        dalpha = -1 / (4 * d2);
      } else {
        const double rho = d2 * std::log1p(z);
        alpha = std::sqrt(rho / s2);
        dalpha = (s2 / (1 + z) - rho) / (2 * s2 * s2 * alpha);  // (ρ' s2 − ρ) / (2 s2² α)
      }
      const double sw = std::sqrt(2 * kappa_2d_ * w.w2d[int(L.kp_group[k])] * f_->kp_conf[k]);
      r[row] = sw * alpha * e[0];
      r[row + 1] = sw * alpha * e[1];
      if (J) {
        const double* J3 = jx_ + int64_t(3 * q) * P_;
        for (int ia = 0; ia < nnz_[q]; ++ia) {
          const int a = nzc_[q][ia];
          const int c = cols_[a];
          const double dx = J3[c], dy = J3[P_ + c], dz = J3[2 * P_ + c];
          const double de0 = scale_ * (Jp[0] * dx + Jp[2] * dz);
          const double de1 = scale_ * (Jp[4] * dy + Jp[5] * dz);
          const double ds2 = 2 * (e[0] * de0 + e[1] * de1);
          J[int64_t(row) * n_ + a] = sw * (alpha * de0 + e[0] * dalpha * ds2);
          J[int64_t(row + 1) * n_ + a] = sw * (alpha * de1 + e[1] * dalpha * ds2);
        }
      }
      row += 2;
    }
    // ---- POF, Eq. 3.5: r = sqrt(w c) (P̃ − P̂); then the gravity prior, r = sqrt(w_g) (P̃ − g).
    for (int i = 0; i < npart_ + ngrav_; ++i) {
      const bool grav = i >= npart_;
      const int p = grav ? grav_[i - npart_].part : part_[i];
      const PartDef& pd = L.parts[p];
      const int qa = kp_slot_[pd.parent_kp], qb = kp_slot_[pd.child_kp];
      double v[3];
      for (int a = 0; a < 3; ++a) v[a] = X_[3 * qb + a] - X_[3 * qa + a];
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (!(len > 1e-9)) return false;
      const double u[3] = {v[0] / len, v[1] / len, v[2] / len};
      const bool hand = pd.group == Group::kHandL || pd.group == Group::kHandR;
      const bool down = !grav && part_down_[i];
      const double conf = down ? 1.0 : grav ? 1.0 : f_->dir_conf[p];
      double target[3] = {down ? 0.0 : f_->dir[p][0], down ? 1.0 : f_->dir[p][1], down ? 0.0 : f_->dir[p][2]};
      if (grav || (down && f_->has_gravity))  // Section 4.5's "down" is the world's when it is known
        for (int a = 0; a < 3; ++a) target[a] = f_->gravity_down[a];
      const double sw = grav ? std::sqrt(grav_[i - npart_].weight)
                             : std::sqrt(kappa_pof_ * (hand ? w.pof_hand : w.pof_body) * conf);
      for (int a = 0; a < 3; ++a) r[row + a] = sw * (u[a] - target[a]);
      if (J) {
        const double* Ja = jx_ + int64_t(3 * qa) * P_;
        const double* Jb = jx_ + int64_t(3 * qb) * P_;
        // Union of the two endpoints' columns: merge the sorted lists.
        int na = 0, nb = 0;
        while (na < nnz_[qa] || nb < nnz_[qb]) {
          int c2;
          if (nb >= nnz_[qb] || (na < nnz_[qa] && nzc_[qa][na] < nzc_[qb][nb])) c2 = nzc_[qa][na++];
          else if (na >= nnz_[qa] || nzc_[qb][nb] < nzc_[qa][na]) c2 = nzc_[qb][nb++];
          else { c2 = nzc_[qa][na++]; ++nb; }
          const int c = cols_[c2];
          const double dv[3] = {Jb[c] - Ja[c], Jb[P_ + c] - Ja[P_ + c], Jb[2 * P_ + c] - Ja[2 * P_ + c]};
          const double ud = u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2];
          for (int a = 0; a < 3; ++a)  // d u = (I − u uᵀ) dv / len
            J[int64_t(row + a) * n_ + c2] = sw * (dv[a] - u[a] * ud) / len;
        }
      }
      row += 3;
    }
    // ---- Pose priors, Eq. 3.6: r = sqrt(2 w_p) A (θ − μ).
    auto prior = [&](const PriorDef& pr, double wp) {
      const double sw = std::sqrt(2 * wp);
      for (int i = 0; i < pr.dim; ++i) {
        const double* Ai = pr.A + int64_t(i) * pr.dim;
        double s = 0;
        for (int j = 0; j < pr.dim; ++j) s += Ai[j] * (work_[pr.first_dof + j] - pr.mean[j]);
        r[row] = sw * s;
        if (J) {
          double* Jr = J + int64_t(row) * n_;
          for (int j = 0; j < pr.dim; ++j) {
            const int slot = col_slot_[pr.first_dof + j];
            if (slot >= 0) Jr[slot] = sw * Ai[j];
          }
        }
        ++row;
      }
    };
    if (prior_on_body_) prior(body_prior_, prior_boost_ * w.prior_body);
    // ---- Joint limits: r = sqrt(2 w_lim) (θ_d − clamp(θ_d, lo_d, hi_d)), dr/dθ_d = sqrt(2 w_lim)
    // outside the box, 0 inside.
    if (nlim_ > 0) {
      const double sw = std::sqrt(2 * w.limits_body);
      for (int i = 0; i < nlim_; ++i) {
        const int d = lim_[i], col = limits_.first_dof + d;
        const double th = work_[col], lo = limits_.lo[d], hi = limits_.hi[d];
        const double ex = th > hi ? th - hi : (th < lo ? th - lo : 0.0);
        r[row] = sw * ex;
        if (J && ex != 0.0) J[int64_t(row) * n_ + col_slot_[col]] = sw;
        ++row;
      }
    }
    for (int s = 0; s < 2; ++s)
      if (prior_on_hand_[s]) prior(hand_prior_[s], w.prior_hand);
    // Bounded σ outside its bounds: no data gradient (clamp' = 0), R_σ below pulls it back.
    if (J && sigma_on_)
      for (int k = 0; k < n_expr_; ++k) {
        const int a = col_slot_[sig0_ + k];
        if (x[a] >= w.sigma_min && x[a] <= w.sigma_max) continue;
        for (int i = 0; i < row; ++i) J[int64_t(i) * n_ + a] = 0;
      }
    // ---- R_φ, R_σ, Eq. 3.10 (on the free variables x: equal to Ψ's φ and in-bounds σ).
    auto ridge = [&](int first_col, int count, double wr) {
      const double sw = std::sqrt(2 * wr);
      for (int k = 0; k < count; ++k) {
        r[row] = sw * x[col_slot_[first_col + k]];
        if (J) {
          double* Jr = J + int64_t(row) * n_;
          Jr[col_slot_[first_col + k]] = sw;
        }
        ++row;
      }
    };
    if (phi_on_) ridge(L.col_phi(0), L.num_shape, w.phi);
    if (sigma_on_) ridge(L.col_sigma(0), n_expr_, w.sigma);
    return row == m_;
  }

  void set_kappa(double k2d, double kpof) { kappa_2d_ = k2d; kappa_pof_ = kpof; }
  double kappa_2d() const { return kappa_2d_; }
  double kappa_pof() const { return kappa_pof_; }

  // Robust noise estimates at psi_full (see FitOptions::adapt_rounds): per-coordinate sd of the
  // 2D residuals in 368-crop px and per-component sd of the unit part-orientation residuals
  // P̃ − P̂ (radians for small angles), each sqrt(median |residual|^2 / (2 ln 2)) (the median of
  // a chi-square with 2 degrees of freedom is 2 ln 2). Confidence-weighted parts and keypoints
  // count alike; "down" parts of upper-body mode are assumptions, not measurements: skipped.
  void noise_estimates(const double* psi_full, double* s2d, double* spof) {
    const Layout& L = src_->layout();
    src_->keypoints(psi_full, ids_, nids_, X_, nullptr);
    int n = 0;
    for (int i = 0; i < n2d_; ++i) {
      const int k = kp2d_[i];
      double uv[2];
      cam_->project(X_ + 3 * kp_slot_[k], uv);
      const double e0 = scale_ * (uv[0] - f_->kp[k][0]), e1 = scale_ * (uv[1] - f_->kp[k][1]);
      dist_[n++] = e0 * e0 + e1 * e1;
    }
    *s2d = n ? std::sqrt(median_of(dist_, n) / (2 * M_LN2)) : 0;
    n = 0;
    for (int i = 0; i < npart_; ++i) {
      if (part_down_[i]) continue;
      const PartDef& pd = L.parts[part_[i]];
      const double* a = X_ + 3 * kp_slot_[pd.parent_kp];
      const double* b = X_ + 3 * kp_slot_[pd.child_kp];
      const double v[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      if (!(len > 1e-9)) continue;
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += (v[c] / len - f_->dir[part_[i]][c]) * (v[c] / len - f_->dir[part_[i]][c]);
      dist_[n++] = d2;
    }
    *spof = n ? std::sqrt(median_of(dist_, n) / (2 * M_LN2)) : 0;
  }
  static double median_of(double* v, int n) {
    std::nth_element(v, v + n / 2, v + n);
    return v[n / 2];
  }

  // RMS and median reprojection error (image px) of the 2D keypoints at psi_full; *median_nf
  // the median over the keypoints that are not face landmarks.
  void reproj_px(const double* psi_full, double* rms, double* median, double* median_nf) {
    const Layout& L = src_->layout();
    src_->keypoints(psi_full, ids_, nids_, X_, nullptr);
    double s = 0;
    int nf = 0;
    for (int i = 0; i < n2d_; ++i) {
      const int k = kp2d_[i];
      double uv[2];
      cam_->project(X_ + 3 * kp_slot_[k], uv);
      const double d2 = (uv[0] - f_->kp[k][0]) * (uv[0] - f_->kp[k][0]) +
                        (uv[1] - f_->kp[k][1]) * (uv[1] - f_->kp[k][1]);
      s += d2;
      dist_[i] = std::sqrt(d2);
      if (L.kp_group[k] != Group::kFace) dist2_[nf++] = dist_[i];
    }
    *rms = n2d_ ? std::sqrt(s / n2d_) : 0;
    std::nth_element(dist_, dist_ + n2d_ / 2, dist_ + n2d_);
    *median = n2d_ ? dist_[n2d_ / 2] : 0;
    *median_nf = nf ? median_of(dist2_, nf) : 0;
  }

 private:
  KeypointSource* src_ = nullptr;
  const FitFrame* f_ = nullptr;
  const FitWeights* w_ = nullptr;
  const PinholeCamera* cam_ = nullptr;
  double* psi_ = nullptr;
  int P_ = 0, n_ = 0, m_ = 0, n_expr_ = 0;
  int cols_[kMaxParams], col_slot_[kMaxParams];
  int sig0_ = 0;  // column of σ_0
  bool phi_on_ = false, sigma_on_ = false, prior_on_body_ = false, prior_on_hand_[2] = {};
  int n2d_ = 0, kp2d_[kMaxKeypoints];
  int npart_ = 0, part_[kMaxParts];
  bool part_down_[kMaxParts];
  struct Grav { int part; double weight; };
  int ngrav_ = 0;
  Grav grav_[8];  // at most Layout::down_parts' 8
  int nids_ = 0, ids_[kMaxKeypoints], kp_slot_[kMaxKeypoints];
  int nnz_[kMaxKeypoints];
  int16_t nzc_[kMaxKeypoints][kMaxParams];  // per evaluated keypoint: active slots it moves
  double X_[3 * kMaxKeypoints];
  double dist_[kMaxKeypoints], dist2_[kMaxKeypoints];
  double work_[kMaxParams];
  double* jx_ = nullptr;
  double scale_ = 1, kappa_2d_ = 1, kappa_pof_ = 1, prior_boost_ = 1;
  PriorDef body_prior_, hand_prior_[2];
  LimitDef limits_;
  int nlim_ = 0, lim_[kMaxBodyPriorDim];  // limited dofs (index into limits_) with a residual row
};

Fitter::~Fitter() { delete prob_; }

Status Fitter::init(KeypointSource* source, const PinholeCamera& cam) {
  src_ = source;
  cam_ = cam;
  delete prob_;
  prob_ = new FitProblem;
  MTC_TRY(prob_->init(source));
  return solver_.init(kMaxRows, source->layout().num_params());
}

LmProblem* Fitter::problem() { return prob_; }

LmProblem* Fitter::prepare_stage(int stage, const FitFrame& f, const FitOptions& o, double* psi,
                                 double* x) {
  prob_->setup(stage, f, o.weights, cam_, o.estimate_shape, psi);
  prob_->gather(psi, x);
  return prob_;
}

Status Fitter::run_stage(int stage, const FitFrame& f, const FitOptions& o, const LmOptions& lm,
                         double* psi, LmSummary* sum, double kappa_2d, double kappa_pof) {
  prob_->setup(stage, f, o.weights, cam_, o.estimate_shape, psi);
  prob_->set_kappa(kappa_2d, kappa_pof);
  if (prob_->num_residuals() < prob_->num_parameters() / 4 || prob_->num_2d() == 0) {
    *sum = LmSummary();
    sum->termination = LmTermination::kInvalidStart;
    return Status::Ok();  // nothing seen for this stage: keep psi
  }
  double x[kMaxParams];
  prob_->gather(psi, x);
  MTC_TRY(solver_.solve(*prob_, lm, x, sum));
  prob_->scatter(x, psi);
  return Status::Ok();
}

namespace {
// R* = argmin Σ c |d_i − R v_i|^2 (Kabsch / Wahba by SVD); false when under-determined.
bool wahba(const Eigen::Matrix3d& B, int used, Eigen::Matrix3d* R) {
  if (used < 2) return false;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()[1] < 1e-6 * std::max(1e-300, svd.singularValues()[0])) return false;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  *R = svd.matrixU() * D * svd.matrixV().transpose();
  return true;
}
}  // namespace

void Fitter::init_global(const FitFrame& f, double* psi) {
  const Layout& L = src_->layout();
  const double min_c = 0.1;
  // Rest directions of the torso parts with θ = 0 (camera frame: C · model), keeping φ.
  double tmp[kMaxParams];
  std::memcpy(tmp, psi, sizeof(double) * L.num_params());
  for (int d = 0; d < 3 * L.num_joints; ++d) tmp[d] = 0;
  tmp[L.col_t()] = 0; tmp[L.col_t() + 1] = 0; tmp[L.col_t() + 2] = 3;
  int ids[kMaxKeypoints];
  double X[3 * kMaxKeypoints];
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  src_->keypoints(tmp, ids, L.num_keypoints, X, nullptr);
  // Wahba: R* = argmin Σ c |d̂_p − R v_p|^2 over the torso parts (SVD of Σ c d̂ vᵀ).
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  int used = 0;
  for (int p = 0; p < L.num_parts; ++p) {
    if (L.parts[p].group != Group::kTorso) continue;
    double c = f.dir_conf[p];
    Eigen::Vector3d d(f.dir[p][0], f.dir[p][1], f.dir[p][2]);
    if (f.upper_body && p == L.down_parts[0]) { c = 1; d = Eigen::Vector3d(0, 1, 0); }
    if (c < min_c) continue;
    const int a = L.parts[p].parent_kp, b = L.parts[p].child_kp;
    Eigen::Vector3d v(X[3 * b] - X[3 * a], X[3 * b + 1] - X[3 * a + 1], X[3 * b + 2] - X[3 * a + 2]);
    if (v.norm() < 1e-9) continue;
    B += c * d * v.normalized().transpose();
    ++used;
  }
  Eigen::Matrix3d Rs = Eigen::Matrix3d::Identity();
  if (!wahba(B, used, &Rs)) Rs = Eigen::Matrix3d::Identity();  // no torso orientation: facing
  // θ_0 = log(Cᵀ R* C)
  Eigen::Matrix3d C = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(kC);
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R0 = C.transpose() * Rs * C;
  log_rotation(R0.data(), psi);
  for (int d = 3; d < 3 * L.num_joints; ++d) psi[d] = 0;
  // t: linear least squares on the torso keypoints, X_k = q_k + t (q_k with the new root, t = 0).
  std::memcpy(tmp, psi, sizeof(double) * L.num_params());
  tmp[L.col_t()] = tmp[L.col_t() + 1] = tmp[L.col_t() + 2] = 0;
  src_->keypoints(tmp, ids, L.num_keypoints, X, nullptr);
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  int n = 0;
  for (int k = 0; k < L.num_keypoints; ++k) {
    if (L.kp_group[k] != Group::kTorso || f.kp_conf[k] < min_c) continue;
    const double* q = X + 3 * k;
    const double du = f.kp[k][0] - cam_.cx, dv = f.kp[k][1] - cam_.cy;
    // fx (q_x + t_x) − du (q_z + t_z) = 0 ; fy (q_y + t_y) − dv (q_z + t_z) = 0
    const Eigen::Vector3d a1(cam_.fx, 0, -du), a2(0, cam_.fy, -dv);
    const double b1 = du * q[2] - cam_.fx * q[0], b2 = dv * q[2] - cam_.fy * q[1];
    N += a1 * a1.transpose() + a2 * a2.transpose();
    rhs += a1 * b1 + a2 * b2;
    ++n;
  }
  Eigen::Vector3d t(0, 0, 3);
  if (n >= 2) t = N.ldlt().solve(rhs);
  if (!(t.z() > 0.3) || !t.allFinite()) t = Eigen::Vector3d(0, 0, 3);
  for (int a = 0; a < 3; ++a) psi[L.col_t() + a] = t[a];
}

void Fitter::init_hands(const FitFrame& f, double* psi) {
  const Layout& L = src_->layout();
  const double min_c = 0.1;
  int ids[kMaxKeypoints];
  double X[3 * kMaxKeypoints];
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  double tmp[kMaxParams];
  for (int side = 0; side < 2; ++side) {
    const int wj = L.hand_wrist_joint[side], wk = L.hand_wrist_kp[side];
    if (wj < 0 || wk < 0) continue;
    // Part vectors with the wrist at θ = 0: v = Rp v_rest (fingers as they are).
    std::memcpy(tmp, psi, sizeof(double) * L.num_params());
    for (int c = 0; c < 3; ++c) tmp[L.col_theta(wj) + c] = 0;
    src_->keypoints(tmp, ids, L.num_keypoints, X, nullptr);
    Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
    int used = 0;
    for (int p = 0; p < L.num_parts; ++p) {
      const PartDef& pd = L.parts[p];
      if (pd.parent_kp != wk || f.dir_conf[p] < min_c) continue;
      Eigen::Vector3d v(X[3 * pd.child_kp] - X[3 * wk], X[3 * pd.child_kp + 1] - X[3 * wk + 1],
                        X[3 * pd.child_kp + 2] - X[3 * wk + 2]);
      if (v.norm() < 1e-9) continue;
      B += f.dir_conf[p] * Eigen::Vector3d(f.dir[p][0], f.dir[p][1], f.dir[p][2]) *
           v.normalized().transpose();
      ++used;
    }
    Eigen::Matrix3d Rs;
    if (!wahba(B, used, &Rs)) continue;
    // Rg_wrist = R* Rp  =>  R(θ_wrist) = Rpᵀ R* Rp, Rp = the wrist's global rotation at θ = 0.
    double Rp_[9];
    src_->joint_rotation(tmp, wj, Rp_);
    const Eigen::Matrix3d Rp = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(Rp_);
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Rl = Rp.transpose() * Rs * Rp;
    log_rotation(Rl.data(), psi + L.col_theta(wj));
  }
}

Status Fitter::fit_cold(const FitFrame& f, const FitOptions& o, double* psi, FitReport* rep) {
  if (!prob_) return Status::Error("fit: Fitter::fit_cold before init()");
  *rep = FitReport();
  init_global(f, psi);
  for (int s = 0; s < 3; ++s) {
    if (s == 2) init_hands(f, psi);
    const bool fixed = s == 2 && o.kappa_2d > 0;
    MTC_TRY(run_stage(s, f, o, o.lm_stage[s], psi, &rep->stage[s], fixed ? o.kappa_2d : 1,
                      fixed ? o.kappa_pof : 1));
    rep->stages_run = s + 1;
  }
  MTC_TRY(adapt(f, o, o.lm_stage[2], psi, rep));
  rep->cost = rep->stage[2].final_cost;
  rep->converged = converged(rep->stage[2].termination);
  prob_->reproj_px(psi, &rep->rms_reproj_px, &rep->median_reproj_px, &rep->median_reproj_noface_px);
  return Status::Ok();
}

// Data weights from the evidence of the residuals (FitOptions::adapt_rounds): the App. D weights
// are the nominal inverse variances of the data, w_2D = 1 / (2 s0_2D^2) and w_POF = 1 / s0_POF^2
// (1 − P̂·P̃ = |P̃ − P̂|^2 / 2). When the robust residual sd s of a term is below its nominal s0
// the measurements are more precise than nominal and the term's weight is multiplied by
// kappa = (s0 / s)^2, clamped to [1, kappa_max]; the full stage is solved again from psi.
// Never below 1: noisier-than-nominal data keep App. D's weights.
Status Fitter::adapt(const FitFrame& f, const FitOptions& o, const LmOptions& lm, double* psi,
                     FitReport* rep) {
  rep->kappa_2d = rep->kappa_pof = 1;
  if (o.kappa_2d > 0) {  // fixed multipliers given by the caller (no adaptation)
    rep->kappa_2d = o.kappa_2d;
    rep->kappa_pof = o.kappa_pof;
    return Status::Ok();
  }
  const FitWeights& w = o.weights;
  const double s0_2d = 1 / std::sqrt(2 * w.w2d[0]), s0_pof = 1 / std::sqrt(w.pof_body);
  for (int round = 0; round < o.adapt_rounds; ++round) {
    if (prob_->num_2d() == 0) break;
    double s2d, spof;
    prob_->noise_estimates(psi, &s2d, &spof);
    auto kap = [&](double s0, double s, double prev) {
      const double k = s > 0 ? (s0 / s) * (s0 / s) : o.kappa_max;
      return std::max(prev, std::min(o.kappa_max, std::max(1.0, k)));
    };
    const double k2 = kap(s0_2d, s2d, rep->kappa_2d), kp = kap(s0_pof, spof, rep->kappa_pof);
    if (k2 < 1.5 * rep->kappa_2d && kp < 1.5 * rep->kappa_pof) break;  // no material change
    rep->kappa_2d = k2;
    rep->kappa_pof = kp;
    MTC_TRY(run_stage(2, f, o, lm, psi, &rep->stage[2], k2, kp));
    ++rep->adapt_rounds;
  }
  return Status::Ok();
}

Status Fitter::fit_warm(const FitFrame& f, const FitOptions& o, double* psi, FitReport* rep) {
  if (!prob_) return Status::Error("fit: Fitter::fit_warm before init()");
  *rep = FitReport();
  MTC_TRY(run_stage(2, f, o, o.lm_warm, psi, &rep->stage[2], o.kappa_2d > 0 ? o.kappa_2d : 1,
                    o.kappa_2d > 0 ? o.kappa_pof : 1));
  rep->stages_run = 1;
  MTC_TRY(adapt(f, o, o.lm_warm, psi, rep));
  rep->cost = rep->stage[2].final_cost;
  rep->converged = converged(rep->stage[2].termination);
  prob_->reproj_px(psi, &rep->rms_reproj_px, &rep->median_reproj_px, &rep->median_reproj_noface_px);
  return Status::Ok();
}

Status SequenceFitter::init(KeypointSource* source, const PinholeCamera& cam, int shape_frames) {
  shape_frames_ = std::max(1, shape_frames);
  frame_ = 0;
  num_params_ = source->layout().num_params();
  num_shape_ = std::min(model::kMaxShape, source->layout().num_shape);
  col_phi_ = source->layout().col_phi(0);
  std::fill(psi_, psi_ + kMaxParams, 0.0);
  std::fill(phi_sum_, phi_sum_ + model::kMaxShape, 0.0);
  return fitter_.init(source, cam);
}

Status SequenceFitter::fit(const FitFrame& f, const FitOptions& o, double* psi_out, FitReport* rep) {
  // This object's source layout is fixed at init; φ columns from it.
  FitOptions oo = o;
  oo.estimate_shape = frame_ < shape_frames_;
  if (frame_ == 0) {
    MTC_TRY(fitter_.fit_cold(f, oo, psi_, rep));
  } else {
    MTC_TRY(fitter_.fit_warm(f, oo, psi_, rep));
    if (!rep->converged && rep->rms_reproj_px > kLostReprojPx) {  // lost track: restart cold
      MTC_TRY(fitter_.fit_cold(f, oo, psi_, rep));
    }
  }
  // φ: the mean over the first shape_frames frames, then held fixed (estimate_shape off).
  if (frame_ < shape_frames_) {
    for (int k = 0; k < num_shape_; ++k) phi_sum_[k] += psi_[col_phi_ + k];
    if (frame_ == shape_frames_ - 1)
      for (int k = 0; k < num_shape_; ++k) psi_[col_phi_ + k] = phi_sum_[k] / shape_frames_;
  }
  std::memcpy(psi_out, psi_, sizeof(double) * num_params_);
  ++frame_;
  return Status::Ok();
}

}  // namespace fit
}  // namespace mtc
