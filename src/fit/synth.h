// fit/synth.h — synthetic ground truth for the fitting checks (issue: "make measurements from the
// model itself"): sample Ψ (pose from the source's prior, random shape, camera 2–5 m away),
// project keypoints and take part orientations with noise (px, degrees), and score a fit by
// root-aligned MPJPE. Seeded (core/prng.h); used by tests/test_fit.cpp and tools/fit_eval.
// Units: px for 2D, radians inside, millimetres for the reported errors.
#pragma once
#include "core/camera.h"
#include "core/prng.h"
#include "fit/fitter.h"
#include "fit/model_source.h"
#include "fit/skeleton.h"

namespace mtc {
namespace fit {

struct SynthOptions {
  double noise_px = 2.0;      // sd of each 2D coordinate
  double noise_deg = 5.0;     // sd of the angle a part orientation is turned by
  double dist_lo = 2.0, dist_hi = 5.0;  // camera distance of the pelvis, metres
  double pose_scale = 1.0;    // θ ~ N(0, (pose_scale sd)^2), clipped at 2 sd
  double shape_sd = 1.0;      // φ ~ N(0, shape_sd^2)
  double yaw_deg = 60;        // root yaw uniform in ±yaw_deg (0 = facing the camera)
  double outlier_frac = 0;    // fraction of 2D keypoints moved by 30-80 px
  bool upper_body = false;    // drop leg keypoints/parts and pose the legs/torso down
  double expr_max = 0.5;      // body model: σ_k uniform in [0, expr_max]
};

// Samples a ground-truth psi for SKEL under CAM.
void synth_sample(const SkeletonSource& skel, const PinholeCamera& cam, const SynthOptions& o,
                  Prng& rng, double* psi);
// Samples a ground-truth psi for the body model: body pose = one of the model's CMU frames held
// out of its prior's training set, hands from the hand prior (mean + N(0, 1) in its whitened
// space is not available, so mean + N(0, 0.15 rad)), root, shape and camera as synth_sample.
void synth_sample_model(const ModelSource& src, const PinholeCamera& cam, const SynthOptions& o,
                        Prng& rng, double* psi);
// Measurements of psi: keypoints inside the image are seen (confidence 1), the rest not.
void synth_measure(KeypointSource& skel, const PinholeCamera& cam, const double* psi,
                   const SynthOptions& o, Prng& rng, FitFrame* f);

struct JointErrors {
  // mean over the 13 body joints the keypoints place (hips, knees, ankles, head, shoulders,
  // elbows, wrists) of |(J − J_root) − (Ĵ − Ĵ_root)|, root = mid-hip
  double body_mm = 0;
  double hand_mm = 0;  // mean over the seen hands' 20 joints, each hand aligned at its wrist
  int hands_scored = 0;  // hands with all 21 keypoints in view (the others are unmeasured)
  double body_scaled_mm = 0;  // body_mm after the best uniform scale about the root
  double upper_mm = 0;        // as body_mm over head, shoulders, elbows, wrists only
  // The paper's protocol for monocular fits (Section 4.3, Panoptic evaluation): "due to the
  // scale-depth ambiguity ... we align the depth of root joint to the ground truth by scaling
  // our result along the ray directions from the camera center", then root-aligned MPJPE.
  // A person s times larger and s times farther projects to the same keypoints and part
  // orientations, so the absolute size (a direction of φ) is not observable from one view;
  // body_mm above keeps that unobservable size error, body_da_mm removes it with the scale
  // z_true / z_fit of the root (mid-hip) depth, fixed by the truth, not fitted to the errors.
  double body_da_mm = 0;
  double upper_da_mm = 0;     // upper_mm under the same depth alignment
  double depth_scale = 1;     // z_true / z_fit of the mid-hip
  bool face_scored = false;   // all face keypoints in view
  double expr_rmse = 0;       // RMS of σ_fit − σ_true over the model's expression coefficients
  double hand_da_mm = 0;      // hand_mm under the same depth alignment (the fit scaled by it)
};
// Convergence of a cold fit, as `make eval` and the tests count it: the same objective (FO with
// the cold fit's final data-weight multipliers REP.kappa_*) minimised from the ground truth
// TRUTH (up to 200 LM iterations) gives the minimum nearest the truth, cost *ref_cost; the cold
// fit converged when its final cost is no higher than (1 + 1e-3) x that (+1e-9): it found that
// minimum or a lower one, not a worse local minimum.
Status reached_reference(Fitter& fitter, const FitFrame& f, const FitOptions& fo,
                         const FitReport& rep, const double* truth, bool* converged,
                         double* ref_cost = nullptr);

JointErrors joint_errors(KeypointSource& skel, const double* psi_fit, const double* psi_true,
                         const FitFrame& measured);

}  // namespace fit
}  // namespace mtc
