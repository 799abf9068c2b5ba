// model/body_model.cpp — the skeleton and keypoint tables and the loader of .mtcmodel files (the
// table in body_model.h); the evaluator is model/evaluator.cpp.
#include "model/body_model.h"

#include <cmath>
#include <cstdio>
#include <cstring>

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

}  // namespace model
}  // namespace mtc
