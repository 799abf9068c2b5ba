// track/options.h — the options of stage 3 (paper Sec. 3.4) and its two presets.
// One line per option; why each default is what it is, with the measurement behind it, is in the
// named section of docs/track.md. Units: weights of image terms per px², of 3D terms per cm², of
// the θ prior per rad².
#pragma once

#include "fit/lm.h"
#include "flow/vertex_targets.h"
#include "render/raster.h"

namespace mtc {
namespace track {

// 3D terms are in centimetres: the paper's Adam model is in cm, and App. D's weights apply to cm.
constexpr double kCmPerM = 100.0;

struct TrackOptions {
  // F_tex (Eq. 3.14), docs/track.md "F_tex"
  int vertex_stride = 8;        // F_tex uses vertices 0, k, 2k, ... (visible, flow-checked); each weighted by k
  int min_tex_vertices = 30;    // fewer usable vertices: Ψ_{i+1} is returned unchanged
  double w_tex = 1.0;           // weight per vertex, px^-2 (the paper gives none)
  double tex_robust_px = 3.0;   // Cauchy scale of F_tex, px; 0 = the paper's squares ("Robust F_tex")
  bool tex_irls = false;        // F_tex curvature: false Gauss–Newton of the robust residual, true IRLS ("IRLS")
  // The paper's other terms (Eqs. 3.15, 3.5, 3.9 in 3.16; App. D weights), docs/track.md "The terms"
  double w_dz = 0.25;           // F_Δz (Eq. 3.15), cm^-2 (App. D)
  double w_pof_body = 25;       // F_POF body parts (Eq. 3.5 in 3.16, App. D)
  double w_pof_hand = 1;        // F_POF left / right hand parts (App. D)
  double w_face = 1;            // F^F (Eq. 3.9 in 3.16), px^-2 per face keypoint, times its confidence
  double min_confidence = 0.1;  // observations below it are dropped (as stage 2, fit::FitWeights)
  // Terms the paper does not have (0 turns each off), docs/track.md "Departures from the paper"
  double w_2d_body = 0;         // 2D body keypoints as an anchor, px^-2 ("Body 2D anchor"; off)
  double w_dz_rel = 2;          // F_Δz on pelvis-relative depths, joints 1..21, cm^-2 ("Pelvis-relative depth")
  double w_stage2 = 4;          // pull of the 22 body joints to stage 2's J_m(Ψ_{i+1}), cm^-2 ("Pull to stage 2")
  int min_joint_evidence = 2;   // joint m is unseen below this many F_tex vertices in parent(m)'s subtree ("Unseen joints")
  double w_dxy_unseen = 256;    // x, y, z smoothness of unseen joints to frame i, cm^-2 ("Unseen joints")
  double w_theta_prior = 1000;  // prior of every free θ towards stage 2's, rad^-2 ("θ prior")
  bool free_hands = false;      // θ of an observed hand's joints free in the LM; false: held at stage 2's ("Free hands")
  // Texture, rounds and solver, docs/track.md "Rounds and flow", "Solver"
  int atlas_size = 512;         // UV atlas texels per side
  // Working resolution ("Working resolution"): stage 3 runs on the frame area-averaged by the
  // smallest power of two s that puts the person's region under this many working pixels
  // (TrackOptions(): 150000); 0 = always the frame's resolution.
  int work_max_roi_px = 0;
  int rounds = 2;               // rounds of (synthetic image, flow, LM); 1 = the paper's single refit ("Rounds and flow")
  int round1_max_iterations = 0;    // LM cap of round 1, 0 = lm.max_iterations ("Rounds and flow")
  bool round1_half_resolution = false;  // round 1's flow at half resolution (TrackOptions(): true) ("Rounds and flow")
  flow::TargetOptions flow;     // TrackOptions(): full resolution, 7 px Gaussian window ("Rounds and flow")
  fit::LmOptions lm;            // TrackOptions(): 10 iterations, envelope Cholesky ("Solver")
  render::RasterOptions raster;  // TrackOptions(): back faces culled ("Solver")

  // The "accurate" preset (`mtc capture --track accurate`, the default): docs/track.md "Presets".
  TrackOptions();
  // The "fast" preset (`mtc capture --track fast`): half-resolution flow, 5 px window, one round.
  static TrackOptions fast();
};

}  // namespace track
}  // namespace mtc
