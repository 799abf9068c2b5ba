// fit/synth.cpp — see synth.h.
#include "fit/synth.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/rotation.h"

namespace mtc {
namespace fit {

namespace {
constexpr int kScoredBody = 13;
double clipped_normal(Prng& rng, double sd) {
  return std::max(-2.0, std::min(2.0, rng.normal())) * sd;
}
// Root rotation (yaw about the model's up axis, small pitch / roll), shape φ and the camera-frame
// translation t (distance in [dist_lo, dist_hi], person kept near the image centre); the same
// draws in the same order for both synthetic sources.
void sample_root_shape_translation(const Layout& L, const PinholeCamera& cam, const SynthOptions& o, Prng& rng,
                                   double* psi) {
  const double d2r = 3.14159265358979 / 180, tilt = o.upper_body ? 3 : 10;
  psi[0] = rng.uniform(-tilt, tilt) * d2r;
  psi[1] = rng.uniform(-o.yaw_deg, o.yaw_deg) * d2r;
  psi[2] = rng.uniform(-tilt, tilt) * d2r;
  for (int k = 0; k < L.num_shape; ++k) psi[L.col_phi(k)] = clipped_normal(rng, o.shape_sd);
  const double z = rng.uniform(o.dist_lo, o.dist_hi);
  const double hx = 0.1 * z * cam.width / cam.fx, hy = 0.03 * z * cam.height / cam.fy;
  psi[L.col_t()] = rng.uniform(-hx, hx);
  psi[L.col_t() + 1] = rng.uniform(-hy, hy);
  psi[L.col_t() + 2] = z;
}
}  // namespace

void synth_sample(const SkeletonSource& skel, const PinholeCamera& cam, const SynthOptions& o,
                  Prng& rng, double* psi) {
  const Layout& L = skel.layout();
  std::fill(psi, psi + L.num_params(), 0.0);
  for (int j = 1; j < L.num_joints; ++j) {
    if (L.joint_stage[j] < 0) continue;
    for (int c = 0; c < 3; ++c) psi[3 * j + c] = clipped_normal(rng, o.pose_scale * skel.prior_sd(3 * j + c));
  }
  if (o.upper_body) {  // sitting or standing upright: legs hang at rest, the spine nearly straight
    for (int j : {1, 2, 4, 5, 7, 8}) psi[3 * j] = psi[3 * j + 1] = psi[3 * j + 2] = 0;
    for (int j : {3, 6, 9})
      for (int c = 0; c < 3; ++c) psi[3 * j + c] *= 0.2;
  }
  sample_root_shape_translation(L, cam, o, rng, psi);
  // Expression (Eq. 3.9): each coefficient uniform in [0, expr_max] (0 neutral, 1 full).
  for (int k = 0; k < L.num_expr; ++k) psi[L.col_sigma(k)] = rng.uniform(0, o.expr_max);
}

void synth_sample_model(const ModelSource& src, const PinholeCamera& cam, const SynthOptions& o,
                        Prng& rng, double* psi) {
  const Layout& L = src.layout();
  const model::BodyModel& m = *src.model();
  std::fill(psi, psi + L.num_params(), 0.0);
  const int nh = m.num_holdout();
  if (nh > 0) {
    const double* th = m.holdout_theta() + 63 * int64_t(rng.below(uint64_t(nh)));
    for (int i = 0; i < 63; ++i) psi[3 + i] = th[i];
  }
  for (int s = 0; s < 2; ++s) {
    const PriorDef hp = src.hand_prior(s);
    for (int i = 0; i < hp.dim; ++i) {
      const int d = hp.first_dof + i;
      if (L.joint_stage[d / 3] < 0) continue;
      psi[d] = hp.mean[i] + 0.15 * std::max(-2.0, std::min(2.0, rng.normal()));
    }
  }
  if (o.upper_body) {  // as synth_sample: upright (Section 4.5's assumption), legs at rest
    for (int j : {1, 2, 4, 5, 7, 8}) psi[3 * j] = psi[3 * j + 1] = psi[3 * j + 2] = 0;
    for (int j : {3, 6, 9})
      for (int c = 0; c < 3; ++c) psi[3 * j + c] *= 0.2;
  }
  sample_root_shape_translation(L, cam, o, rng, psi);
  // Expression (Eq. 3.9): each coefficient uniform in [0, expr_max] (0 neutral, 1 full).
  for (int k = 0; k < L.num_expr; ++k) psi[L.col_sigma(k)] = rng.uniform(0, o.expr_max);
}

void synth_measure(KeypointSource& skel, const PinholeCamera& cam, const double* psi,
                   const SynthOptions& o, Prng& rng, FitFrame* f) {
  const Layout& L = skel.layout();
  *f = FitFrame();
  int ids[kMaxKeypoints];
  double X[3 * kMaxKeypoints];
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  skel.keypoints(psi, ids, L.num_keypoints, X, nullptr);
  bool seen[kMaxKeypoints];
  for (int k = 0; k < L.num_keypoints; ++k) {
    double uv[2];
    cam.project(X + 3 * k, uv);
    uv[0] += o.noise_px * rng.normal();
    uv[1] += o.noise_px * rng.normal();
    if (o.outlier_frac > 0 && rng.uniform() < o.outlier_frac) {
      const double a = rng.uniform(0, 6.283185307), r = rng.uniform(30, 80);
      uv[0] += r * std::cos(a);
      uv[1] += r * std::sin(a);
    }
    seen[k] = X[3 * k + 2] > 0.1 && uv[0] >= 0 && uv[1] >= 0 && uv[0] < cam.width && uv[1] < cam.height;
    if (o.upper_body) {
      for (int i = 1; i < L.num_down_parts; ++i)
        if (L.parts[L.down_parts[i]].child_kp == k) seen[k] = false;
      if (L.kp_group[k] == Group::kFoot) seen[k] = false;
    }
    f->kp[k][0] = uv[0];
    f->kp[k][1] = uv[1];
    f->kp_conf[k] = seen[k] ? 1.0 : 0.0;
  }
  for (int p = 0; p < L.num_parts; ++p) {
    const int a = L.parts[p].parent_kp, b = L.parts[p].child_kp;
    double v[3];
    for (int i = 0; i < 3; ++i) v[i] = X[3 * b + i] - X[3 * a + i];
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (double& c : v) c /= n;
    // Turn by an angle ~ N(0, noise_deg) about a random axis perpendicular to v.
    double r[3] = {rng.normal(), rng.normal(), rng.normal()};
    const double rv = r[0] * v[0] + r[1] * v[1] + r[2] * v[2];
    for (int i = 0; i < 3; ++i) r[i] -= rv * v[i];
    const double rn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    const double ang = o.noise_deg * 3.14159265358979 / 180 * rng.normal();
    double axis[3] = {r[0] / rn * ang, r[1] / rn * ang, r[2] / rn * ang}, R[9], d[3];
    rodrigues(axis, R, nullptr);
    mat_vec(R, v, d);
    for (int i = 0; i < 3; ++i) f->dir[p][i] = d[i];
    bool down = false;
    if (o.upper_body)
      for (int i = 0; i < L.num_down_parts; ++i) down |= L.down_parts[i] == p;
    f->dir_conf[p] = (!down && seen[a] && seen[b]) ? 1.0 : 0.0;
  }
  f->upper_body = o.upper_body;
}

Status reached_reference(Fitter& fitter, const FitFrame& f, const FitOptions& fo,
                         const FitReport& rep, const double* truth, bool* converged,
                         double* ref_cost) {
  double ref[kMaxParams];
  const int P = fitter.source()->layout().num_params();
  std::copy(truth, truth + P, ref);
  FitOptions fr = fo;
  fr.lm_warm = fo.lm_stage[2];
  fr.lm_warm.max_iterations = 200;
  fr.kappa_2d = rep.kappa_2d;  // the cold fit's final objective, exactly
  fr.kappa_pof = rep.kappa_pof;
  FitReport rr;
  MTC_TRY(fitter.fit_warm(f, fr, ref, &rr));
  *converged = rep.cost <= rr.cost * (1 + 1e-3) + 1e-9;
  if (ref_cost) *ref_cost = rr.cost;
  return Status::Ok();
}

JointErrors joint_errors(KeypointSource& skel, const double* psi_fit, const double* psi_true,
                         const FitFrame& measured) {
  double A[3 * kMaxJoints], B[3 * kMaxJoints];
  skel.joints(psi_fit, A);
  skel.joints(psi_true, B);
  JointErrors e;
  // Root = the mid-hip point (the pelvis joint itself is internal: a tilt of the root about the
  // hip axis, undone by the hips and spine, reprojects identically).
  double ra[3], rb[3];
  for (int i = 0; i < 3; ++i) {
    ra[i] = 0.5 * (A[3 + i] + A[6 + i]);
    rb[i] = 0.5 * (B[3 + i] + B[6 + i]);
  }
  // Body joints that the measurements place (keypoint joints); the spine, neck and collar joints
  // are internal (any split of a bend among them reprojects identically) and are not scored,
  // nor are the toe joints (the ball of the foot: the measured foot keypoint is the toe tip,
  // and how the foot's bend splits between ankle and toe is not observed).
  static const int kScored[kScoredBody] = {1, 2, 4, 5, 7, 8, 15, 16, 17, 18, 19, 20, 21};
  double num = 0, den = 0;
  for (int j : kScored) {
    double d = 0;
    for (int i = 0; i < 3; ++i) {
      const double a = A[3 * j + i] - ra[i], b = B[3 * j + i] - rb[i];
      d += (a - b) * (a - b);
      num += a * b;
      den += a * a;
    }
    e.body_mm += std::sqrt(d);
  }
  e.body_mm = 1000 * e.body_mm / kScoredBody;
  const double s = den > 0 ? num / den : 1;
  for (int j : kScored) {
    double d = 0;
    for (int i = 0; i < 3; ++i) {
      const double a = s * (A[3 * j + i] - ra[i]), b = B[3 * j + i] - rb[i];
      d += (a - b) * (a - b);
    }
    e.body_scaled_mm += std::sqrt(d);
  }
  e.body_scaled_mm = 1000 * e.body_scaled_mm / kScoredBody;
  for (int j : {15, 16, 17, 18, 19, 20, 21}) {
    double d = 0;
    for (int i = 0; i < 3; ++i) {
      const double a = A[3 * j + i] - ra[i], b = B[3 * j + i] - rb[i];
      d += (a - b) * (a - b);
    }
    e.upper_mm += std::sqrt(d);
  }
  e.upper_mm = 1000 * e.upper_mm / 7;
  // Depth alignment (paper Section 4.3): scale the fit about the camera centre by
  // s = z_true / z_fit of the mid-hip, then root-align as above.
  {
    const double sd = ra[2] > 1e-9 ? rb[2] / ra[2] : 1;
    e.depth_scale = sd;
    for (int j : kScored) {
      double d = 0;
      for (int i = 0; i < 3; ++i) {
        const double a = sd * (A[3 * j + i] - ra[i]), b = B[3 * j + i] - rb[i];
        d += (a - b) * (a - b);
      }
      e.body_da_mm += std::sqrt(d);
      if (j >= 15) e.upper_da_mm += std::sqrt(d);
    }
    e.body_da_mm = 1000 * e.body_da_mm / kScoredBody;
    e.upper_da_mm = 1000 * e.upper_da_mm / 7;
  }
  for (int side = 0; side < 2; ++side) {
    const int w = skel.layout().hand_wrist_joint[side], k0 = skel.layout().hand_wrist_kp[side];
    bool seen = true;
    for (int k = k0; k < k0 + 21; ++k) seen &= measured.kp_conf[k] > 0;
    if (!seen) continue;
    ++e.hands_scored;
    for (int j = 22 + 20 * side; j < 42 + 20 * side; ++j) {
      double d = 0, dd = 0;
      for (int i = 0; i < 3; ++i) {
        const double a = A[3 * j + i] - A[3 * w + i], b = B[3 * j + i] - B[3 * w + i];
        d += (a - b) * (a - b);
        const double as = e.depth_scale * a;
        dd += (as - b) * (as - b);
      }
      e.hand_mm += std::sqrt(d);
      e.hand_da_mm += std::sqrt(dd);
    }
  }
  e.hand_mm = e.hands_scored ? 1000 * e.hand_mm / (20 * e.hands_scored) : 0;
  const Layout& L = skel.layout();
  bool face = L.num_expr > 0;
  for (int k = 0; k < L.num_keypoints; ++k)
    if (L.kp_group[k] == Group::kFace) face &= measured.kp_conf[k] > 0;
  if (face) {
    e.face_scored = true;
    double s2 = 0;
    for (int k = 0; k < L.num_expr; ++k)
      s2 += (psi_fit[L.col_sigma(k)] - psi_true[L.col_sigma(k)]) *
            (psi_fit[L.col_sigma(k)] - psi_true[L.col_sigma(k)]);
    e.expr_rmse = std::sqrt(s2 / L.num_expr);
  }
  e.hand_da_mm = e.hands_scored ? 1000 * e.hand_da_mm / (20 * e.hands_scored) : 0;
  return e;
}

}  // namespace fit
}  // namespace mtc
