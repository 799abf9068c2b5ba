// track/kinematics.cpp — joint order, free slots, forward kinematics, posed points; see kinematics.h.
#include "track/kinematics.h"

#include <algorithm>
#include <cstring>

#include "core/rotation.h"
#include "measure/measurements.h"

namespace mtc {
namespace track {

namespace {
const double kC[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // model -> camera axes (model/body_model.h)
}  // namespace

Status Kinematics::init(const model::BodyModel* model, const fit::Layout& layout) {
  m_ = model;
  for (int j = 1; j < model::kNumJoints; ++j)
    if (model::kJointParents[j] >= j) return Status::Error("track: joint parents must precede their children");
  main_joint_.assign(size_t(model->num_vertices()), 0);
  for (int v = 0; v < model->num_vertices(); ++v) {
    const int32_t* js = model->skin_joints() + model::kMaxInfluences * size_t(v);
    const float* ws = model->skin_weights() + model::kMaxInfluences * size_t(v);
    int best = 0;
    for (int q = 1; q < model::kMaxInfluences; ++q)
      if (ws[q] > ws[best]) best = q;
    main_joint_[size_t(v)] = js[best];
  }
  for (int j = 0; j < model::kNumJoints; ++j) {
    nanc[j] = 0;
    for (int k = j; k >= 0; k = model::kJointParents[k]) anc[j][nanc[j]++] = k;
    can_free_[j] = layout.joint_stage[j] >= 0;
    is_hand_[j] = layout.joint_is_hand[j];
  }
  // Post-order of the joint tree (parent < child): children in index order, then the joint.
  int n = 0, stack[model::kNumJoints], next_child[model::kNumJoints], top = 0;
  for (int j = 0; j < model::kNumJoints; ++j) next_child[j] = j + 1;
  stack[top++] = 0;
  while (top > 0) {
    const int j = stack[top - 1];
    int c = next_child[j];
    while (c < model::kNumJoints && model::kJointParents[c] != j) ++c;
    if (c < model::kNumJoints) {
      next_child[j] = c + 1;
      stack[top++] = c;
    } else {
      post_order_[n++] = j;
      --top;
    }
  }
  if (n != model::kNumJoints) return Status::Errorf("track: joint tree reaches %d of %d joints", n, model::kNumJoints);
  return Status::Ok();
}

// A joint's θ only meets those of its ancestors and descendants in JᵀJ, so in post-order the
// envelope Cholesky of the LM touches little more than each subtree.
void Kinematics::choose_free(const bool hand_seen[2]) {
  n_free_ = 0;
  for (int j = 0; j < model::kNumJoints; ++j) slot_[j] = -1;
  for (int q = 0; q < model::kNumJoints; ++q) {
    const int j = post_order_[q];
    const int hand = is_hand_[j];  // 0 body, 1 left, 2 right
    const bool free = j < model::kNumBodyJoints || (hand > 0 && hand_seen[hand - 1] && can_free_[j]);
    if (!free) continue;
    slot_[j] = n_free_;
    free_joint_[n_free_++] = j;
  }
}

void Kinematics::set_rest(const double* rest_joints, const double* shaped_mesh) {
  std::memcpy(&rest[0][0], rest_joints, sizeof(rest));
  shaped_ = shaped_mesh;
}

void Kinematics::pose(const model::Params& p, bool want_jac) {
  for (int j = 0; j < model::kNumJoints; ++j) {
    double R[9], Jl[9];
    const bool jac_j = want_jac && slot_[j] >= 0;
    rodrigues(p.theta[j], R, jac_j ? Jl : nullptr);
    const int par = model::kJointParents[j];
    const double* Rp = par < 0 ? kC : rg[par];
    mat_mul(Rp, R, rg[j]);
    if (par < 0) {
      for (int a = 0; a < 3; ++a) tj[0][a] = p.t[a];
    } else {
      double off[3], o[3];
      for (int a = 0; a < 3; ++a) off[a] = rest[j][a] - rest[par][a];
      mat_vec(Rp, off, o);
      for (int a = 0; a < 3; ++a) tj[j][a] = tj[par][a] + o[a];
    }
    if (jac_j) {
      double RJ[9];
      mat_mul(Rp, Jl, RJ);
      for (int a = 0; a < 3; ++a)
        for (int i = 0; i < 3; ++i) omega[j][a][i] = RJ[3 * i + a];
    }
  }
}

void Kinematics::add_vertex(int v, double weight, double* X, double* dX, uint8_t* mark) const {
  const int nf = num_params(), tc = t_column();
  for_each_influence(v, [&](int j, double wq, double wsum, const double d[3]) {
    const double w = weight * wq / wsum;
    double y[3];
    mat_vec(rg[j], d, y);
    for (int a = 0; a < 3; ++a) y[a] += tj[j][a];
    for (int a = 0; a < 3; ++a) X[a] += w * y[a];
    if (!dX) return;
    for (int n = 0; n < nanc[j]; ++n) {
      const int k = anc[j][n];
      const int s = slot_[k];
      if (s < 0) continue;
      if (mark) mark[s] = 1;
      const double e[3] = {y[0] - tj[k][0], y[1] - tj[k][1], y[2] - tj[k][2]};
      for (int a = 0; a < 3; ++a) {
        double c[3];
        cross(omega[k][a], e, c);
        for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += w * c[i];
      }
    }
    for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += w;
  });
}

void Kinematics::add_joint(int m, double weight, double* X, double* dX, uint8_t* mark) const {
  const int nf = num_params(), tc = t_column();
  for (int a = 0; a < 3; ++a) X[a] += weight * tj[m][a];
  if (!dX) return;
  for (int n = 1; n < nanc[m]; ++n) {
    const int k = anc[m][n];
    const int s = slot_[k];
    if (s < 0) continue;
    if (mark) mark[s] = 1;
    const double e[3] = {tj[m][0] - tj[k][0], tj[m][1] - tj[k][1], tj[m][2] - tj[k][2]};
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(omega[k][a], e, c);
      for (int i = 0; i < 3; ++i) dX[i * nf + 3 * s + a] += weight * c[i];
    }
  }
  for (int i = 0; i < 3; ++i) dX[i * nf + tc + i] += weight;
}

int Kinematics::take_columns(uint8_t* mark, int* cols) const {
  int k = 0;
  for (int s = 0; s < n_free_; ++s)
    if (mark[s]) {
      mark[s] = 0;
      for (int a = 0; a < 3; ++a) cols[k++] = 3 * s + a;
    }
  for (int a = 0; a < 3; ++a) cols[k++] = 3 * n_free_ + a;
  return k;
}

void JointSums::add(int s, int k, double w, const double* y, int* slots) {
  int t = 0;
  while (t < ns && slots[t] != s) ++t;
  if (t == ns) {
    slots[ns++] = s;
    kj[t] = k;
    Y[t][0] = Y[t][1] = Y[t][2] = W[t] = 0;
  }
  for (int a = 0; a < 3; ++a) Y[t][a] += w * y[a];
  W[t] += w;
}

void JointSums::blocks(const Kinematics& kin, double (*D)[3][3]) const {
  for (int t = 0; t < ns; ++t) {
    const int k = kj[t];
    const double* T = kin.tj[k];
    const double e[3] = {Y[t][0] - W[t] * T[0], Y[t][1] - W[t] * T[1], Y[t][2] - W[t] * T[2]};
    for (int a = 0; a < 3; ++a) cross(kin.omega[k][a], e, D[t][a]);
  }
}

// ---- Keypoints ----

Status Keypoints::init(const model::BodyModel* model, const fit::Layout& layout) {
  m_ = model;
  // Layout keypoint -> model keypoints (fit/source.h meas_kind / side / row).
  for (int k = 0; k < layout.num_keypoints; ++k) {
    kpn_[k] = 0;
    const int kind = layout.meas_kind[k], row = layout.meas_row[k], side = layout.meas_side[k];
    if (kind == 0 && row >= 0 && row < model::kNumBodyKp) {
      kpm_[k][0] = row, kpw_[k][0] = 1, kpn_[k] = 1;
    } else if (kind == 0 && (row == measure::kMidShoulder || row == measure::kMidHip)) {
      const bool sh = row == measure::kMidShoulder;
      kpm_[k][0] = sh ? model::kLeftShoulder : model::kLeftHip;
      kpm_[k][1] = sh ? model::kRightShoulder : model::kRightHip;
      kpw_[k][0] = kpw_[k][1] = 0.5;
      kpn_[k] = 2;
    } else if (kind == 1 && (side == 0 || side == 1) && row >= 0 && row < model::kNumHandKp) {
      kpm_[k][0] = model::hand_kp(model::Side(side)) + row, kpw_[k][0] = 1, kpn_[k] = 1;
    } else if (kind == 2 && row >= 0 && row < model::kNumFaceKp) {
      kpm_[k][0] = model::kKpFace + row, kpw_[k][0] = 1, kpn_[k] = 1;
    }
  }
  x_.assign(3 * size_t(fit::kMaxKeypoints), 0.0);
  jac_ = decltype(jac_)();  // fresh zero pages: resize writes nothing
  jac_.resize(3 * size_t(fit::kMaxKeypoints) * kMaxFree);
  mark_.assign(size_t(fit::kMaxKeypoints) * model::kNumJoints, 0);
  // The point terms of every layout keypoint at most, and one keypoint's again (own_terms).
  size_t terms = 0, most = 0;
  for (int k = 0; k < layout.num_keypoints; ++k) {
    size_t n = 0;
    for (int q = 0; q < kpn_[k]; ++q) {
      const model::Term* t = nullptr;
      n += size_t(model->keypoint_joint_terms(kpm_[k][q], &t));
      n += size_t(model::kMaxInfluences) * model->keypoint_vertex_terms(kpm_[k][q], &t);
    }
    terms += n;
    most = std::max(most, n);
  }
  terms_.assign(terms + most + 1, PointTerm{});
  for (int k = 0; k < fit::kMaxKeypoints; ++k) slot_[k] = -1;
  n_ = 0;
  return Status::Ok();
}

int Keypoints::slot_of(int k) {
  if (slot_[k] < 0) {
    slot_[k] = n_;
    ids_[n_++] = k;
  }
  return slot_[k];
}

void Keypoints::end() {
  for (int i = 0; i < n_; ++i) slot_[ids_[i]] = -1;
}

void Keypoints::pose(const Kinematics& kin, bool want) {
  const int nf = kin.num_params();
  for (int s = 0; s < n_; ++s) {
    double* X = &x_[3 * size_t(s)];
    X[0] = X[1] = X[2] = 0;
    double* dX = want ? &jac_[3 * size_t(s) * nf] : nullptr;
    uint8_t* km = want ? &mark_[size_t(s) * model::kNumJoints] : nullptr;
    const int k = ids_[s];
    for (int q = 0; q < kpn_[k]; ++q) {
      const model::Term* terms = nullptr;
      const int njt = m_->keypoint_joint_terms(kpm_[k][q], &terms);
      for (int e = 0; e < njt; ++e) kin.add_joint(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX, km);
      const int nv = m_->keypoint_vertex_terms(kpm_[k][q], &terms);
      for (int e = 0; e < nv; ++e) kin.add_vertex(terms[e].index, kpw_[k][q] * terms[e].weight, X, dX, km);
    }
  }
}

void Keypoints::clear_jacobians(const Kinematics& kin, int* cand) {
  const int nf = kin.num_params();
  for (int s = 0; s < n_; ++s) {
    const int k = kin.take_columns(&mark_[size_t(s) * model::kNumJoints], cand);
    double* D = &jac_[3 * size_t(s) * nf];
    for (int e = 0; e < k; ++e)
      for (int a = 0; a < 3; ++a) D[a * nf + cand[e]] = 0;
  }
}

// The point terms of layout keypoint K (Σ_q w_kq · model keypoint, each Σ joint terms + Σ vertex
// terms, as pose() adds them) into OUT; returns their number. A joint term T_m gets j = m when
// JOINTS_AT_SELF, else parent(m) (the same Jacobian: ω_m × (T_m − T_m) = 0).
int Keypoints::point_terms_(const Kinematics& kin, int k, bool joints_at_self, PointTerm* out) const {
  int n = 0;
  for (int q = 0; q < kpn_[k]; ++q) {
    const model::Term* terms = nullptr;
    const int njt = m_->keypoint_joint_terms(kpm_[k][q], &terms);
    for (int e = 0; e < njt; ++e) {
      const int m = terms[e].index;
      PointTerm& p = out[n++];
      p.j = joints_at_self ? m : model::kJointParents[m];
      p.joint = true;
      p.w = kpw_[k][q] * terms[e].weight;
      for (int a = 0; a < 3; ++a) p.y[a] = kin.tj[m][a];
    }
    const int nv = m_->keypoint_vertex_terms(kpm_[k][q], &terms);
    for (int e = 0; e < nv; ++e) {
      kin.for_each_influence(terms[e].index, [&](int j, double wq, double wsum, const double d[3]) {
        PointTerm& p = out[n++];
        p.j = j;
        p.joint = false;
        p.w = kpw_[k][q] * terms[e].weight * wq / wsum;
        mat_vec(kin.rg[j], d, p.y);
        for (int a = 0; a < 3; ++a) p.y[a] += kin.tj[j][a];
      });
    }
  }
  return n;
}

void Keypoints::make_terms(const Kinematics& kin) {
  int nt = 0;
  for (int s = 0; s < n_; ++s) {
    t0_[s] = nt;
    tn_[s] = point_terms_(kin, ids_[s], true, &terms_[size_t(nt)]);
    nt += tn_[s];
  }
  n_terms_ = nt;
}

// A point at a joint keypoint has W != 0: a joint term attached at its own joint would cancel in
// θ_m's column only to rounding, so it gets its own terms with the joints at their parents.
int Keypoints::own_terms(const Kinematics& kin, int s, const PointTerm** out) {
  const PointTerm* pt = terms(s);
  int n = tn_[s];
  bool joints = false;
  for (int e = 0; e < n; ++e) joints |= pt[e].joint;
  if (joints) {
    PointTerm* own = &terms_[size_t(n_terms_)];
    n = point_terms_(kin, ids_[s], false, own);
    pt = own;
  }
  *out = pt;
  return n;
}

// ---- PointRows ----

void PointRows::init() {
  pj.assign(3 * size_t(kMaxFree), 0.0);
  vals.assign(3 * size_t(kMaxFree), 0.0);
  marks.assign(model::kNumJoints, 0);
  cand.assign(kMaxFree, 0);
  cols.assign(kMaxFree, 0);
}

void PointRows::emit(double* J, int nf, int rw, int k) {
  int n = 0;
  for (int e = 0; e < k; ++e)
    if (vals[size_t(e)] != 0.0) {
      cols[size_t(n)] = cand[size_t(e)];
      vals[size_t(n++)] = vals[size_t(e)];
    }
  double* Jr = J + size_t(rw) * nf;
  std::memset(Jr, 0, sizeof(double) * size_t(nf));
  for (int e = 0; e < n; ++e) Jr[cols[size_t(e)]] = vals[size_t(e)];
}

void PointRows::emit_rows(double* J, int nf, int rw, int nr, int k) {
  for (int t = 0; t < nr; ++t) {
    double* Jr = J + size_t(rw + t) * nf;
    std::memset(Jr, 0, sizeof(double) * size_t(nf));
    for (int e = 0; e < k; ++e) Jr[cand[size_t(e)]] = vals[size_t(t) * kMaxFree + e];
  }
}

void PointRows::clear(int nf, int k) {
  for (int e = 0; e < k; ++e)
    for (int a = 0; a < 3; ++a) pj[size_t(a) * nf + cand[size_t(e)]] = 0;
}

}  // namespace track
}  // namespace mtc
