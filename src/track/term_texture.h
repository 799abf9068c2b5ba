// track/term_texture.h — F_tex, the texture-consistency term of paper Eq. 3.14:
//   F_tex = Σ_n |Π(v_n^+) − v'_n|², image pixels,
// over a fixed subsample of the mesh vertices (every vertex_stride-th index) that are visible at
// Ψ_{i+1} and pass the flow's forward–backward check; v'_n is the flow destination of v_n (Eq. 3.13,
// flow::VertexFlowTargets), constant during the LM. Each vertex is weighted by vertex_stride so the
// subsampled sum stands for the full sum the paper uses.
//
// Not in the paper (docs/track.md "Robust F_tex"): each vertex contributes ρ(|e|²), e = Π(v) − v',
// with the Cauchy ρ(s) = c² log(1 + s/c²), c = tex_robust_px (0: the paper's squares). Rows: 2 per
// vertex, r = sqrt(2 w_tex stride) g e with g = sqrt(ρ(s)/s), so |r|² = 2 w_tex stride ρ(s), and the
// exact Jacobian dr = W dΠ, W = sqrt(2 w_tex stride) (g I + 2 g'(s) e eᵀ).
//
// Normal equations: each vertex adds Q = GᵀG (G = W dΠ/dX; with tex_irls the IRLS form
// 2 w_tex stride ρ'(s) dΠᵀdΠ, docs/track.md "IRLS") and b = Gᵀr to the bucket of the lowest common
// ancestor of its skinning joints (track/normal_equations.h). The vertices' skinning influences are
// formed once per round (prepare()); a residual-only evaluation keeps each vertex's posed position,
// residual and robust factors for a full evaluation at the same x (the LM's accepted trial points),
// which then takes them instead of posing and projecting again (the same values).
#pragma once
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "track/kinematics.h"
#include "track/normal_equations.h"
#include "track/options.h"

namespace mtc {
namespace track {

class TextureTerm {
 public:
  void init(const TrackOptions& opt, const PinholeCamera& cam, int max_vertices);
  // The round's vertices: 0, STRIDE, 2 STRIDE, ... with OK[n], their destinations DEST [V][2] (px).
  void select(const uint8_t* ok, const double* dest, int num_vertices, int stride);
  // Skinning influences of the selected vertices (fixed during the LM: φ, σ and the vertices are).
  void prepare(const Kinematics& kin);

  int rows() const { return 2 * n_; }
  int num_vertices() const { return n_; }
  const int* vertex_ids() const { return ids_.data(); }
  const double* destinations() const { return dest_.data(); }  // v' [n][2], px

  // Rows 2i, 2i+1 of R and of J (dense, row stride num_params, may be null) for vertices [I0, I1).
  // False when a vertex is behind the camera. Without J each vertex's values are kept (cache).
  bool residuals(const Kinematics& kin, int i0, int i1, double* r, double* J) const;
  // The same rows' residuals into R and their (A, g) as moments into S.
  bool add_normal(const Kinematics& kin, int i0, int i1, double* r, MomentSink& S) const;

  // The residual-only cache: valid after a residual-only evaluation at x (keep()); use() says
  // whether the full evaluation at X (NF unknowns) may take it.
  void invalidate() { cache_ok_ = false; }
  void keep(const double* x, int nf);
  void use(const double* x, int nf, bool full);

 private:
  // Per selected vertex: skinning influences with a nonzero weight (joint, w_q / Σ w, rest offset
  // x − J_j in the model frame) and their lowest common ancestor.
  struct Influences {
    int n = 0, lca = 0;
    int j[model::kMaxInfluences] = {};
    double w[model::kMaxInfluences] = {}, d[model::kMaxInfluences][3] = {};
  };
  // A residual-only evaluation's values of a vertex: posed X, r, the factor W and e of residual_()
  // and its return value.
  struct Cached {
    double X[3] = {}, r2[2] = {}, w[3] = {}, e[2] = {}, k = 0;
  };
  int sparse_(const Kinematics& kin, int i, double* X, int* slots, double (*D)[3][3], bool jac) const;
  int partial_(const Kinematics& kin, int i, double* X, int* lca, int* slots, double (*D)[3][3], bool have_x) const;
  double residual_(int i, const double X[3], double r2[2], double w[3], double e[2]) const;
  int vertex_(const Kinematics& kin, int i, double* r2, int* cols, double* J2) const;

  PinholeCamera cam_;
  double s_tex_ = 0;  // sqrt(2 w_tex vertex_stride)
  double robust_px_ = 0, near_z_ = 0;
  bool irls_ = false;
  int n_ = 0;
  std::vector<int> ids_;
  std::vector<double> dest_;
  std::vector<Influences> infl_;
  mutable std::vector<Cached> cache_;  // written by residuals() without J (each task its own vertices)
  double cache_x_[kMaxFree] = {};
  bool cache_ok_ = false, cache_hit_ = false;
};

}  // namespace track
}  // namespace mtc
