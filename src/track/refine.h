// track/refine.h — stage 3, the texture-based temporal refinement of paper Sec. 3.4
// (Eqs. 3.12–3.16): given the refined parameters Ψ_i^+ of frame i and stage 2's Ψ_{i+1},
//   T_i       = T(I_i, M(Ψ_i^+))                       Eq. 3.12 (render::TextureMapper::extract)
//   f_{i+1}   = f(R(M(Ψ_{i+1}), T_i), I_{i+1})          Eq. 3.13 (flow::VertexFlowTargets)
//   Ψ_{i+1}^+ = argmin F_tex + F_Δz + F_POF             Eq. 3.16 (fit::LmSolver), from Ψ_{i+1}
//
// Frames and units
//   - Ψ as model/body_model.h (θ axis-angle radians, t camera-frame metres); images RGB8 (or
//     grey) pixels as core/image.h, both frames of the camera given to init() (same size).
//   - F_tex (Eq. 3.14) in image pixels: Σ_n |Π(v_n^+) − v'_n|² over a fixed subsample of the
//     mesh vertices (every vertex_stride-th vertex index) that are visible at Ψ_{i+1} and pass the
//     forward–backward flow check; each term weighted by vertex_stride so the subsampled sum
//     stands for the full sum over all vertices the paper uses.
//   - F_Δz (Eq. 3.15): w_Δz Σ_m (J_m^{+z}(i+1) − J_m^z(i))² over the 22 body joints, z in
//     CENTIMETRES (the paper's Adam model is in cm, w_Δz = 0.25 from App. D applies to cm).
//   - F_POF (Eq. 3.5 inside 3.16): w_POF^B Σ_parts c_p (1 − P̂_p · P̃_p) over the model's body
//     parts (BodyModel::body_parts(), keypoint m → n), weight 25 (App. D). The hand POF terms
//     (weights 1, 1) and the face keypoint term F^F are NOT implemented here.
//   - Free parameters: θ of the 22 body joints (root included) and t; shape φ is taken from Ψ_i^+
//     (φ_{i+1}^+ = φ_i^+), expression σ and the hand/finger θ stay at stage 2's values.
//   - LmSolver minimises 1/2 |r|² = F^+ exactly: r_tex = sqrt(2 w_tex stride) (Π(v) − v'),
//     r_Δz = sqrt(2 w_Δz) 100 (J^z − J^z_prev), r_POF = sqrt(w_POF c) (P̃ − P̂).
//   Jacobians are analytic: model::Evaluator vertex/joint/keypoint rows chained with
//   PinholeCamera::project_jacobian and the derivative of the unit vector d/|d|.
//
// Rounds: TrackOptions::rounds (default 3) repeats (synthetic image at the current estimate, flow,
// LM) with the same T_i; rounds = 1 is the paper's single flow + refit.
//
// Memory: init() plans every buffer (rasterizer, atlas, flow, LM, Jacobians) for the camera's
// frame size; refine() itself allocates nothing (flow::VertexFlowTargets::compute currently
// builds one std::string error prefix per call, outside this module).
#pragma once
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "fit/lm.h"
#include "flow/vertex_targets.h"
#include "model/body_model.h"
#include "render/raster.h"
#include "render/texture.h"

namespace mtc {
namespace track {

// Measured unit orientations P̂ of the model's body parts, in BodyModel::body_parts() order
// (camera frame); conf[p] <= 0 drops part p.
struct PartObservations {
  const double (*dir)[3] = nullptr;
  const double* conf = nullptr;
  int num_parts = 0;
};

struct TrackOptions {
  int vertex_stride = 8;       // F_tex uses vertices 0, k, 2k, ... (those visible and FB-checked)
  int min_tex_vertices = 30;   // fewer usable vertices: Ψ_{i+1} is returned unchanged
  double w_tex = 1.0;          // per vertex, px^-2 (Eq. 3.14 has no weight)
  double w_dz = 0.25;          // Eq. 3.15, cm^-2 (App. D)
  double w_pof_body = 25;      // Eq. 3.16 body POF (App. D)
  int atlas_size = 512;        // UV atlas texels per side
  // Rounds of (synthetic image at the current estimate, flow, LM). 1 = the paper's single
  // flow + refit; more rounds re-render at the refined Ψ (same T_i) and refit, for larger jitter.
  int rounds = 3;
  flow::TargetOptions flow;
  fit::LmOptions lm;
  render::RasterOptions raster;
  TrackOptions();
};

struct TrackReport {
  int visible = 0;       // vertices visible at Ψ_{i+1}
  int flow_kept = 0;     // of those, kept by the forward-backward check
  int tex_vertices = 0;  // used by F_tex (subsample of the kept)
  int pof_parts = 0;
  bool refined = false;  // false: too few vertices, Ψ_{i+1} returned as is
  fit::LmSummary lm;
};

class Tracker {
 public:
  // MODEL must outlive the tracker. The only allocating call. POOL (optional) is used by the
  // texture mapper and flow (outputs identical for any thread count).
  Status init(const model::BodyModel* model, const PinholeCamera& cam, int max_width, int max_height,
              const TrackOptions& opt = TrackOptions(), ThreadPool* pool = nullptr);

  // One step of the recursion: PREV_FRAME = I_i with its refined parameters PREV_PSI_PLUS =
  // Ψ_i^+, FRAME = I_{i+1} with stage 2's PSI_STAGE2 = Ψ_{i+1}; PARTS optional (nullptr: no
  // F_POF). Writes Ψ_{i+1}^+ to PSI_PLUS_OUT (may alias neither input).
  Status refine(const ImageU8& prev_frame, const model::Params& prev_psi_plus, const ImageU8& frame,
                const model::Params& psi_stage2, const PartObservations* parts, model::Params* psi_plus_out,
                TrackReport* report = nullptr);

  // Buffers of the last refine(), for overlays and tests.
  const ImageU8& synthetic() const { return synth_; }          // R(M(Ψ_{i+1}), T_i)
  const render::TextureAtlas& texture() const { return atlas_; }  // T_i
  // F_tex of the last round: vertex ids and their flow destinations v' (px, [n][2]).
  int num_tex_vertices() const { return n_tex_; }
  const int* tex_vertex_ids() const { return tex_ids_.data(); }
  const double* tex_destinations() const { return tex_dest_.data(); }

 private:
  class Problem;
  friend class Problem;
  void mesh_view(const double* verts, render::MeshView* mv) const;

  const model::BodyModel* m_ = nullptr;
  PinholeCamera cam_;
  TrackOptions opt_;
  model::Evaluator ev_;
  render::Rasterizer raster_;
  render::TextureMapper mapper_;
  render::TextureAtlas atlas_;
  flow::VertexFlowTargets targets_;
  fit::LmSolver lm_;
  ImageU8 synth_;
  int V_ = 0, P_ = 0, max_tex_ = 0, max_parts_ = 0, max_kp_ = 0;
  std::vector<float> uv_flipped_;       // model UVs with v down (render/texture.h)
  std::vector<double> verts_;           // [V][3] scratch mesh
  std::vector<double> vpx_, dest_;      // [V][2]
  std::vector<uint8_t> vis_, ok_;       // [V]
  std::vector<int> tex_ids_;            // selected vertex ids
  std::vector<double> tex_dest_;        // their flow destinations [n][2]
  std::vector<double> prev_jz_;         // J_m^z(i), metres [22]
  std::vector<double> joints_, jjac_;   // [62][3], [186][P]
  std::vector<double> vjac_;            // [3 max_tex][P]
  std::vector<int> kp_ids_;             // unique keypoints of the used parts
  std::vector<int> part_a_, part_b_;    // per used part: index into kp_ids_ of m and n
  std::vector<double> part_dir_, part_w_;  // per used part: P̂ [3], sqrt(w c)
  std::vector<double> kp_, kjac_;       // [K][3], [3K][P]
  std::vector<int> kp_slot_;            // keypoint id -> slot or -1 [kNumKeypoints]
  int n_tex_ = 0, n_parts_ = 0, n_kp_ = 0;
  model::Params base_;                  // the fixed parameters during the LM
};

}  // namespace track
}  // namespace mtc
