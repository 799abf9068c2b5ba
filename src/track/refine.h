// track/refine.h — stage 3, the texture-based temporal refinement of paper Sec. 3.4
// (Eqs. 3.12–3.16): given the refined parameters Ψ_i^+ of frame i and stage 2's Ψ_{i+1},
//   T_i       = T(I_i, M(Ψ_i^+))                       Eq. 3.12 (render::TextureMapper::extract)
//   f_{i+1}   = f(R(M(Ψ_{i+1}), T_i), I_{i+1})          Eq. 3.13 (flow::VertexFlowTargets)
//   Ψ_{i+1}^+ = argmin F_tex + F_Δz + F_POF + F^F       Eq. 3.16 (fit::LmSolver), from Ψ_{i+1}
//
// Frames and units
//   - Ψ as model/body_model.h (θ axis-angle radians, t camera-frame metres); images RGB8
//     pixels as core/image.h, both frames of the camera given to init() (same size).
//   - Observations are stage 2's fit::FitFrame in the layout given to init() (fit/source.h,
//     normally fit::ModelSource's): part orientations dir/dir_conf (camera frame, unit) and 2D
//     keypoints kp/kp_conf (image px). The tracker maps every layout keypoint to model keypoints
//     (model/body_model.h numbering) through layout.meas_kind/side/row.
//   - F_tex (Eq. 3.14) in image pixels: Σ_n |Π(v_n^+) − v'_n|² over a fixed subsample of the
//     mesh vertices (every vertex_stride-th vertex index) that are visible at Ψ_{i+1} and pass the
//     forward–backward flow check; each term weighted by vertex_stride so the subsampled sum
//     stands for the full sum over all vertices the paper uses.
//   - F_Δz (Eq. 3.15): w_Δz Σ_m (J_m^{+z}(i+1) − J_m^z(i))² over the 22 body joints, z in
//     CENTIMETRES (the paper's Adam model is in cm, w_Δz = 0.25 from App. D applies to cm).
//     Optional (w_dz_rel > 0, not in the paper): the same on pelvis-relative depths, joints 1..21.
//   - F_POF (Eq. 3.5 and its hand versions, inside 3.16): Σ_parts w_g c_p (1 − P̂_p · P̃_p), with
//     w_g = 25 for body parts (torso, limbs, feet), 1 for left-hand and 1 for right-hand parts
//     (App. D: "weights 25, 1, 1"). Upper-body frames (FitFrame::upper_body): the layout's
//     down parts point along camera +y with confidence 1 (Section 4.5, as stage 2 does).
//   - F^F (Eq. 3.9 inside 3.16): w_F Σ_f c_f |Π(K_f^+) − k̂_f|², image pixels, over the layout's
//     face keypoints (Group::kFace). Optionally (w_2d_body > 0, not in the paper) the same term over
//     the body keypoints (torso, limbs, feet; no legs in upper-body frames) as an anchor against
//     drift of the recursion.
//   - Free parameters: θ of the 22 body joints (root included), θ of each hand's joints (those
//     whose layout joint_stage >= 0) when that hand has an observed POF part, and t. Shape φ is
//     taken from Ψ_i^+ (φ_{i+1}^+ = φ_i^+), expression σ and the other θ stay at stage 2's values.
//   Terms NOT in the paper (each measured in docs/track.md with tools/track_eval; 0 turns it off):
//   - F_Δz,rel (w_dz_rel = 2 cm^-2): the same smoothness on pelvis-relative depths, joints 1..21.
//     F_tex sees only x, y, and the absolute F_Δz (0.25) lets each limb's depth follow the noisy
//     POF measurement; 94 % of the synthetic pelvis-aligned acceleration error is that depth
//     (31 of 38 mm/frame², track_eval --breakdown).
//   - F_s2 (w_stage2 = 4 cm^-2): w Σ_{m=0..21} |J_m − J_m(Ψ_{i+1})|² (stage 2's 3D joints, camera
//     frame). The recursion otherwise drifts (T_i extracted with a misaligned Ψ_i^+ carries the
//     error into frame i+1; with better flow and 2 rounds the absolute MPJPE went 56 → 108–139 mm
//     on the synthetic video): a weak pull towards the per-frame estimate, a complementary filter.
//   - Joints without image evidence: body joint m > 0 whose parent's subtree has fewer than
//     min_joint_evidence F_tex vertices (by main skinning joint) gets the smoothness
//     w_dxy_unseen Σ |J_m − J_m(i)|² in x, y, z (256 cm^-2): arms and legs below franck.mp4's frame
//     have no flow, and freed on the weak POF / F_Δz terms alone they swung 6x more than stage 2
//     (wrists 450 mm/frame²). w_dxy_unseen = 0: the paper's (no such term). 64 -> 256 after the
//     stage-1 ROI changes of session 3 (franck 0-299 inside the frame −26 % -> −40 %; frames 288-587
//     −43.2 % both; synthetic seeds 1-3 within 0.4 points): docs/track.md.
//   - Flow (TrackOptions()): full resolution, 7 px Gaussian window, instead of half resolution
//     and OpenCV's 15 px box: the static background inside the window pulls the person's flow
//     towards zero (synthetic oracle: median vertex error 4.1 → 3.1 px at half resolution,
//     4.0 → 1.6 px at full resolution with 2 rounds).
//     A large person's ROI (>= 150000 px, flow.half_resolution_min_roi_px; franck at 640x480) is
//     flowed at half resolution with the same 7 px window: a quarter of the flow, and no worse
//     there (franck 640x480 inside the frame −32.1 % -> −32.5 %); smaller ROIs stay at full.
//   - Rounds (2): a second render + flow + LM at the refined estimate, for what the first flow
//     (at half resolution by default: round1_half_resolution)
//     fell short of.
//   - F_tex is robust by default (not in the paper): each vertex contributes ρ(|Π(v) − v'|²) with
//     the Cauchy ρ(s) = c² log(1 + s/c²), c = tex_robust_px, because a few percent of the flow
//     destinations are off by 5–15 px (self-occlusions, silhouettes) and squares let them pull the
//     whole body; tex_robust_px = 0 gives the paper's squares.
//   - LmSolver minimises 1/2 |r|² = F^+ exactly: r_tex = sqrt(2 w_tex stride) g (Π(v) − v'),
//     g = sqrt(ρ(s)/s) (1 for squares),
//     r_Δz = sqrt(2 w_Δz) 100 (J^z − J^z_prev), r_POF = sqrt(w_g c) (P̃ − P̂) (|P̃ − P̂|² =
//     2 (1 − P̂·P̃)), r_F = sqrt(2 w_F c) (Π(K) − k̂); the optional terms r = sqrt(2 w) 100 (...)
//     in cm like r_Δz. Row order: F_tex, F_Δz, F_Δz,rel, F_s2, unseen smoothness, F_POF, F^F.
//   Jacobians are analytic and computed here in the free columns only (the model is plain linear
//   blend skinning, model/body_model.h): a posed point y = Rg_j (x − J_j) + T_j of joint j moves
//   with θ_{k,a} of every ancestor k (self included) by ω_{k,a} × (y − T_k), ω_{k,a} = Rg_parent(k)
//   Jl(θ_k) e_a (the evaluator's convention), and with t by I. Chained with
//   PinholeCamera::project_jacobian and d(d/|d|)/dd = (I − u uᵀ)/|d|. tests/test_track.cpp checks
//   every block against central finite differences.
//
// Rounds: TrackOptions::rounds repeats (synthetic image at the current estimate, flow, LM) with
// the same T_i; rounds = 1 is the paper's single flow + refit.
//
// T_i is extracted only at the texels the synthetic image(s) of the frame read (render::
// TextureMapper::mark_needed / extract_needed), so texture() holds T_i there only; the synthetic
// image is the same as with the whole atlas. Both rasterizations cull back faces (TrackOptions::
// raster.cull_back_faces, set by TrackOptions()): the body mesh is closed and wound outwards, so
// the nearest surface is a front face along every pixel ray and culling halves the triangles
// drawn without changing the z-buffers (render/raster.h).
//
// The LM (fit::LmSolver) gets JᵀJ and Jᵀr from the problem (LmProblem::evaluate_normal), never a
// dense J: from per-joint moments, F_tex's (tex_normal_ in refine.cpp: a vertex costs O(tree
// depth), not O(columns²)) and the other terms' in the same buckets (other_moments_: every F_Δz,
// F_s2, unseen, F_POF and F^F row is G dP/dx of a point P — a joint, the difference K_b − K_a of a
// POF part, a face keypoint — so a point also costs O(depth); the same sums as from the dense J up
// to rounding; the dense J and r still come from other_rows_) (TrackOptions::tex_irls offers
// the IRLS curvature 2 w_tex stride ρ'(s) KᵀK, K = dΠ(v)/dx, for F_tex instead: the same gradient;
// the Gauss–Newton JᵀJ of r̃ overstates the outliers' curvature, ρ/s > ρ' across e and a positive
// square along e where ρ bends down, so its steps are short). Trial points are evaluated for r
// only (LmProblem::evaluate_residuals = evaluate_last without J): JᵀJ only where a step is
// accepted, which leaves every iterate and output byte the same; the full evaluation at an accepted
// trial point then takes the residual-only one's posed F_tex vertices, residuals and robust factors
// (tex_cache_; the same values, not formed twice). The F_tex vertices' skinning influences (weights
// w_q / Σ w, rest offsets x − J_j, their common ancestor) are formed once per round (prepare_tex_). The unknowns are ordered
// children-first (post-order of the joint tree, t last), so JᵀJ's envelope is small and the LM
// factorises it with envelope_cholesky. evaluate_last() still gives the dense J (for the tests).
//
// Memory: init() plans every buffer (rasterizer, atlas, flow, LM, Jacobians) for the camera's
// frame size; refine() allocates nothing (tests/test_track.cpp counts).
// Threads: POOL (optional) is used by the texture mapper (extraction and synthetic image in fixed
// row bands), the flow, the two meshes' rasterization (M(Ψ_i^+) and M(Ψ_{i+1}) as two tasks, the
// second also marking the texels its synthetic image reads), a later round's rasterization (two
// row bands, render::Rasterizer::rasterize) and the LM evaluation with its normal equations
// (evaluate_last_normal: 2 fixed blocks of F_tex vertices as tasks, the first with the other
// terms' rows and fewer vertices, one partial JᵀJ each, summed in task order; a residual-only
// evaluation: two fixed tasks, the other terms' rows with the first 3/8 of the F_tex vertices and
// the rest of them); every output is independent of the
// thread count (tests/test_track.cpp compares a pool of 2 with none). The LM's envelope Cholesky
// forms the dense trailing rows of JᵀJ (spine, root, t) partly on the pool (fit::LmSolver::
// set_pool; the same values); the rest of the step is single-threaded.
#pragma once
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "fit/fitter.h"
#include "fit/lm.h"
#include "fit/source.h"
#include "flow/vertex_targets.h"
#include "model/body_model.h"
#include "render/raster.h"
#include "render/texture.h"

namespace mtc {
namespace track {

struct TrackOptions {
  // F_tex uses vertices 0, k, 2k, ... (those visible and FB-checked); the flow is evaluated only
  // where their forward-backward check reads it (flow::VertexFlowTargets::vertex_stride).
  int vertex_stride = 8;
  int min_tex_vertices = 30;   // fewer usable vertices: Ψ_{i+1} is returned unchanged
  double w_tex = 1.0;          // per vertex, px^-2 (Eq. 3.14 has no weight)
  double tex_robust_px = 3.0;  // Cauchy scale of F_tex (px); 0 = plain squares as in Eq. 3.14
  // Not in the paper (an LM detail): F_tex's curvature in the LM's matrix A. false (default): the
  // Gauss–Newton JᵀJ of the residual r̃ = sqrt(2 w_tex stride ρ(s)/s) e; true: the IRLS form
  // 2 w_tex stride ρ'(s) KᵀK per vertex (K = dΠ(v)/dx; what Ceres uses for a loss with ρ'' < 0).
  // Same gradient, same minimum; IRLS reaches it in fewer iterations (many solves stop at 7-10
  // instead of the cap 15) but the better-converged estimate is not smoother: franck 0-299 inside
  // the frame −40.2 % -> −27.3 % (bar failed) with the hands free (docs/track.md "Cost").
  bool tex_irls = false;
  double w_dz = 0.25;          // Eq. 3.15, cm^-2 (App. D)
  double w_pof_body = 25;      // Eq. 3.16 body POF (App. D)
  double w_pof_hand = 1;       // Eq. 3.16 left / right hand POF (App. D)
  double w_face = 1;           // F^F, px^-2 per face keypoint (times its confidence)
  double w_2d_body = 0;        // not in the paper: stage 1's 2D body keypoints as a weak anchor, px^-2 (0 = off)
  double min_confidence = 0.1; // observations below it are dropped (as stage 2, fit::FitWeights)
  // Not in the paper: a second depth-smoothness term on depths relative to the pelvis,
  // w Σ_{m=1..21} ((J_m^z − J_0^z) − (J_m^z(i) − J_0^z(i)))², cm^-2 (0 = off): smooths the limbs'
  // depth jitter F_tex cannot see without holding back the body's depth motion.
  double w_dz_rel = 2;
  // Not in the paper: body joint m > 0 is "unseen" when fewer than min_joint_evidence F_tex
  // vertices have their main skinning joint in the subtree of m's parent; unseen joints get
  // w_dxy_unseen Σ |J_m − J_m(i)|² (x, y, z, cm^-2; 0 = off).
  int min_joint_evidence = 2;
  double w_dxy_unseen = 256;
  double w_stage2 = 4;         // not in the paper: w Σ_m |J_m − J_m(Ψ_{i+1})|², cm^-2, 22 body joints (0 = off)
  // θ of an observed hand's joints free in the LM (as the paper; false: the hands keep stage 2's θ,
  // the hand POF terms are dropped; 69 instead of up to 189 unknowns). Kept on: off, the LM costs
  // 2.5x less (7-9 vs 21 ms CPU per frame at 640x480) and franck 640x480 passes (−30.2 %), but the
  // synthetic seed 1 MPJPE gets worse than stage 2's (+0.3 mm; bar: not worse; not because of the
  // finger vertices' flow: dropping them from F_tex made it worse still). At these image sizes a
  // finger has a handful of F_tex vertices and the hand POF leaves its twist unobserved: the LM
  // took steps of 10-800 rad in those null directions and 36 % of its trial steps were rejected
  // (13 % without the hands); docs/track.md "Cost". (Measured before w_theta_prior below, which
  // gives those directions curvature.)
  bool free_hands = true;
  // Not in the paper: a prior on the free joints' θ towards stage 2's, w Σ_k |θ_k − θ_k(Ψ_{i+1})|² over
  // every joint free in the LM (axis-angle components, rad^-2; 0 = off; the root's θ too, not t).
  // Without it JᵀJ is near-singular: the hand POF (Eq. 3.5, finger bone directions) leaves each
  // finger bone's twist unobserved, a toe's θ moves no joint (F_Δz, F_s2 see joints) and only its
  // few F_tex vertices, and so on; the LM took steps of 10-1700 rad there, a third of its trial
  // steps were rejected, it always ran to its cap, and its result (and the bars) followed the
  // rounding of A. With 1000 (F_tex's cost is ~1e4-1e5 a frame) the steps stay under 0.6 rad, 15 %
  // are rejected and about half the solves stop at function_tolerance (docs/track.md "Session 6,
  // nullspace"; 1000 and 3000 were tried, 3000 failed franck 288-587 inside the frame).
  double w_theta_prior = 1000;
  int atlas_size = 512;        // UV atlas texels per side
  // Rounds of (synthetic image at the current estimate, flow, LM). 1 = the paper's single
  // flow + refit; more rounds re-render at the refined Ψ (same T_i) and refit (not in the paper).
  int rounds = 2;
  // LM iteration cap of round 1 (0 = lm.max_iterations); later rounds use lm.max_iterations.
  // Round 1's solution is only the start of round 2, which re-renders and re-flows, but capping it
  // (6, 10, 12 of 15: 21, 25, 27 instead of 30 iterations a frame) or round 2 (15/12, 15/8) made
  // franck's joints inside the frame jerkier (640x480: −30.5 % -> −24.0 to −28.5 % in track_eval
  // capture) while the synthetic rows stayed within a point: off (docs/track.md "Per-round LM budget";
  // measured with the cap at 15, before w_theta_prior).
  int round1_max_iterations = 0;
  // Not in the paper: round 1's flow at half resolution (later rounds at flow's resolution): round 2
  // re-renders at round 1's estimate and re-flows at full resolution what round 1 left. On in
  // TrackOptions() (with rounds >= 2): a quarter of round 1's flow, stage 3 about 12 % less CPU on
  // the synthetic bench; make eval-track-bars still passes every row, franck 288–587 inside the
  // frame −42.2 % -> −31.4 % being the row that lost most (docs/track.md "Session 5, sweep").
  bool round1_half_resolution = false;
  flow::TargetOptions flow;    // full resolution, 7 px Gaussian window by default (TrackOptions())
  fit::LmOptions lm;
  render::RasterOptions raster;
  TrackOptions();
  // The "fast" preset (`mtc capture --track fast`): flow at half resolution with a 5 px Gaussian
  // window and one round (the paper's single flow + refit), everything else as the defaults
  // ("accurate"). About 3x cheaper (make bench-track at 640x480, 2 threads: 13 vs 38 ms per frame
  // on an idle machine), but its jitter reduction has less margin: docs/track.md "Presets".
  static TrackOptions fast();
};

struct TrackReport {
  int visible = 0;       // vertices visible at Ψ_{i+1}
  int flow_kept = 0;     // of those with index 0, k, 2k, ... (vertex_stride), kept by the forward-backward check
  int tex_vertices = 0;  // used by F_tex (subsample of the kept)
  int pof_parts = 0;     // body + hand parts in F_POF
  int face_points = 0;   // keypoints in F^F
  int body_points = 0;   // body keypoints of the 2D anchor (w_2d_body > 0)
  int free_params = 0;   // LM unknowns (3 per free joint + 3)
  int unseen_joints = 0; // body joints given the x, y, z smoothness (no F_tex evidence; w_dxy_unseen > 0)
  bool refined = false;  // false: too few vertices, Ψ_{i+1} returned as is
  fit::LmSummary lm;     // of the last round
  int lm_iterations = 0; // over all rounds
  int half_res_flows = 0; // rounds whose flow ran at half resolution (flow.downscale 2 or flow.half_resolution_min_roi_px)
  // wall-clock ms of the phases, summed over rounds: texture T_i (skinning + raster of M(Ψ_i^+),
  // in parallel with the first round's skinning + raster of M(Ψ_{i+1}) + texels to extract, then
  // the extraction), synthetic image (render; later rounds also skinning + raster + texels to
  // extract), flow (both directions + FB check), LM
  double ms_texture = 0, ms_synth = 0, ms_flow = 0, ms_lm = 0;
  double ms_lm_eval = 0;  // of ms_lm: residuals and Jacobians (the rest: normal equations, Cholesky)
  int lm_evaluations = 0;           // full evaluations (r, JᵀJ, Jᵀr) over all rounds
  int lm_residual_evaluations = 0;  // residual-only evaluations at trial points (fit::LmProblem::evaluate_residuals)
  double cpu_ms_lm = 0;  // CPU time of the calling thread in the LM (all of it without a pool; diagnostics)
  double cpu_ms_flow = 0, cpu_ms_flow_all = 0;  // CPU time in the flow: the calling thread's, the process's (diagnostics)
};

class Tracker {
 public:
  static constexpr int kMaxFree = 3 * model::kNumJoints + 3;

  // MODEL must outlive the tracker; LAYOUT (copied) says what the observations of refine() are.
  // The only allocating call. POOL (optional) is used by the texture mapper and flow.
  Status init(const model::BodyModel* model, const fit::Layout& layout, const PinholeCamera& cam, int max_width,
              int max_height, const TrackOptions& opt = TrackOptions(), ThreadPool* pool = nullptr);

  // One step of the recursion: PREV_FRAME = I_i with its refined parameters PREV_PSI_PLUS =
  // Ψ_i^+, FRAME = I_{i+1} with stage 2's PSI_STAGE2 = Ψ_{i+1}; OBS = stage 2's measurements of
  // frame i+1 in the layout (nullptr: no F_POF, no F^F). Writes Ψ_{i+1}^+ to PSI_PLUS_OUT (may
  // alias neither input).
  Status refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                TrackReport* report = nullptr);

  // Buffers of the last refine(), for overlays and tests.
  const ImageU8& synthetic() const { return synth_; }          // R(M(Ψ_{i+1}), T_i)
  const render::TextureAtlas& texture() const { return atlas_; }  // T_i
  const flow::VertexFlowTargets& flow_targets() const { return targets_; }  // ROI of the last flow
  // F_tex of the last round: vertex ids and their flow destinations v' (px, [n][2]).
  int num_tex_vertices() const { return n_tex_; }
  const int* tex_vertex_ids() const { return tex_ids_.data(); }
  const double* tex_destinations() const { return tex_dest_.data(); }

  // The last round's LM problem (for the Jacobian test): sizes, the free vector of PARAMS, and
  // r(x), J(x) (m x n row-major, may be nullptr). Valid after a refine() that refined.
  int last_num_residuals() const;
  int last_num_parameters() const { return 3 * n_free_joints_ + 3; }
  // x = (θ of free_joint(0), ..., θ of free_joint(num_free_joints() - 1), t); joints in post-order.
  int num_free_joints() const { return n_free_joints_; }
  int free_joint(int s) const { return free_joint_[s]; }
  void pack(const model::Params& params, double* x) const;
  bool evaluate_last(const double* x, double* r, double* J);
  // The same r and, instead of J, the lower triangle of A = JᵀJ (n x n, row-major) and g = Jᵀr,
  // formed from each F_tex vertex's compact Jacobian (what the LM uses; equals evaluate_last's
  // J up to rounding).
  bool evaluate_last_normal(const double* x, double* r, double* A, double* g);

 private:
  class Problem;
  friend class Problem;
  void mesh_view(const double* verts, render::MeshView* mv) const;
  // Posed point, Jacobian in the free columns (3 rows, stride nf); uses fk_ state.
  void add_vertex_(int v, double weight, double* X, double* dX, uint8_t* mark = nullptr) const;
  // F(j, w_q, Σ w, d) for each skinning influence q of vertex v with a nonzero weight: its joint j,
  // its weight and the vertex's weight sum (as doubles, for the caller's own w_q / Σ w), and the
  // rest offset d = x − J_j of the shaped rest vertex (model frame, metres).
  template <class F>
  void for_each_influence_(int v, F&& f) const;
  void add_joint_(int m, double weight, double* X, double* dX, uint8_t* mark = nullptr) const;
  int take_columns_(uint8_t* mark, int* cols) const;
  void prepare_tex_();
  int vertex_sparse_(int i, double* X, int* slots, double (*D)[3][3], bool jac) const;
  int vertex_partial_(int i, double* X, int* lca, int* slots, double (*D)[3][3], bool have_x) const;
  double tex_residual_(int i, const double X[3], double r2[2], double w[3], double e[2]) const;
  int tex_vertex_(int i, double* r2, int* cols, double* J2) const;
  bool tex_rows_(int i0, int i1, double* r, double* J) const;
  // R_OTHER non-null: the other terms' rows too (other_moments_, their residuals into R_OTHER).
  bool tex_normal_(int i0, int i1, double* r, double* A, double* g, double* moments, double* partial_acc,
                   uint8_t* partial_touched, double* r_other = nullptr);
  static constexpr int kMomentsPerJoint = 33;  // S0, S1, S2 (3 x 3), b0, b1 of tex_normal_
  static constexpr int kPartialPerPair = 18;   // U, V (3 x 3) per (partial joint, c) of tex_normal_
  // evaluate_last's task 0 takes the other rows and n_tex_ * kTexShare0 / 256 of the F_tex vertices,
  // task 1 the rest (fixed: thread-count independent).
  static constexpr int kTexShare0 = 96;
  // Per F_tex vertex of the round (prepare_tex_): skinning influences with a nonzero weight (joint,
  // w_q / Σ w, rest offset x − J_j in the model frame) and their lowest common ancestor.
  struct TexInfluences {
    int n = 0, lca = 0;
    int j[model::kMaxInfluences] = {};
    double w[model::kMaxInfluences] = {}, d[model::kMaxInfluences][3] = {};
  };
  std::vector<TexInfluences> tex_infl_;
  // The last residual-only evaluation's F_tex values at x = tex_cache_x_ (valid: tex_cache_ok_):
  // posed X, r, the factor W and e of tex_residual_ and its return value. forward_ sets
  // tex_cache_hit_ for a full evaluation at the same x (the LM's accepted trial points), and
  // tex_normal_ then takes them instead of posing and projecting each vertex again.
  struct TexPoint {
    double X[3] = {}, r2[2] = {}, w[3] = {}, e[2] = {}, k = 0;
  };
  mutable std::vector<TexPoint> tex_cache_;  // written by tex_vertex_ (each task its own vertices)
  double tex_cache_x_[kMaxFree] = {};
  bool tex_cache_ok_ = false, tex_cache_hit_ = false;
  double s_tex_ = 0;  // sqrt(2 w_tex vertex_stride): F_tex's residual scale (tex_residual_)
  bool other_rows_(double* r, double* J);
  // The same rows' (A, g) as moments into a block of tex_normal_ (other_moments_ in refine.cpp; r
  // from other_rows_). A point term: weight W of a posed point Y that moves with θ of J and its
  // ancestors (J = -1: with t only); JOINT: a posed joint (else a skinning influence of a vertex).
  struct PointTerm {
    int j;
    bool joint;
    double w, y[3];
  };
  // One block's accumulators of tex_normal_: moments, (partial joint, c) sums, A and g.
  struct MomentSink {
    double* mom;
    bool* btouched;
    double* pacc;
    uint8_t* ptouched;
    double *A, *g;
    double* bucket(int c) const;
  };
  bool other_moments_(double* r, const MomentSink& S);
  int point_terms_(int k, bool joints_at_self, PointTerm* out) const;
  void point_normal_(const PointTerm* pa, int na, const PointTerm* pb, int nb, const double Q[9], const double b[3],
                     const MomentSink& S) const;
  std::vector<PointTerm> kp_terms_;     // other_moments_: the point terms of the frame's keypoint slots
  int kp_t0_[fit::kMaxKeypoints] = {}, kp_tn_[fit::kMaxKeypoints] = {};  // slot s: kp_terms_[kp_t0_[s] ..][kp_tn_[s]]
  static constexpr int kTexBlocks = 2;  // F_tex blocks of evaluate_last_normal (fixed, each its own partial)
  static constexpr double kOtherRowsVertices = 1.2;  // block 0 has this many F_tex vertices fewer per other-rows point
  ThreadPool* pool_ = nullptr;
  std::vector<uint8_t> chunk_ok_;
  std::vector<double> tex_part_;        // kTexBlocks partials (A [n x n], g [n]) of evaluate_last_normal
  std::vector<int> other_nz_, other_cand_;  // other_rows_: a row's nonzero / candidate columns
  std::vector<double> other_val_;          // and its values, [3][kMaxFree] (up to 3 rows)
  std::vector<uint8_t> pmark_, kmark_;     // free joints touched by pjac_ [joints], kjac_ [K][joints]
  std::vector<double> moments_;         // kTexBlocks x joints x kMomentsPerJoint (tex_normal_)
  std::vector<double> partial_acc_;     // kTexBlocks x joints x joints x kPartialPerPair (tex_normal_)
  std::vector<uint8_t> partial_touched_;  // kTexBlocks x joints x joints
  void forward_(const double* x, bool want_jac);

  const model::BodyModel* m_ = nullptr;
  fit::Layout layout_;
  PinholeCamera cam_;
  TrackOptions opt_;
  model::Evaluator ev_;
  model::Evaluator ev_tex_;             // M(Ψ_i^+), in a task beside ev_'s first-round mesh
  render::Rasterizer raster_;           // M(Ψ_{i+1}) (or the round's estimate): the synthetic image
  render::Rasterizer raster_tex_;       // M(Ψ_i^+) over I_i: the z-buffer of the texture T_i (depth_only)
  render::TextureMapper mapper_;
  render::TextureAtlas atlas_;
  flow::VertexFlowTargets targets_;
  fit::LmSolver lm_;
  ImageU8 synth_;
  int V_ = 0, max_tex_ = 0;
  std::vector<float> uv_flipped_;       // model UVs with v down (render/texture.h)
  std::vector<double> verts_;           // [V][3] scratch mesh (the synthetic image's)
  std::vector<double> verts_tex_;       // [V][3] M(Ψ_i^+), camera frame
  std::vector<uint8_t> need_;           // atlas texels R(M_{i+1}, T_i) reads (render/texture.h)
  std::vector<double> shaped_;          // rest mesh with φ, σ of the frame [V][3], model frame
  std::vector<int> expr_slot_;          // vertex -> row of the expression basis or -1
  std::vector<double> vpx_, dest_;      // [V][2]
  std::vector<uint8_t> vis_, ok_;       // [V]
  std::vector<int> tex_ids_;            // selected vertex ids
  std::vector<int> main_joint_;         // [V] joint of the largest skinning weight
  std::vector<double> tex_dest_;        // their flow destinations [n][2]
  double prev_jz_[model::kNumBodyJoints] = {};  // J_m^z(i), metres
  double s2_j_[model::kNumBodyJoints][3] = {};   // J_m(Ψ_{i+1}) of stage 2, camera frame, metres
  double s2_theta_[model::kNumJoints][3] = {};   // θ of stage 2's Ψ_{i+1} (w_theta_prior)
  int n_prior_ = 0;                              // free joints with θ prior rows (all of them, or 0)
  double prev_j_[model::kNumBodyJoints][3] = {};  // J_m(i), camera frame, metres
  int unseen_[model::kNumBodyJoints] = {}, n_unseen_ = 0;  // joints without F_tex evidence (w_dxy_unseen)
  // Forward kinematics at the current x: rest joints J(φ) (model frame), global rotations,
  // joint positions (camera frame), world rotation axes ω [62][3 axes][3].
  double jrest_[model::kNumJoints][3] = {}, rg_[model::kNumJoints][9] = {}, tj_[model::kNumJoints][3] = {};
  double omega_[model::kNumJoints][3][3] = {};
  int anc_[model::kNumJoints][model::kNumJoints] = {}, nanc_[model::kNumJoints] = {};  // self first
  // Free joints of this frame: slot_[j] = index among them or -1.
  int free_joint_[model::kNumJoints] = {}, slot_[model::kNumJoints] = {}, n_free_joints_ = 0;
  bool joint_can_free_[model::kNumJoints] = {};
  int post_order_[model::kNumJoints] = {};  // joints, each after its descendants (root last)
  // Layout keypoint k = Σ_q kpw_[k][q] · model keypoint kpm_[k][q] (q < kpn_[k]; kpn_ 0: unmapped),
  // each model keypoint in turn Σ joint terms + Σ vertex terms (BodyModel::keypoint_*_terms).
  int kpm_[fit::kMaxKeypoints][2] = {}, kpn_[fit::kMaxKeypoints] = {};
  double kpw_[fit::kMaxKeypoints][2] = {};
  // Observations of the frame: parts (layout indices of m and n as keypoint slots, P̂, sqrt(w c)),
  // face points (slot, k̂, sqrt(2 w c)), keypoint slots to evaluate.
  int part_a_[fit::kMaxParts] = {}, part_b_[fit::kMaxParts] = {}, n_parts_ = 0;
  double part_dir_[fit::kMaxParts][3] = {}, part_w_[fit::kMaxParts] = {};
  int face_slot_[fit::kMaxKeypoints] = {}, n_face_ = 0;
  double face_px_[fit::kMaxKeypoints][2] = {}, face_w_[fit::kMaxKeypoints] = {};
  int kp_ids_[fit::kMaxKeypoints] = {}, kp_slot_[fit::kMaxKeypoints] = {}, n_kp_ = 0;
  std::vector<double> kp_, kjac_;       // [K][3], [3K][kMaxFree]
  std::vector<double> pjac_;            // one point's Jacobian [3][kMaxFree]
  int n_tex_ = 0;
  model::Params base_;                  // the fixed parameters during the LM
  model::Params cur_;                   // base_ with the free values of the current x
};

}  // namespace track
}  // namespace mtc
