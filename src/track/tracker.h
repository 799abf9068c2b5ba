// track/tracker.h — stage 3, the texture-based temporal refinement of paper Sec. 3.4
// (Eqs. 3.12–3.16): given the refined parameters Ψ_i^+ of frame i and stage 2's Ψ_{i+1},
//   T_i       = T(I_i, M(Ψ_i^+))                       Eq. 3.12 (render::TextureMapper::extract_needed)
//   f_{i+1}   = f(R(M(Ψ_{i+1}), T_i), I_{i+1})          Eq. 3.13 (flow::VertexFlowTargets)
//   Ψ_{i+1}^+ = argmin F_tex + F_Δz + F_POF + F^F       Eq. 3.16 (fit::LmSolver), from Ψ_{i+1}
// with the terms of track/term_*.h: F_tex (Eq. 3.14, term_texture.h), F_Δz (Eq. 3.15,
// term_depth.h), F_POF (Eq. 3.5 in 3.16, term_pof.h), F^F (Eq. 3.9 in 3.16, term_face.h), and the
// terms the paper does not have (term_regularizers.h). docs/track.md is the design document.
//
// Frames and units
//   - Ψ as model/body_model.h (θ axis-angle radians, t camera-frame metres); images RGB8 pixels as
//     core/image.h, both frames of the camera given to init() (same size).
//   - Observations are stage 2's fit::FitFrame in the layout given to init() (fit/source.h,
//     normally fit::ModelSource's): part orientations dir/dir_conf (camera frame, unit) and 2D
//     keypoints kp/kp_conf (image px). Layout keypoints map to model keypoints through
//     layout.meas_kind/side/row (track/kinematics.h, Keypoints).
//   - Free parameters: θ of the 22 body joints (root included), θ of each hand's joints (those whose
//     layout joint_stage >= 0) when that hand has an observed POF part, and t. Shape φ is taken
//     from Ψ_i^+ (φ_{i+1}^+ = φ_i^+), expression σ and the other θ stay at stage 2's values.
//
// A refine() is: extract T_i, collect the frame's observations, choose the free joints, then
// TrackOptions::rounds rounds of (synthetic image at the current estimate, flow, LM); rounds = 1 is
// the paper's single flow + refit. T_i is extracted only at the texels the synthetic images read
// (render::TextureMapper::mark_needed); both rasterizations cull back faces (the body mesh is
// closed and wound outwards, so this changes no z-buffer).
//
// The LM minimises 1/2 |r|² = F^+ with r in the order of the term list (Term below; one list gives
// every row offset). It gets JᵀJ and Jᵀr from per-joint moments (track/normal_equations.h), never a
// dense J; trial points are evaluated for r only (fit::LmProblem::evaluate_residuals), and the full
// evaluation at an accepted trial point takes the residual-only one's F_tex values. evaluate_last()
// still gives the dense J (for the tests, which check every term against finite differences).
//
// Working resolution (TrackOptions::work_max_roi_px, docs/track.md "Working resolution"): when the
// person's region is large, the texture, synthetic images and flow run on both frames area-averaged
// by a power of two s, seen by the camera with fx, fy, cx, cy divided by s, so the region stays
// under work_max_roi_px working pixels at any frame size; F_tex and every other image term stay in
// the frame's pixels (the flow's destinations are multiplied by s).
// Memory: init() plans every buffer (rasterizer, atlas, flow, LM, Jacobians) for the camera's frame
// size; refine() allocates nothing (tests/test_track.cpp counts). The rasterizers (mesh viewport,
// render/raster.h) and the flow's planes (flow/farneback.h) become resident only over the
// person's region, which the working resolution bounds.
// Threads: POOL (optional) is used for the two working frames (two tasks), by the texture mapper
// (fixed row bands), the flow, the two meshes' rasterization (M(Ψ_i^+) and M(Ψ_{i+1}) as two
// tasks), a later round's rasterization (two row bands) and the LM evaluation (2 fixed blocks of F_tex vertices as tasks, the first with the other terms'
// rows and fewer vertices, one partial JᵀJ each, summed in block order; a residual-only evaluation:
// two fixed tasks). Every output is independent of the thread count (tests/test_track.cpp compares a
// pool of 2 with none). The LM's envelope Cholesky forms the dense trailing rows of JᵀJ (spine,
// root, t) partly on the pool (fit::LmSolver::set_pool; the same values).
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
#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"
#include "track/term_depth.h"
#include "track/term_face.h"
#include "track/term_pof.h"
#include "track/term_regularizers.h"
#include "track/term_texture.h"

namespace mtc {
namespace track {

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
  int half_res_flows = 0; // rounds whose flow ran at half the frame's resolution or coarser (work_scale, flow.downscale 2 or flow.half_resolution_min_roi_px)
  int work_scale = 1;     // the working resolution: the frame scaled down by this (1, 2, 4, ...; TrackOptions::work_max_roi_px)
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

// The terms of Eq. 3.16 in the order of their rows in r (the LM sums |r|² in this order).
enum class Term : int {
  kTexture,        // F_tex, Eq. 3.14 (term_texture.h)
  kDepth,          // F_Δz, Eq. 3.15 (term_depth.h)
  kDepthRelative,  // F_Δz on pelvis-relative depths, not in the paper (term_depth.h)
  kStage2Pull,     // pull to stage 2's joints, not in the paper (term_regularizers.h)
  kUnseen,         // smoothness of unseen joints, not in the paper (term_regularizers.h)
  kPof,            // F_POF, Eq. 3.5 in 3.16 (term_pof.h)
  kFace,           // F^F, Eq. 3.9 in 3.16 (term_face.h)
  kBody2d,         // body 2D anchor, not in the paper (term_face.h)
  kThetaPrior,     // θ prior, not in the paper (term_regularizers.h)
};
constexpr int kNumTerms = 9;
const char* term_name(Term t);

// The previous frame I_i as a caller keeps it between refine() calls (Tracker::keep): area-averaged
// to the working resolution the tracker expects for the next frame, so a large person's frame is
// not kept whole (scale 1: the frame itself).
struct KeptFrame {
  ImageU8 image;  // I_i area-averaged by scale, RGB8
  int scale = 0;  // 1, 2, 4, ...; 0: nothing kept
  // Plans the image for frames up to MAX_WIDTH x MAX_HEIGHT (zero pages: resident where written).
  void reserve(int max_width, int max_height) { image.reserve(max_width, max_height, 3); }
};

class Tracker {
 public:
  static constexpr int kMaxFree = track::kMaxFree;

  // MODEL must outlive the tracker; LAYOUT (copied) says what the observations of refine() are.
  // The only allocating call. POOL (optional) is used by the texture mapper, flow and LM.
  Status init(const model::BodyModel* model, const fit::Layout& layout, const PinholeCamera& cam, int max_width,
              int max_height, const TrackOptions& opt = TrackOptions(), ThreadPool* pool = nullptr);

  // One step of the recursion: PREV_FRAME = I_i with its refined parameters PREV_PSI_PLUS =
  // Ψ_i^+, FRAME = I_{i+1} with stage 2's PSI_STAGE2 = Ψ_{i+1}; OBS = stage 2's measurements of
  // frame i+1 in the layout (nullptr: no F_POF, no F^F). Writes Ψ_{i+1}^+ to PSI_PLUS_OUT (may
  // alias neither input).
  Status refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                TrackReport* report = nullptr);
  // The same with I_i as keep() left it: the working scale is the larger of the one chosen for this
  // frame and PREV's (PREV is area-averaged further when this frame's is larger).
  Status refine(const KeptFrame& prev, const model::Params& prev_psi_plus, const ImageU8& frame,
                const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                TrackReport* report = nullptr);
  // FRAME (the camera's size) into OUT at the working scale chosen for the mesh M(PSI), or with
  // PSI null for the last refine()'s last mesh; FRAME must then be that refine()'s current frame
  // (its working copy is taken when the scales agree). Allocates nothing when OUT was reserved.
  Status keep(const ImageU8& frame, const model::Params* psi, KeptFrame* out);

  // Frees the frame-sized buffers (rasterizers, flow, synthetic image); refine() then fails
  // until init() again.
  void release_frame_buffers();

  // Buffers of the last refine(), for overlays and tests; images and the flow's ROI at the working
  // resolution (the frame scaled down by work_scale(), camera working_camera()).
  const ImageU8& synthetic() const { return synth_; }          // R(M(Ψ_{i+1}), T_i)
  const render::TextureAtlas& texture() const { return atlas_; }  // T_i
  const flow::VertexFlowTargets& flow_targets() const { return targets_; }  // ROI of the last flow
  int work_scale() const { return scale_; }
  const PinholeCamera& working_camera() const { return cam_w_; }
  // F_tex of the last round: vertex ids and their flow destinations v' (frame px, [n][2]).
  int num_tex_vertices() const { return tex_.num_vertices(); }
  const int* tex_vertex_ids() const { return tex_.vertex_ids(); }
  const double* tex_destinations() const { return tex_.destinations(); }

  // The last round's LM problem (for the Jacobian test): sizes, the rows of each term, the free
  // vector of PARAMS, and r(x), J(x) (m x n row-major, may be nullptr). Valid after a refine() that refined.
  int last_num_residuals() const { return row_layout_().first[kNumTerms]; }
  int last_num_parameters() const { return kin_.num_params(); }
  int term_first_row(Term t) const { return row_layout_().first[int(t)]; }
  int term_rows(Term t) const;
  // x = (θ of free_joint(0), ..., θ of free_joint(num_free_joints() - 1), t); joints in post-order.
  int num_free_joints() const { return kin_.num_free(); }
  int free_joint(int s) const { return kin_.free_joint(s); }
  void pack(const model::Params& params, double* x) const;
  bool evaluate_last(const double* x, double* r, double* J);
  // The same r and, instead of J, the lower triangle of A = JᵀJ (n x n, row-major) and g = Jᵀr
  // (what the LM uses; equals evaluate_last's J up to rounding).
  bool evaluate_last_normal(const double* x, double* r, double* A, double* g);

 private:
  class Problem;
  friend class Problem;
  struct RowLayout {
    int first[kNumTerms + 1];
  };
  RowLayout row_layout_() const;
  void mesh_view(const double* verts, render::MeshView* mv) const;
  // The steps of refine().
  int choose_scale_() const;
  void make_working_images_(const ImageU8& prev, int prev_scale, const ImageU8& frame);
  Status refine_(const ImageU8& prev, int prev_scale, const model::Params& prev_psi_plus, const ImageU8& frame,
                 const model::Params& psi_stage2, const fit::FitFrame* obs, model::Params* psi_plus_out,
                 TrackReport* report);
  Status start_texture_(const model::Params& prev_psi_plus, TrackReport* rep);
  void collect_observations_(const fit::FitFrame* obs, bool hand_seen[2], TrackReport* rep);
  void choose_free_joints_(const bool hand_seen[2], const model::Params& psi_stage2, TrackReport* rep);
  // PREV_W, FRAME_W: I_i and I_{i+1} at the working resolution.
  Status run_round_(int round, const ImageU8& prev_w, const ImageU8& frame_w, model::Params* psi_plus,
                    TrackReport* rep, bool* go_on);
  // The LM's evaluation: x into cur_ and the kinematics; the rows after F_tex (R, J from the first
  // of them), and their normal equations into S.
  void pose_(const double* x, bool want_jac);
  bool other_residuals_(double* r, double* J);
  bool other_normal_(double* r, MomentSink& S);
  // evaluate_last's task 0 takes the other rows and n * kTexShare0 / 256 of the F_tex vertices,
  // task 1 the rest (fixed: thread-count independent).
  static constexpr int kTexShare0 = 96;
  // evaluate_last_normal's block 0 has this many F_tex vertices fewer per other-rows point (each
  // joint, POF part and face point; a fixed estimate from callgrind counts).
  static constexpr double kOtherRowsVertices = 1.2;

  const model::BodyModel* m_ = nullptr;
  fit::Layout layout_;
  PinholeCamera cam_;
  TrackOptions opt_;
  ThreadPool* pool_ = nullptr;
  // The model and its terms.
  Kinematics kin_;
  Keypoints kp_;
  TextureTerm tex_;
  DepthTerm depth_;
  Stage2Pull pull_;
  UnseenSmoothness unseen_;
  PofTerm pof_;
  FaceTerm face_, body2d_;
  ThetaPrior prior_;
  PointRows point_rows_;
  NormalEquations normal_;
  std::vector<uint8_t> chunk_ok_;
  // Images, meshes, texture and flow.
  model::Evaluator ev_;
  model::Evaluator ev_tex_;             // M(Ψ_i^+), in a task beside ev_'s first-round mesh
  render::Rasterizer raster_;           // M(Ψ_{i+1}) (or the round's estimate): the synthetic image
  render::Rasterizer raster_tex_;       // M(Ψ_i^+) over I_i: the z-buffer of the texture T_i (depth_only)
  render::TextureMapper mapper_;
  render::TextureAtlas atlas_;
  flow::VertexFlowTargets targets_;
  fit::LmSolver lm_;
  ImageU8 synth_;
  // The working resolution of this refine(): the frame area-averaged by scale_ (a power of two)
  // into frame_w_ and prev_w_ (scale_ > 1 only), seen by cam_w_ (cam_'s intrinsics / scale_).
  int scale_ = 1;
  PinholeCamera cam_w_;
  ImageU8 frame_w_, prev_w_;
  const ImageU8* prev_use_ = nullptr;   // I_i at the working resolution: prev_w_ or the caller's
  const ImageU8* frame_use_ = nullptr;  // I_{i+1} likewise: frame_w_ or the caller's
  std::vector<uint32_t> area_sums_[2];  // row sums of the area average (one per image)
  int V_ = 0;
  std::vector<float> uv_flipped_;       // model UVs with v down (render/texture.h)
  std::vector<double> verts_;           // [V][3] scratch mesh (the synthetic image's)
  std::vector<double> verts_tex_;       // [V][3] M(Ψ_i^+), camera frame
  std::vector<uint8_t> need_;           // atlas texels R(M_{i+1}, T_i) reads (render/texture.h)
  std::vector<double> shaped_;          // rest mesh with φ, σ of the frame [V][3], model frame
  std::vector<double> vpx_, dest_;      // [V][2]
  std::vector<uint8_t> vis_, ok_;       // [V]
  model::Params base_;                  // the fixed parameters during the LM
  model::Params cur_;                   // base_ with the free values of the current x
};

}  // namespace track
}  // namespace mtc
