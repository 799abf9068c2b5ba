// model/body_model.cpp — loader of .mtcmodel files and the evaluator (see body_model.h).
#include "model/body_model.h"

#include "core/rotation.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace mtc {
namespace model {

const char* const kJointNames[kNumJoints] = {
    "pelvis", "hip_l", "hip_r", "spine1", "knee_l", "knee_r", "spine2", "ankle_l", "ankle_r", "spine3",
    "toe_l", "toe_r", "neck", "collar_l", "collar_r", "head", "shoulder_l", "shoulder_r", "elbow_l",
    "elbow_r", "wrist_l", "wrist_r",
    "l_thumb1", "l_thumb2", "l_thumb3", "l_thumb4", "l_index1", "l_index2", "l_index3", "l_index4",
    "l_middle1", "l_middle2", "l_middle3", "l_middle4", "l_ring1", "l_ring2", "l_ring3", "l_ring4",
    "l_pinky1", "l_pinky2", "l_pinky3", "l_pinky4",
    "r_thumb1", "r_thumb2", "r_thumb3", "r_thumb4", "r_index1", "r_index2", "r_index3", "r_index4",
    "r_middle1", "r_middle2", "r_middle3", "r_middle4", "r_ring1", "r_ring2", "r_ring3", "r_ring4",
    "r_pinky1", "r_pinky2", "r_pinky3", "r_pinky4"};

const int kJointParents[kNumJoints] = {
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
    20, 22, 23, 24, 20, 26, 27, 28, 20, 30, 31, 32, 20, 34, 35, 36, 20, 38, 39, 40,
    21, 42, 43, 44, 21, 46, 47, 48, 21, 50, 51, 52, 21, 54, 55, 56, 21, 58, 59, 60};

namespace {
const char* const kBodyKpNames[kNumBodyKp] = {
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index"};
}  // namespace

namespace {
struct KeypointNames {
  char name[kNumKeypoints][24];
  KeypointNames() {
    for (int i = 0; i < kNumKeypoints; ++i) {
      if (i < kKpHandL) std::snprintf(name[i], sizeof name[i], "body/%s", kBodyKpNames[i]);
      else if (i < kKpHandR) std::snprintf(name[i], sizeof name[i], "hand_l/%d", i - kKpHandL);
      else if (i < kKpFace) std::snprintf(name[i], sizeof name[i], "hand_r/%d", i - kKpHandR);
      else std::snprintf(name[i], sizeof name[i], "face/%d", i - kKpFace);
    }
  }
};
}  // namespace

const char* keypoint_name(int k) {
  static const KeypointNames table;  // built once, thread-safe (C++11 static initialisation)
  return k >= 0 && k < kNumKeypoints ? table.name[k] : "?";
}

// ---------------------------------------------------------------------------------- loading
namespace {
std::string meta_value(const std::string& meta, const std::string& key) {
  size_t p = 0;
  while (p < meta.size()) {
    size_t e = meta.find('\n', p);
    if (e == std::string::npos) e = meta.size();
    if (meta.compare(p, key.size() + 1, key + "=") == 0) return meta.substr(p + key.size() + 1, e - p - key.size() - 1);
    p = e + 1;
  }
  return std::string();
}
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> r;
  size_t p = 0;
  while (p <= s.size() && !s.empty()) {
    size_t e = s.find(',', p);
    if (e == std::string::npos) e = s.size();
    r.push_back(s.substr(p, e - p));
    p = e + 1;
  }
  return r;
}
template <class T>
void copy_out(const TensorView* t, std::vector<T>* out) {
  out->resize(size_t(t->element_count()));
  std::memcpy(out->data(), t->data, out->size() * sizeof(T));
}
}  // namespace

Status BodyModel::load_file(const std::string& path, BodyModel* out) {
  Container c;
  MTC_TRY(Container::open_file(path, &c));
  return out->parse_(c);
}

Status BodyModel::load_memory(const void* data, size_t size, const std::string& label, BodyModel* out) {
  Container c;
  MTC_TRY(Container::open_memory(data, size, label, &c));
  return out->parse_(c);
}

Status BodyModel::parse_(const Container& c) {
  *this = BodyModel();
  label_ = c.label();
  MTC_TRY(c.expect_kind("BODY"));
  metadata_ = c.metadata();
  if (meta_value(metadata_, "format") != "mtc-body")
    return Status::Error(label_ + ": metadata lacks format=mtc-body (not a body model)");
  const std::string ver = meta_value(metadata_, "model_version");
  if (ver != std::to_string(kModelVersion))
    return Status::Error(label_ + ": model_version=" + (ver.empty() ? std::string("<missing>") : ver) +
                         ", this build reads model_version=" + std::to_string(kModelVersion));
  const TensorView* t = nullptr;
  MTC_TRY(c.get("rest_vertices", DType::F32, {-1, 3}, &t));
  num_vertices_ = int(t->shape[0]);
  const int V = num_vertices_;
  if (V < 1 || V > (1 << 22)) return Status::Errorf("%s: %d vertices is out of range", label_.c_str(), V);
  copy_out(t, &rest_);
  MTC_TRY(c.get("triangles", DType::I32, {-1, 3}, &t));
  num_triangles_ = int(t->shape[0]);
  copy_out(t, &tris_);
  MTC_TRY(c.get("uvs", DType::F32, {-1, 2}, &t));
  copy_out(t, &uvs_);
  MTC_TRY(c.get("triangle_uvs", DType::I32, {num_triangles_, 3}, &t));
  copy_out(t, &tri_uv_);
  for (int32_t v : tris_)
    if (v < 0 || v >= V) return Status::Error(label_ + ": tensor 'triangles' has a vertex index out of range");
  for (int32_t v : tri_uv_)
    if (v < 0 || v >= num_uvs()) return Status::Error(label_ + ": tensor 'triangle_uvs' has an index out of range");
  MTC_TRY(c.get("joint_parents", DType::I32, {kNumJoints}, &t));
  {
    std::vector<int32_t> par;
    copy_out(t, &par);
    for (int j = 0; j < kNumJoints; ++j)
      if (par[j] != kJointParents[j])
        return Status::Errorf("%s: joint_parents[%d] = %d, this build's skeleton has %d", label_.c_str(), j, par[j],
                              kJointParents[j]);
  }
  MTC_TRY(c.get("skin_joints", DType::I32, {V, kMaxInfluences}, &t));
  copy_out(t, &skin_j_);
  MTC_TRY(c.get("skin_weights", DType::F32, {V, kMaxInfluences}, &t));
  copy_out(t, &skin_w_);
  for (int i = 0; i < V; ++i) {
    double s = 0;
    for (int k = 0; k < kMaxInfluences; ++k) {
      const int j = skin_j_[kMaxInfluences * i + k];
      const float w = skin_w_[kMaxInfluences * i + k];
      if (j < 0 || j >= kNumJoints || !(w >= 0.f) || w > 1.0001f)
        return Status::Errorf("%s: skinning of vertex %d is invalid (joint %d, weight %g)", label_.c_str(), i, j, double(w));
      s += w;
    }
    if (std::fabs(s - 1.0) > 1e-4)
      return Status::Errorf("%s: skin weights of vertex %d sum to %.6f, expected 1", label_.c_str(), i, s);
  }
  skin_wd_.resize(skin_w_.size());
  for (int i = 0; i < V; ++i) {
    double s = 0;
    for (int k = 0; k < kMaxInfluences; ++k) s += skin_w_[kMaxInfluences * i + k];
    for (int k = 0; k < kMaxInfluences; ++k) skin_wd_[kMaxInfluences * i + k] = skin_w_[kMaxInfluences * i + k] / s;
  }
  skin_order_.clear();
  skin_q_.assign(size_t(V), 0);
  for (int n = 0; n <= kMaxInfluences; ++n) {
    skin_group_[n] = int(skin_order_.size());
    for (int i = 0; i < V; ++i) {
      int cnt = 0, code = 0;
      for (int k = 0; k < kMaxInfluences; ++k)
        if (skin_wd_[kMaxInfluences * i + k] != 0) code |= k << (2 * cnt++);
      if (cnt != n) continue;
      skin_order_.push_back(i);
      skin_q_[size_t(i)] = uint8_t(code);
    }
  }
  skin_group_[kMaxInfluences + 1] = int(skin_order_.size());
  MTC_TRY(c.get("shape_basis", DType::F32, {-1, V, 3}, &t));
  num_shape_ = int(t->shape[0]);
  if (num_shape_ > kMaxShape) return Status::Errorf("%s: %d shape bases, at most %d supported", label_.c_str(), num_shape_, kMaxShape);
  copy_out(t, &shape_);
  MTC_TRY(c.get("expr_vertices", DType::I32, {-1}, &t));
  copy_out(t, &expr_v_);
  const int F = int(expr_v_.size());
  for (int f = 0; f < F; ++f)
    if (expr_v_[f] < 0 || expr_v_[f] >= V || (f && expr_v_[f] <= expr_v_[f - 1]))
      return Status::Error(label_ + ": tensor 'expr_vertices' is not a strictly increasing list of vertices");
  MTC_TRY(c.get("expr_basis", DType::F32, {-1, F, 3}, &t));
  num_expr_ = int(t->shape[0]);
  if (num_expr_ > kMaxExpr) return Status::Errorf("%s: %d expression bases, at most %d supported", label_.c_str(), num_expr_, kMaxExpr);
  copy_out(t, &expr_);
  expr_slot_.assign(V, -1);
  for (int f = 0; f < F; ++f) expr_slot_[expr_v_[f]] = f;
  {
    const std::vector<std::string> sn = split(meta_value(metadata_, "shape_names"));
    const std::vector<std::string> en = split(meta_value(metadata_, "expr_names"));
    if (int(sn.size()) != num_shape_ || int(en.size()) != num_expr_)
      return Status::Errorf("%s: metadata names %zu shape / %zu expression bases, tensors hold %d / %d", label_.c_str(),
                            sn.size(), en.size(), num_shape_, num_expr_);
    shape_names_ = sn;
    expr_names_ = en;
  }
  // CSR tables (joint regressor, keypoint joint terms, keypoint vertex terms).
  auto csr = [&](const char* ptr, const char* idx, const char* wgt, int rows, int limit, std::vector<int32_t>* p,
                 std::vector<Term>* terms) -> Status {
    const TensorView* tp = nullptr;
    const TensorView* ti = nullptr;
    const TensorView* tw = nullptr;
    MTC_TRY(c.get(ptr, DType::I32, {rows + 1}, &tp));
    MTC_TRY(c.get(idx, DType::I32, {-1}, &ti));
    MTC_TRY(c.get(wgt, DType::F32, {ti->shape[0]}, &tw));
    copy_out(tp, p);
    std::vector<int32_t> ii;
    std::vector<float> ww;
    copy_out(ti, &ii);
    copy_out(tw, &ww);
    if ((*p)[0] != 0 || (*p)[rows] != int32_t(ii.size()))
      return Status::Error(label_ + ": tensor '" + ptr + "' does not span '" + idx + "'");
    for (int r = 0; r < rows; ++r)
      if ((*p)[r + 1] < (*p)[r]) return Status::Error(label_ + ": tensor '" + ptr + "' is not monotonic");
    terms->resize(ii.size());
    for (size_t k = 0; k < ii.size(); ++k) {
      if (ii[k] < 0 || ii[k] >= limit) return Status::Error(label_ + ": tensor '" + idx + "' has an index out of range");
      (*terms)[k] = Term{ii[k], double(ww[k])};
    }
    return Status::Ok();
  };
  MTC_TRY(csr("joint_regressor_ptr", "joint_regressor_vertex", "joint_regressor_weight", kNumJoints, V, &jreg_ptr_, &jreg_));
  MTC_TRY(csr("keypoint_joint_ptr", "keypoint_joint_index", "keypoint_joint_weight", kNumKeypoints, kNumJoints, &kpj_ptr_, &kpj_));
  MTC_TRY(csr("keypoint_vertex_ptr", "keypoint_vertex_index", "keypoint_vertex_weight", kNumKeypoints, V, &kpv_ptr_, &kpv_));
  for (int j = 0; j < kNumJoints; ++j) {
    if (jreg_ptr_[j + 1] == jreg_ptr_[j]) return Status::Errorf("%s: joint %s has no regressor vertices", label_.c_str(), kJointNames[j]);
    // Each joint is a weighted mean of vertices: renormalise the float weights in double so the
    // regressor commutes exactly with rigid motions (Σ w = 1).
    double s = 0;
    for (int q = jreg_ptr_[j]; q < jreg_ptr_[j + 1]; ++q) s += jreg_[q].weight;
    if (std::fabs(s - 1) > 1e-3) return Status::Errorf("%s: regressor weights of joint %s sum to %g, expected 1", label_.c_str(), kJointNames[j], s);
    for (int q = jreg_ptr_[j]; q < jreg_ptr_[j + 1]; ++q) jreg_[q].weight /= s;
  }
  MTC_TRY(c.get("body_parts", DType::I32, {-1, 2}, &t));
  {
    std::vector<int32_t> bp;
    copy_out(t, &bp);
    for (size_t k = 0; k + 1 < bp.size(); k += 2) {
      if (bp[k] < 0 || bp[k] >= kNumBodyKp || bp[k + 1] < 0 || bp[k + 1] >= kNumBodyKp)
        return Status::Error(label_ + ": tensor 'body_parts' has a keypoint out of range");
      body_parts_.push_back(Part{bp[k], bp[k + 1]});
    }
  }
  MTC_TRY(c.get("hand_parts", DType::I32, {20, 2}, &t));
  {
    std::vector<int32_t> hp;
    copy_out(t, &hp);
    for (int s = 0; s < 2; ++s)
      for (int k = 0; k < 20; ++k) {
        if (hp[2 * k] < 0 || hp[2 * k] >= kNumHandKp || hp[2 * k + 1] < 0 || hp[2 * k + 1] >= kNumHandKp)
          return Status::Error(label_ + ": tensor 'hand_parts' has a keypoint out of range");
        hand_parts_[s].push_back(Part{hand_kp(Side(s)) + hp[2 * k], hand_kp(Side(s)) + hp[2 * k + 1]});
      }
  }
  auto f64 = [&](const char* name, const std::vector<int64_t>& shape, std::vector<double>* out) -> Status {
    const TensorView* tv = nullptr;
    MTC_TRY(c.get(name, DType::F32, shape, &tv));
    std::vector<float> f;
    copy_out(tv, &f);
    out->assign(f.begin(), f.end());
    for (double x : *out)
      if (!std::isfinite(x)) return Status::Error(label_ + ": tensor '" + name + "' holds a non-finite value");
    return Status::Ok();
  };
  MTC_TRY(f64("body_prior_mean", {63}, &body_mu_));
  MTC_TRY(f64("body_prior_A", {63, 63}, &body_A_));
  {
    std::vector<double> hm, ha;
    MTC_TRY(f64("hand_prior_mean", {2, 60}, &hm));
    MTC_TRY(f64("hand_prior_A", {2, 60, 60}, &ha));
    for (int s = 0; s < 2; ++s) {
      hand_mu_[s].assign(hm.begin() + 60 * s, hm.begin() + 60 * (s + 1));
      hand_A_[s].assign(ha.begin() + 3600 * s, ha.begin() + 3600 * (s + 1));
    }
  }
  {
    std::vector<double> lim;
    MTC_TRY(f64("joint_limits", {kNumJoints, 3, 2}, &lim));
    lim_lo_.resize(kNumDof);
    lim_hi_.resize(kNumDof);
    for (int i = 0; i < kNumDof; ++i) {
      lim_lo_[i] = lim[2 * i];
      lim_hi_[i] = lim[2 * i + 1];
      if (lim_lo_[i] > lim_hi_[i]) return Status::Errorf("%s: joint limit %d has lo > hi", label_.c_str(), i);
    }
  }
  MTC_TRY(c.get("cmu_holdout_theta", DType::F32, {-1, 63}, &t));
  {
    std::vector<float> h;
    copy_out(t, &h);
    holdout_.assign(h.begin(), h.end());
  }
  for (float x : rest_)
    if (!std::isfinite(x)) return Status::Error(label_ + ": tensor 'rest_vertices' holds a non-finite value");
  // Rest joints and their shape Jacobian from the regressor: J(φ) = R_J (x̄ + Σ φ_k S_k).
  const int S = num_shape_;
  joints0_.assign(kNumJoints * 3, 0);
  joints_dphi_.assign(size_t(kNumJoints) * 3 * S, 0);
  for (int j = 0; j < kNumJoints; ++j)
    for (int q = jreg_ptr_[j]; q < jreg_ptr_[j + 1]; ++q) {
      const int v = jreg_[q].index;
      const double w = jreg_[q].weight;
      for (int a = 0; a < 3; ++a) {
        joints0_[3 * j + a] += w * rest_[3 * v + a];
        for (int k = 0; k < S; ++k) joints_dphi_[(3 * j + a) * S + k] += w * shape_[(size_t(k) * V + v) * 3 + a];
      }
    }
  return Status::Ok();
}

int BodyModel::keypoint_joint_terms(int k, const Term** terms) const {
  if (k < 0 || k >= kNumKeypoints) { *terms = nullptr; return 0; }
  *terms = kpj_.data() + kpj_ptr_[k];
  return kpj_ptr_[k + 1] - kpj_ptr_[k];
}
int BodyModel::keypoint_vertex_terms(int k, const Term** terms) const {
  if (k < 0 || k >= kNumKeypoints) { *terms = nullptr; return 0; }
  *terms = kpv_.data() + kpv_ptr_[k];
  return kpv_ptr_[k + 1] - kpv_ptr_[k];
}
GaussianPrior BodyModel::body_prior() const {
  GaussianPrior p;
  p.first_dof = 3;
  p.dim = 63;
  p.mean = body_mu_.data();
  p.A = body_A_.data();
  return p;
}
GaussianPrior BodyModel::hand_prior(Side s) const {
  GaussianPrior p;
  p.first_dof = 3 * (s == kLeft ? kHandL : kHandR);
  p.dim = 60;
  p.mean = hand_mu_[s].data();
  p.A = hand_A_[s].data();
  return p;
}

double prior_score(const GaussianPrior& pr, const double* theta_flat) {
  double s = 0;
  for (int r = 0; r < pr.dim; ++r) {
    double acc = 0;
    for (int c = 0; c < pr.dim; ++c) acc += pr.A[r * pr.dim + c] * (theta_flat[pr.first_dof + c] - pr.mean[c]);
    s += acc * acc;
  }
  return s;
}

// -------------------------------------------------------------------------------- evaluator
namespace {
constexpr int kMaxDepth = 16;
const double kC[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};  // model -> camera axes
}  // namespace

Status Evaluator::init(const BodyModel* model) {
  if (!model || model->num_vertices() == 0) return Status::Error("Evaluator::init: no model loaded");
  m_ = model;
  P_ = model->num_params();
  const int S = model->num_shape();
  jr_.assign(kNumJoints * 3, 0);
  djr_ = model->joints_dphi_;
  rl_.assign(kNumJoints * 9, 0);
  rg_.assign(kNumJoints * 9, 0);
  tj_.assign(kNumJoints * 3, 0);
  omega_.assign(kNumJoints * 9, 0);
  dtj_dphi_.assign(size_t(kNumJoints) * 3 * (S > 0 ? S : 1), 0);
  gphi_.assign(size_t(kNumJoints) * 3 * (S > 0 ? S : 1), 0);
  bj_.assign(kNumJoints * 3, 0);
  shaped_.assign(size_t(model->num_vertices()) * 3, 0);
  shaped_ok_ = false;
  acc_w_.assign(kNumJoints, 0);
  acc_y_.assign(kNumJoints * 3, 0);
  touched_.assign(kNumJoints, 0);
  anc_.assign(kNumJoints * kMaxDepth, -1);
  nanc_.assign(kNumJoints, 0);
  for (int j = 0; j < kNumJoints; ++j) {
    int n = 0;
    for (int a = j; a >= 0; a = kJointParents[a]) {
      if (n >= kMaxDepth) return Status::Error("Evaluator::init: skeleton deeper than kMaxDepth");
      anc_[j * kMaxDepth + n++] = a;
    }
    nanc_[j] = n;
  }
  return Status::Ok();
}

// Forward kinematics (see the header): rest joints J(φ), local/global rotations, joint positions,
// and for Jacobians the world rotation axes ω_{j,a} and dT_j/dφ.
void Evaluator::forward_(const Params& p, bool want_jac) {
  const int S = m_->num_shape();
  const double* J0 = m_->joints0_.data();
  for (int i = 0; i < kNumJoints * 3; ++i) {
    double v = J0[i];
    const double* d = djr_.data() + size_t(i) * S;
    for (int k = 0; k < S; ++k) v += d[k] * p.phi[k];
    jr_[i] = v;
  }
  double Jl[9];
  for (int j = 0; j < kNumJoints; ++j) {
    double* R = &rl_[9 * j];
    rodrigues(p.theta[j], R, want_jac ? Jl : nullptr);
    const int par = kJointParents[j];
    const double* Rp = par < 0 ? kC : &rg_[9 * par];
    mat_mul(Rp, R, &rg_[9 * j]);
    if (par < 0) {
      for (int a = 0; a < 3; ++a) tj_[a] = p.t[a];
    } else {
      double off[3], r[3];
      for (int a = 0; a < 3; ++a) off[a] = jr_[3 * j + a] - jr_[3 * par + a];
      mat_vec(Rp, off, r);
      for (int a = 0; a < 3; ++a) tj_[3 * j + a] = tj_[3 * par + a] + r[a];
    }
    if (want_jac) {
      // ω_{j,a} = Rp · Jl e_a, stored as omega_[9j + 3a + i].
      double RJ[9];
      mat_mul(Rp, Jl, RJ);
      for (int a = 0; a < 3; ++a)
        for (int i = 0; i < 3; ++i) omega_[9 * j + 3 * a + i] = RJ[3 * i + a];
      // dT_j/dφ = dT_p/dφ + Rp (dJ_j − dJ_p)   (Eq.: T_j = T_p + Rp (J_j − J_p))
      double* D = &dtj_dphi_[size_t(j) * 3 * S];
      if (par < 0) {
        for (int q = 0; q < 3 * S; ++q) D[q] = 0;
      } else {
        const double* Dp = &dtj_dphi_[size_t(par) * 3 * S];
        for (int k = 0; k < S; ++k) {
          double dj[3];
          for (int a = 0; a < 3; ++a) dj[a] = djr_[(3 * j + a) * S + k] - djr_[(3 * par + a) * S + k];
          double r[3];
          mat_vec(Rp, dj, r);
          for (int a = 0; a < 3; ++a) D[a * S + k] = Dp[a * S + k] + r[a];
        }
      }
    }
  }
  // b_j = T_j − Rg_j J_j (so a skinned point is Σ w (Rg x + b)); G^φ_j = dT_j/dφ − Rg_j dJ_j/dφ.
  for (int j = 0; j < kNumJoints; ++j) {
    double r[3];
    mat_vec(&rg_[9 * j], &jr_[3 * j], r);
    for (int a = 0; a < 3; ++a) bj_[3 * j + a] = tj_[3 * j + a] - r[a];
    if (want_jac) {
      const double* Rg = &rg_[9 * j];
      double* G = &gphi_[size_t(j) * 3 * S];
      const double* D = &dtj_dphi_[size_t(j) * 3 * S];
      for (int k = 0; k < S; ++k)
        for (int a = 0; a < 3; ++a) {
          double s = D[a * S + k];
          for (int b = 0; b < 3; ++b) s -= Rg[3 * a + b] * djr_[(3 * j + b) * S + k];
          G[a * S + k] = s;
        }
    }
  }
}

// Adds WEIGHT × (posed joint j) to OUT and its Jacobian rows (3 x P) to JAC.
void Evaluator::add_joint_(int j, double weight, double* out, double* jac) const {
  for (int a = 0; a < 3; ++a) out[a] += weight * tj_[3 * j + a];
  if (!jac) return;
  const int S = m_->num_shape();
  // θ of strict ancestors k: ω_{k,a} × (T_j − T_k)   (T_j does not depend on θ_j)
  for (int n = 1; n < nanc_[j]; ++n) {
    const int k = anc_[j * kMaxDepth + n];
    double u[3];
    for (int a = 0; a < 3; ++a) u[a] = tj_[3 * j + a] - tj_[3 * k + a];
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(&omega_[9 * k + 3 * a], u, c);
      for (int i = 0; i < 3; ++i) jac[i * P_ + 3 * k + a] += weight * c[i];
    }
  }
  const double* D = &dtj_dphi_[size_t(j) * 3 * S];
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < S; ++k) jac[i * P_ + kNumDof + k] += weight * D[i * S + k];
    jac[i * P_ + m_->col_t(i)] += weight;
  }
}

// Adds WEIGHT × (posed vertex v) to OUT and its Jacobian rows to JAC.
void Evaluator::add_vertex_(const Params& p, int v, double weight, double* out, double* jac) {
  const int V = m_->num_vertices(), S = m_->num_shape(), E = m_->num_expr();
  const float* sb = m_->shape_.data();
  const float* eb = m_->expr_.data();
  const int F = m_->num_expr_vertices();
  const int slot = m_->expr_slot_[v];
  double x[3];
  for (int a = 0; a < 3; ++a) {
    double s = m_->rest_[3 * v + a];
    for (int k = 0; k < S; ++k) s += p.phi[k] * sb[(size_t(k) * V + v) * 3 + a];
    if (slot >= 0)
      for (int k = 0; k < E; ++k) s += p.sigma[k] * eb[(size_t(k) * F + slot) * 3 + a];
    x[a] = s;
  }
  const int32_t* js = &m_->skin_j_[kMaxInfluences * v];
  const double* ws = &m_->skin_wd_[kMaxInfluences * v];
  double Mv[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  int ntouch = 0;
  for (int q = 0; q < kMaxInfluences; ++q) {
    const double w = ws[q];
    if (w == 0) continue;
    const int j = js[q];
    const double* Rg = &rg_[9 * j];
    double y[3];
    mat_vec(Rg, x, y);
    for (int a = 0; a < 3; ++a) y[a] += bj_[3 * j + a];  // y_j = Rg_j (x − J_j) + T_j
    for (int a = 0; a < 3; ++a) out[a] += weight * w * y[a];
    if (!jac) continue;
    for (int i = 0; i < 9; ++i) Mv[i] += w * Rg[i];
    for (int n = 0; n < nanc_[j]; ++n) {
      const int k = anc_[j * kMaxDepth + n];
      if (!touched_[k]) {
        touched_[k] = 1;
        touch_list_[ntouch++] = k;
        acc_w_[k] = 0;
        acc_y_[3 * k] = acc_y_[3 * k + 1] = acc_y_[3 * k + 2] = 0;
      }
      acc_w_[k] += w;
      for (int a = 0; a < 3; ++a) acc_y_[3 * k + a] += w * y[a];
    }
    // φ through the joints: Σ w G^φ_j
    const double* G = &gphi_[size_t(j) * 3 * S];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < S; ++k) jac[i * P_ + kNumDof + k] += weight * w * G[i * S + k];
  }
  if (!jac) return;
  // θ_k: ω_{k,a} × (Σ_{i below k} w_i y_i − (Σ w_i) T_k)
  for (int n = 0; n < ntouch; ++n) {
    const int k = touch_list_[n];
    touched_[k] = 0;
    double u[3];
    for (int a = 0; a < 3; ++a) u[a] = acc_y_[3 * k + a] - acc_w_[k] * tj_[3 * k + a];
    for (int a = 0; a < 3; ++a) {
      double c[3];
      cross(&omega_[9 * k + 3 * a], u, c);
      for (int i = 0; i < 3; ++i) jac[i * P_ + 3 * k + a] += weight * c[i];
    }
  }
  // φ through the vertex: Mv S_k(v); σ: Mv E_k(v); t: identity.
  for (int k = 0; k < S; ++k) {
    const float* s = sb + (size_t(k) * V + v) * 3;
    for (int i = 0; i < 3; ++i)
      jac[i * P_ + kNumDof + k] += weight * (Mv[3 * i] * s[0] + Mv[3 * i + 1] * s[1] + Mv[3 * i + 2] * s[2]);
  }
  if (slot >= 0)
    for (int k = 0; k < E; ++k) {
      const float* e = eb + (size_t(k) * F + slot) * 3;
      for (int i = 0; i < 3; ++i)
        jac[i * P_ + kNumDof + S + k] += weight * (Mv[3 * i] * e[0] + Mv[3 * i + 1] * e[1] + Mv[3 * i + 2] * e[2]);
    }
  for (int i = 0; i < 3; ++i) jac[i * P_ + m_->col_t(i)] += weight;
}

void Evaluator::joints(const Params& p, double* out, double* jac) {
  forward_(p, jac != nullptr);
  if (jac) std::memset(jac, 0, sizeof(double) * size_t(3 * kNumJoints) * P_);
  for (int j = 0; j < kNumJoints; ++j) {
    out[3 * j] = out[3 * j + 1] = out[3 * j + 2] = 0;
    add_joint_(j, 1.0, out + 3 * j, jac ? jac + size_t(3 * j) * P_ : nullptr);
  }
}

void Evaluator::keypoints(const Params& p, const int* ids, int n, double* out, double* jac) {
  forward_(p, jac != nullptr);
  if (jac) std::memset(jac, 0, sizeof(double) * size_t(3 * n) * P_);
  for (int q = 0; q < n; ++q) {
    double* o = out + 3 * q;
    double* jr = jac ? jac + size_t(3 * q) * P_ : nullptr;
    o[0] = o[1] = o[2] = 0;
    const int k = ids[q];
    if (k < 0 || k >= kNumKeypoints) continue;  // caller bug: reported as the origin
    const Term* t = nullptr;
    const int nj = m_->keypoint_joint_terms(k, &t);
    for (int i = 0; i < nj; ++i) add_joint_(t[i].index, t[i].weight, o, jr);
    const int nv = m_->keypoint_vertex_terms(k, &t);
    for (int i = 0; i < nv; ++i) add_vertex_(p, t[i].index, t[i].weight, o, jr);
  }
}

namespace {
// Linear blend skinning of the N-influence vertices ORDER[0..n) (BodyModel::skin_order_):
// x' = M x + b with M = Σ_q w_q Rg_{j_q} and b = Σ_q w_q b_{j_q} summed over the vertex's non-zero
// weights in increasing q from +0 — the operations, in the order, of a loop over every q that skips
// w == 0 — then x'_a = ((M_a0 x_0 + M_a1 x_1) + M_a2 x_2) + b_a.
template <int N>
void skin_group(const int32_t* order, int n, const uint8_t* qs, const int32_t* js, const double* ws, const double* rg,
                const double* bj, const double* x, double* out) {
  // With SSE2 (every x86-64) two of these sums per instruction, each lane one scalar sum (so every
  // rounding is the scalar one): rows 0 and 1 of M column by column (c0 = (M_00, M_10), c1, c2) with
  // (b_0, b_1); row 2 as (M_20, M_21) and (M_22, b_2).
  for (int i = 0; i < n; ++i) {
    const int v = order[i];
    const int code = qs[v];
#if !defined(__SSE2__)
    double M[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0};
    for (int k = 0; k < N; ++k) {
      const int q = kMaxInfluences * v + ((code >> (2 * k)) & 3);
      const double w = ws[q];
      const double* R = rg + 9 * js[q];
      const double* B = bj + 3 * js[q];
      for (int e = 0; e < 9; ++e) M[e] += w * R[e];
      for (int a = 0; a < 3; ++a) b[a] += w * B[a];
    }
    const double* xv = x + 3 * size_t(v);
    for (int a = 0; a < 3; ++a) out[3 * size_t(v) + a] = M[3 * a] * xv[0] + M[3 * a + 1] * xv[1] + M[3 * a + 2] * xv[2] + b[a];
#else
    __m128d c0 = _mm_setzero_pd(), c1 = c0, c2 = c0, b01 = c0, r2 = c0, m22b2 = c0;
    for (int k = 0; k < N; ++k) {
      const int q = kMaxInfluences * v + ((code >> (2 * k)) & 3);
      const __m128d w = _mm_set1_pd(ws[q]);
      const double* R = rg + 9 * js[q];
      const double* B = bj + 3 * js[q];
      c0 = _mm_add_pd(c0, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 0), R + 3)));
      c1 = _mm_add_pd(c1, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 1), R + 4)));
      c2 = _mm_add_pd(c2, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 2), R + 5)));
      b01 = _mm_add_pd(b01, _mm_mul_pd(w, _mm_loadu_pd(B)));
      r2 = _mm_add_pd(r2, _mm_mul_pd(w, _mm_loadu_pd(R + 6)));
      m22b2 = _mm_add_pd(m22b2, _mm_mul_pd(w, _mm_loadh_pd(_mm_load_sd(R + 8), B + 2)));
    }
    const double* xv = x + 3 * size_t(v);
    double* o = out + 3 * size_t(v);
    // Rows 0, 1: ((M_a0 x_0 + M_a1 x_1) + M_a2 x_2) + b_a in both lanes at once.
    const __m128d x0 = _mm_set1_pd(xv[0]), x1 = _mm_set1_pd(xv[1]), x2 = _mm_set1_pd(xv[2]);
    __m128d o01 = _mm_add_pd(_mm_mul_pd(c0, x0), _mm_mul_pd(c1, x1));
    o01 = _mm_add_pd(_mm_add_pd(o01, _mm_mul_pd(c2, x2)), b01);
    _mm_storeu_pd(o, o01);
    double m2[2], mb[2];
    _mm_storeu_pd(m2, r2);
    _mm_storeu_pd(mb, m22b2);
    o[2] = m2[0] * xv[0] + m2[1] * xv[1] + mb[0] * xv[2] + mb[1];
#endif
  }
}
static_assert(kMaxInfluences == 4, "Evaluator::vertices calls skin_group<0..4>");
}  // namespace

void Evaluator::vertices(const Params& p, double* out, const int* jac_ids, int n_jac, double* jac) {
  forward_(p, jac != nullptr && n_jac > 0);
  if (out) {
    const int V = m_->num_vertices(), S = m_->num_shape(), E = m_->num_expr(), F = m_->num_expr_vertices();
    // Blend shapes (Σ φ_k S_k, Σ σ_k E_k) into the rest mesh, then skin: x' = Σ w (Rg x + b).
    double* x = shaped_.data();
    const bool same_shape = shaped_ok_ && std::memcmp(shaped_phi_, p.phi, sizeof(double) * size_t(S)) == 0 &&
                            std::memcmp(shaped_sigma_, p.sigma, sizeof(double) * size_t(E)) == 0;
    if (!same_shape) {  // else shaped_ already holds this blend (the same operations on the same φ, σ)
      const float* rest = m_->rest_.data();
      for (int i = 0; i < 3 * V; ++i) x[i] = rest[i];
      for (int k = 0; k < S; ++k) {
        const double c = p.phi[k];
        if (c == 0) continue;
        const float* s = m_->shape_.data() + size_t(k) * 3 * V;
        for (int i = 0; i < 3 * V; ++i) x[i] += c * s[i];
      }
      for (int k = 0; k < E; ++k) {
        const double c = p.sigma[k];
        if (c == 0) continue;
        const float* e = m_->expr_.data() + size_t(k) * 3 * F;
        const int32_t* fv = m_->expr_v_.data();
        for (int f = 0; f < F; ++f)
          for (int a = 0; a < 3; ++a) x[3 * fv[f] + a] += c * e[3 * f + a];
      }
      std::memcpy(shaped_phi_, p.phi, sizeof(double) * size_t(S));
      std::memcpy(shaped_sigma_, p.sigma, sizeof(double) * size_t(E));
      shaped_ok_ = true;
    }
    const int32_t* js = m_->skin_j_.data();
    const double* ws = m_->skin_wd_.data();
    const int32_t* order = m_->skin_order_.data();
    const uint8_t* qs = m_->skin_q_.data();
    const int* g = m_->skin_group_;
    skin_group<0>(order + g[0], g[1] - g[0], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<1>(order + g[1], g[2] - g[1], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<2>(order + g[2], g[3] - g[2], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<3>(order + g[3], g[4] - g[3], qs, js, ws, rg_.data(), bj_.data(), x, out);
    skin_group<4>(order + g[4], g[5] - g[4], qs, js, ws, rg_.data(), bj_.data(), x, out);
  }
  if (jac && n_jac > 0) {
    std::memset(jac, 0, sizeof(double) * size_t(3 * n_jac) * P_);
    for (int q = 0; q < n_jac; ++q) {
      double o[3] = {0, 0, 0};
      const int v = jac_ids[q];
      if (v < 0 || v >= m_->num_vertices()) continue;
      add_vertex_(p, v, 1.0, o, jac + size_t(3 * q) * P_);
    }
  }
}

}  // namespace model
}  // namespace mtc
