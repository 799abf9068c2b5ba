// fit/fitter.h — stage 2: fit Ψ = (θ, φ, σ, t) to one frame's measurements (Eqs. 3.3–3.11),
// staged torso → limbs → full (Section 3.3.2), and sequences (warm start, shared shape).
//
// Inputs (FitFrame), per keypoint / part of the source's Layout (fit/source.h):
//   kp[k]   : measured 2D keypoint j_k in image px (core/image.h frame) and its confidence in
//             [0, 1]; confidence < min_confidence means "not seen": its term is dropped.
//   dir[p]  : measured unit part orientation P̂ (camera frame, Eq. 3.1) and its confidence.
//   upper_body: only the upper body is visible; the torso and legs are assumed to point
//             straight down in the camera frame (Section 4.5) and leg keypoints are ignored.
// Camera: core/camera.h pinhole, K from --focal or PinholeCamera::default_for (core/camera.h).
// Output: the flat parameter vector psi (source layout: θ axis-angle radians, φ, σ, t metres).
//
// Objective (what LmSolver minimises, 1/2 ||r||^2 equals F below exactly):
//   F = Σ_groups w_2D c_k ρ(|s (Π(J_k) − j_k)|^2)                   Eq. 3.4, 3.7, 3.8, 3.9
//     + Σ_parts  w_POF c_p (1 − P̂_p · P̃_p)                           Eq. 3.5, 3.7
//     + w_p^B ||A^B (θ^B − μ^B)||^2 + Σ_hands w_p^H ||A^H (θ^H − μ^H)||^2   Eq. 3.6, 3.7
//     + w_φ ||φ||^2 + w_σ ||σ||^2                                       Eq. 3.10
//     + w_g^T (1 − g · P̃_torso) + w_g^L Σ_legs (1 − g · P̃)          only with FitFrame::has_gravity
//     + w_lim Σ_d (max(0, θ_d − hi_d) + max(0, lo_d − θ_d))^2      only with w_lim > 0
//   with residuals r_2D = sqrt(2 w c) α e (e = s (Π(J) − j), α = sqrt(ρ(|e|^2)) / |e|),
//   r_POF = sqrt(w c) (P̃ − P̂) (|P̃ − P̂|^2 = 2 (1 − P̂·P̃) for unit vectors),
//   r_p = sqrt(2 w_p) A (θ − μ), r_φ = sqrt(2 w_φ) φ, r_lim = sqrt(2 w_lim) (θ_d − clamp(θ_d, lo_d, hi_d)).
//   ρ is the Cauchy loss ρ(x) = δ^2 log(1 + x/δ^2) (δ = robust_scale) against outlier keypoints.
// Units of the weights (App. D rescaled): the paper's 2D residuals are pixels of the 368 x 368
// person crop its CNN sees (Section 3.2.1), so e is measured in those units: s = 368 / crop_px
// with crop_px = 1.2 x the larger side of the confident body keypoints' bounding box (set
// FitFrame::crop_px to override). In those units App. D's 2D weight applies unchanged
// (w_2D = 1) and so does w_POF^H = 2500; w_POF^B = 22500 x 0.22 = 5000 (App. D's ratio
// w_POF / w_2D stands for orientations far more precise than stage 1's). The prior and shape
// weights multiply quantities whose scale is the prior's (the model's CMU prior A_θ, φ of unit
// variance, σ in [0, 1] per expression): w_p^B = 200 x 0.025 = 5, w_p^H = 10 x 0.1 = 1,
// w_φ = 0.01 x 1000 = 10, w_σ = 100 x 0.1 = 10. Every factor was chosen on validation seeds of
// the synthetic check (tools/fit_eval --seed 7), not on the evaluation seeds (`make eval` uses
// seed 1); reasons and numbers in docs/fit.md.
// Data weights adapt (Fitter::adapt): the 2D and POF weights are multiplied by κ_2D, κ_POF in
// [1, kappa_max] when the residuals show the data more precise than the nominal sd those
// weights stand for (removes the prior's bias on exact data; κ = 1 on noisy data).
#pragma once
#include <cmath>
#include <cstdint>

#include "core/camera.h"
#include "core/status.h"
#include "fit/lm.h"
#include "fit/source.h"

namespace mtc {
namespace fit {

struct FitFrame {
  double kp[kMaxKeypoints][2] = {};
  double kp_conf[kMaxKeypoints] = {};
  double dir[kMaxParts][3] = {};
  double dir_conf[kMaxParts] = {};
  bool upper_body = false;
  double crop_px = 0;  // 0: from the keypoints
  // The world's down direction (gravity) in the camera frame, unit, when the camera's pitch and
  // roll are known (CaptureOptions::gravity_down): the gravity prior below pulls the torso's
  // and the legs' directions towards it.
  bool has_gravity = false;
  double gravity_down[3] = {0, 1, 0};
};

struct FitWeights {  // App. D
  double w2d[kNumGroups] = {1, 1, 1, 1, 1, 1};  // torso, limb, hand L, hand R, foot, face
  double pof_body = 5000, pof_hand = 2500;  // App. D 22500 x 0.22 (see above) / 2500
  double prior_body = 5, prior_hand = 1;     // App. D 200 x 0.025 / 10 x 0.1 (see above)
  double phi = 10, sigma = 10;             // App. D 0.01 x 1000 / 100 x 0.1 (see above)
  // Gravity prior (no term of the paper; docs/fit.md "Gravity prior"), used only when the frame
  // has FitFrame::gravity_down: w_g^T (1 − g · P̃_torso) + w_g^L Σ_legs (1 − g · P̃_leg), P̃ the
  // model's unit part directions (pelvis -> neck reversed: mid-shoulder -> mid-hip; hip -> knee,
  // knee -> ankle), g the world's down direction in the camera frame.
  double gravity_torso = 0, gravity_legs = 0;
  // Joint-limit term (no term of the paper; docs/e2e.md "Joint limits in stage 2"): w_lim times
  // the squared excess of each free body dof θ_d beyond the source's box [lo_d, hi_d]
  // (KeypointSource::body_limits: the model's limits, radians), a squared hinge: zero inside the
  // box, smooth (C¹) at its edges, so it steers the fit off anatomically reversed poses (a knee
  // bent forward) without biasing poses within the limits. 0: the term is off and adds no rows.
  double limits_body = 0;
  // Bounds of the expression coefficients σ (each basis is meant for σ in [0, 1]): a bounded
  // σ_k enters the model as clamp(x_k, sigma_min, sigma_max); while x_k is outside, its data
  // Jacobian column is zero and R_σ (on x_k itself) pulls it back, so the solution's σ lies in
  // the bounds and the LM stays unconstrained (a projection through the parameterisation).
  // The defaults leave σ unbounded; `mtc capture` bounds it to [0, 1] for ARKit weights.
  double sigma_min = -HUGE_VAL, sigma_max = HUGE_VAL;
  double robust_scale = 20;   // δ of the Cauchy loss, 368-crop px
  // Stage 2 of the cold start (torso + limbs) multiplies w_p^B by this (prior annealing as in
  // SMPLify: a stiffer prior while the limbs are placed steers them away from anatomically
  // reversed minima, e.g. an arm twisted by π with the elbow bent backwards, which reproject
  // and orient the parts alike); the final stage uses w_p^B itself.
  double limb_stage_prior_boost = 4;  // chosen on validation seed 7 (docs/fit.md)
  double min_confidence = 0.1;
  double crop_size = 368;
  // Weights equal to the inverse measurement variances (maximum a posteriori under Gaussian
  // noise and a prior that is the true pose distribution): 2D noise sd SIGMA_2D in 368-crop px
  // per coordinate, part-orientation noise SIGMA_DEG (angle about a random perpendicular axis):
  //   w_2D = 1 / (2 sigma_2d^2), w_POF = 2 / sigma_rad^2, w_p = 1/2, w_phi = 1/2.
  // App. D's weights correspond to far more accurate orientations than 2D keypoints (w_POF /
  // w_2D = 22500); this profile is for measurements whose noise is known (the synthetic checks).
  static FitWeights matched_to_noise(double sigma_2d_crop_px, double sigma_deg);
  // The profile for stage 1's real measurements (`mtc capture`): the body's part orientations
  // come from BlazePose's world landmarks, whose limb depths are off by 100-200 mm on rendered
  // footage (docs/e2e.md), far more than the 5 degrees the defaults were chosen for. So POF^B
  // weighs 10 x less (w_POF^B = 500) and the body prior 4 x more (w_p^B = 20); the rest as the
  // defaults. Chosen on the e2e benchmark's tuning part with a prior not learnt from the tuning
  // motion (docs/fit.md, "Weights for real measurements").
  // With a known gravity (FitFrame::has_gravity) the gravity prior weighs w_g^T = 5000 on the
  // torso and w_g^L = 100 on each leg segment, also chosen on the tuning part (docs/e2e.md).
  static FitWeights for_landmark_nets();
};

struct FitOptions {
  FitWeights weights;
  LmOptions lm_stage[3];    // torso, limbs, full (cold start)
  LmOptions lm_warm;        // full objective from the previous frame
  bool estimate_shape = true;
  // Data weights from the residuals' evidence (Fitter::adapt): after the full stage, up to
  // adapt_rounds re-solves with the 2D / POF weights multiplied by kappa = (s0 / s)^2 in
  // [1, kappa_max] (s the robust residual sd, s0 the nominal sd App. D's weight stands for).
  int adapt_rounds = 3;
  double kappa_max = 100;
  // Fixed multipliers instead (> 0: no adaptation), e.g. to re-solve another fit's objective.
  double kappa_2d = 0, kappa_pof = 0;
  FitOptions();
};

struct FitReport {
  LmSummary stage[3];
  int stages_run = 0;
  double cost = 0;
  double rms_reproj_px = 0;     // over the 2D keypoints used, image px
  double median_reproj_px = 0;  // median of the same per-keypoint distances
  double median_reproj_noface_px = 0;  // the same median without the face landmarks
  bool converged = false;
  double kappa_2d = 1, kappa_pof = 1;  // data-weight multipliers of the final objective
  int adapt_rounds = 0;                 // re-solves run by the adaptation
};

class Fitter {
 public:
  Fitter() = default;
  ~Fitter();
  Fitter(const Fitter&) = delete;
  Fitter& operator=(const Fitter&) = delete;
  // Plans every buffer for SOURCE (which must outlive the fitter). Allocates once.
  Status init(KeypointSource* source, const PinholeCamera& cam);
  void set_camera(const PinholeCamera& cam) { cam_ = cam; }

  // Cold start: closed-form global rotation/translation from the torso, then the three stages
  // from the neutral pose (θ = 0 except the root; φ as given in psi, σ = 0). psi in/out.
  Status fit_cold(const FitFrame& f, const FitOptions& o, double* psi, FitReport* rep);
  // Warm start from psi (e.g. the previous frame's result): the full objective only.
  Status fit_warm(const FitFrame& f, const FitOptions& o, double* psi, FitReport* rep);
  // Closed-form root rotation θ_0 and translation t from the torso parts and keypoints.
  void init_global(const FitFrame& f, double* psi);
  // Closed-form wrist rotation of each seen hand from its palm parts (wrist -> finger bases),
  // Wahba's problem as for the root; the fingers are left as they are.
  void init_hands(const FitFrame& f, double* psi);

  // The problem of the last stage run (for tests), or null before the first fit.
  LmProblem* problem();
  // Sets up stage STAGE (0 torso, 1 limbs, 2 full) at psi (kept by reference: the inactive
  // parameters are read from it) and writes its active parameters to x; for the Ceres
  // comparison and tests. Returns the problem (owned by the fitter).
  LmProblem* prepare_stage(int stage, const FitFrame& f, const FitOptions& o, double* psi,
                           double* x);
  const PinholeCamera& camera() const { return cam_; }
  KeypointSource* source() const { return src_; }

 private:
  friend class FitProblem;
  Status run_stage(int stage, const FitFrame& f, const FitOptions& o, const LmOptions& lm,
                   double* psi, LmSummary* sum, double kappa_2d = 1, double kappa_pof = 1);
  Status adapt(const FitFrame& f, const FitOptions& o, const LmOptions& lm, double* psi,
               FitReport* rep);
  KeypointSource* src_ = nullptr;
  PinholeCamera cam_;
  LmSolver solver_;
  class FitProblem* prob_ = nullptr;
};

// A warm-started fit that did not converge and leaves an RMS reprojection error above this
// (image px, FitReport::rms_reproj_px) has lost the person: it is restarted cold
// (SequenceFitter, capture::Capture).
constexpr double kLostReprojPx = 20;

// Sequences: frame 0 cold, then warm from the previous frame; φ is estimated over the first
// shape_frames frames (averaged), then shared and held fixed.
class SequenceFitter {
 public:
  Status init(KeypointSource* source, const PinholeCamera& cam, int shape_frames = 5);
  Status fit(const FitFrame& f, const FitOptions& o, double* psi_out, FitReport* rep);
  void reset() {
    frame_ = 0;
    for (double& v : phi_sum_) v = 0;
  }

 private:
  Fitter fitter_;
  int shape_frames_ = 5, frame_ = 0, num_params_ = 0, num_shape_ = 0, col_phi_ = 0;
  double psi_[kMaxParams] = {}, phi_sum_[model::kMaxShape] = {};
};

}  // namespace fit
}  // namespace mtc
