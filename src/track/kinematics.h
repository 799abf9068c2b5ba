// track/kinematics.h — the kinematics stage 3's terms are written in: the joint order of the
// unknowns, the free slots of a frame, forward kinematics with the rotation axes of the free
// joints, posed points (joints, skinned vertices, layout keypoints) with their Jacobians in the free
// columns, and the skinning influences of a vertex.
//
// Frames and units: rest joints, the shaped rest mesh and rest offsets x − J_j are in the model
// frame (metres); posed points, joints T_j, global rotations Rg_j and axes ω are in the camera
// frame (metres), as model::Evaluator (model/body_model.h: plain linear blend skinning).
//
// Jacobians: a posed point y = Rg_j (x − J_j) + T_j of joint j moves with θ_{k,a} of every
// ancestor k of j (self included) by ω_{k,a} × (y − T_k), ω_{k,a} = Rg_parent(k) Jl(θ_k) e_a (the
// evaluator's convention), and with t by I. The unknowns are x = (θ of the free joints in
// post-order of the joint tree, every joint after its descendants, then t), so JᵀJ's envelope is
// small (fit::LmOptions::envelope_cholesky).
#pragma once
#include <cstdint>
#include <vector>

#include "core/status.h"
#include "core/zero_pages.h"
#include "fit/source.h"
#include "model/body_model.h"

namespace mtc {
namespace track {

constexpr int kMaxFree = 3 * model::kNumJoints + 3;  // θ of every joint, and t

class Kinematics {
 public:
  // The joint order (ancestors, post-order), each vertex's main skinning joint, and which joints
  // LAYOUT lets free (joint_stage >= 0). MODEL must outlive this.
  Status init(const model::BodyModel* model, const fit::Layout& layout);

  // Free joints of a frame in post-order: every body joint, and a hand's joints that the layout
  // lets free when HAND_SEEN[0] (left) / [1] (right).
  void choose_free(const bool hand_seen[2]);
  int num_free() const { return n_free_; }
  int num_params() const { return 3 * n_free_ + 3; }  // columns of the Jacobians
  int t_column() const { return 3 * n_free_; }
  int free_joint(int s) const { return free_joint_[s]; }
  int slot(int j) const { return slot_[j]; }  // index among the free joints, or -1
  int main_joint(int v) const { return main_joint_[size_t(v)]; }  // joint of v's largest skinning weight

  // The frame's rest joints J(φ) [kNumJoints][3] and shaped rest mesh (φ, σ) [V][3], model frame.
  void set_rest(const double* rest_joints, const double* shaped_mesh);
  // Forward kinematics at P: Rg_j, T_j and (WANT_JAC) ω of the free joints. The same recursion as
  // model::Evaluator: Rg_j = Rg_p R(θ_j), T_j = T_p + Rg_p (J_j − J_p), root Rg_0 = C R(θ_0), T_0 = t.
  void pose(const model::Params& p, bool want_jac);

  // F(j, w_q, Σ w, d) for each skinning influence q of vertex V with a nonzero weight: its joint j,
  // its weight and the vertex's weight sum (as doubles, for the caller's own w_q / Σ w), and the
  // rest offset d = x − J_j of the shaped rest vertex (model frame, metres).
  template <class F>
  void for_each_influence(int v, F&& f) const;
  // WEIGHT × posed vertex V (Σ_q w_q (Rg_j (x − J_j) + T_j) / Σ w) into X; its free-column
  // Jacobian into DX (3 rows of stride num_params()) when non-null, MARK[s] = 1 for the slots written.
  void add_vertex(int v, double weight, double* X, double* dX, uint8_t* mark = nullptr) const;
  // WEIGHT × posed joint M into X, Jacobian into DX (ω_k × (T_m − T_k) for the ancestors k).
  void add_joint(int m, double weight, double* X, double* dX, uint8_t* mark = nullptr) const;
  // The columns a point's Jacobian can touch, ascending: 3 s + a for the slots s with MARK[s]
  // (cleared here), then t's 3; into COLS, returns their number.
  int take_columns(uint8_t* mark, int* cols) const;

  // State of the last pose(), read by the terms.
  double rest[model::kNumJoints][3] = {};       // J(φ), model frame
  double rg[model::kNumJoints][9] = {};         // global rotations
  double tj[model::kNumJoints][3] = {};         // joint positions T_j, camera frame
  double omega[model::kNumJoints][3][3] = {};   // ω_{j,a} of the free joints, [axis a][3]
  int anc[model::kNumJoints][model::kNumJoints] = {}, nanc[model::kNumJoints] = {};  // ancestors, self first

 private:
  const model::BodyModel* m_ = nullptr;
  const double* shaped_ = nullptr;
  std::vector<int> main_joint_;
  int post_order_[model::kNumJoints] = {};      // each joint after its descendants, root last
  bool can_free_[model::kNumJoints] = {};
  int is_hand_[model::kNumJoints] = {};         // fit::Layout::joint_is_hand: 0 body, 1 left, 2 right
  int free_joint_[model::kNumJoints] = {}, slot_[model::kNumJoints] = {}, n_free_ = 0;
};

template <class F>
void Kinematics::for_each_influence(int v, F&& f) const {
  const int32_t* js = m_->skin_joints() + model::kMaxInfluences * size_t(v);
  const float* ws = m_->skin_weights() + model::kMaxInfluences * size_t(v);
  const double* x = &shaped_[3 * size_t(v)];
  double wsum = 0;
  for (int q = 0; q < model::kMaxInfluences; ++q) wsum += ws[q];
  for (int q = 0; q < model::kMaxInfluences; ++q) {
    if (ws[q] == 0) continue;
    const int j = js[q];
    const double d[3] = {x[0] - rest[j][0], x[1] - rest[j][1], x[2] - rest[j][2]};
    f(j, double(ws[q]), wsum, d);
  }
}

// Lowest common ancestor of joints A, B (-1: the t-only "joint" above the root; parent < child).
inline int common_ancestor(int a, int b) {
  while (a != b) {
    if (a > b) a = model::kJointParents[a];
    else b = model::kJointParents[b];
  }
  return a;
}

// Per-point sums over its terms q, for each touched free joint k (slot s): Y_k = Σ w_q y_q and
// W_k = Σ w_q over the terms that k moves; blocks() turns them into the Jacobian blocks
// D[t][a] = ω_{k,a} × (Y_k − W_k T_k) (one cross product per joint instead of one per term).
struct JointSums {
  int ns = 0, kj[model::kNumJoints];
  double Y[model::kNumJoints][3], W[model::kNumJoints];
  void add(int s, int k, double w, const double* y, int* slots);
  void blocks(const Kinematics& kin, double (*D)[3][3]) const;
};

// One term of a posed point P = Σ w y: weight W of a posed position Y that moves with θ of joint J
// and its ancestors (J = -1: with t only); JOINT: a posed joint (else a skinning influence of a vertex).
struct PointTerm {
  int j;
  bool joint;
  double w, y[3];
};

// Layout keypoints (fit/source.h) as posed points of the model: layout keypoint k = Σ_q w_kq · model
// keypoint m_kq (mid-shoulder and mid-hip are halves of two), each model keypoint in turn Σ joint
// terms + Σ vertex terms (model::BodyModel::keypoint_*_terms). A frame's terms use the keypoints
// through slots (one per keypoint used), posed with their Jacobians by pose().
class Keypoints {
 public:
  Status init(const model::BodyModel* model, const fit::Layout& layout);
  bool mapped(int k) const { return kpn_[k] > 0; }

  // Slots of the frame: begin(), slot_of(k) for each keypoint a term uses, end().
  void begin() { n_ = 0; }
  int slot_of(int k);
  void end();
  int num_slots() const { return n_; }

  // Posed slots (camera frame, metres) and, with WANT, their free-column Jacobians [3][num_params]
  // and touched slots; clear_jacobians() zeroes the touched columns again (kept zero between calls).
  void pose(const Kinematics& kin, bool want);
  void clear_jacobians(const Kinematics& kin, int* scratch_cols);
  const double* position(int s) const { return &x_[3 * size_t(s)]; }
  const double* jacobian(int s, int nf) const { return &jac_[3 * size_t(s) * nf]; }
  const uint8_t* marks(int s) const { return &mark_[size_t(s) * model::kNumJoints]; }

  // The point terms of every slot (joints attached at themselves), for the normal equations:
  // terms(s) and its count; own_terms(s) the same with the joint terms at their parents.
  void make_terms(const Kinematics& kin);
  const PointTerm* terms(int s) const { return &terms_[size_t(t0_[s])]; }
  int num_terms(int s) const { return tn_[s]; }
  int own_terms(const Kinematics& kin, int s, const PointTerm** out);

 private:
  int point_terms_(const Kinematics& kin, int k, bool joints_at_self, PointTerm* out) const;
  const model::BodyModel* m_ = nullptr;
  int kpm_[fit::kMaxKeypoints][2] = {}, kpn_[fit::kMaxKeypoints] = {};
  double kpw_[fit::kMaxKeypoints][2] = {};
  int ids_[fit::kMaxKeypoints] = {}, slot_[fit::kMaxKeypoints] = {}, n_ = 0;
  std::vector<double> x_;                // [K][3]
  // [3K][nf] for the problem's nf unknowns, planned for kMaxFree: zero pages (core/zero_pages.h),
  // resident only where a problem writes them
  std::vector<double, ZeroPageAllocator<double>> jac_;
  std::vector<uint8_t> mark_;            // [K][joints]
  std::vector<PointTerm> terms_;         // make_terms: every slot's terms, then one keypoint's own
  int t0_[fit::kMaxKeypoints] = {}, tn_[fit::kMaxKeypoints] = {}, n_terms_ = 0;
};

// Scratch for writing a posed point's Jacobian as dense rows of J (row stride num_params()): the
// point's Jacobian pj [3][kMaxFree] with its touched slots, a row's candidate columns and values.
// pj is kept zero between points (clear() zeroes the touched columns only).
struct PointRows {
  void init();
  // Row RW of J: vals[e] at the columns cand[e], e < K, exact zeros dropped.
  void emit(double* J, int nf, int rw, int k);
  // NR rows from RW on over the same K columns, values vals[t * kMaxFree + e].
  void emit_rows(double* J, int nf, int rw, int nr, int k);
  void clear(int nf, int k);
  std::vector<double> pj, vals;
  std::vector<uint8_t> marks;
  std::vector<int> cand, cols;
};

}  // namespace track
}  // namespace mtc
