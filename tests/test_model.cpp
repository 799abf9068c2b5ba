// Tests of src/model (the open total-body model built by `weights_tool build-body`, see
// mk/model.mk): skinning weights, rest pose vs the source mesh (read independently through
// Python's zipfile), subtree locality, analytic Jacobians vs central finite differences, shape
// consistency of the joint regressor, the CMU pose prior on held-out frames, refusal of corrupt /
// wrong-version files, and no allocation per evaluator call.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/container.h"
#include "core/crc32.h"
#include "core/prng.h"
#include "model/body_model.h"
#include "support.h"

using namespace mtc;
using namespace mtc::model;

namespace {

constexpr double kWeightSumTol = 1e-5;     // float storage of the weights
constexpr double kRestTol = 1e-6;          // metres; the model stores the source floats
constexpr double kFdRelTol = 1e-4;         // the bound on |analytic - FD| / |FD|
constexpr double kFdStep = 1e-6;           // central difference step (radians / units / metres)

const BodyModel* shared_model() {
  static BodyModel m;
  static bool tried = false, ok = false;
  if (!tried) {
    tried = true;
    const std::string p = mtc_test::model_path("body.mtcmodel");
    if (!p.empty()) {
      const Status s = BodyModel::load_file(p, &m);
      if (!s.ok()) FAIL_CHECK(s.message());
      ok = s.ok();
    }
  }
  return ok ? &m : nullptr;
}

Params random_params(const BodyModel& m, uint64_t seed) {
  Prng r(seed);
  Params p;
  for (int j = 0; j < kNumJoints; ++j)
    for (int a = 0; a < 3; ++a) p.theta[j][a] = 0.35 * r.normal();
  for (int k = 0; k < m.num_shape(); ++k) p.phi[k] = r.normal();
  for (int k = 0; k < m.num_expr(); ++k) p.sigma[k] = r.uniform(0, 0.6);
  p.t[0] = 0.1;
  p.t[1] = -0.2;
  p.t[2] = 3.0;
  return p;
}

// Perturbs parameter column C of P by D.
void perturb(const BodyModel& m, Params* p, int c, double d) {
  if (c < kNumDof) p->theta[c / 3][c % 3] += d;
  else if (c < m.col_sigma(0)) p->phi[c - kNumDof] += d;
  else if (c < m.col_t(0)) p->sigma[c - m.col_sigma(0)] += d;
  else p->t[c - m.col_t(0)] += d;
}

// Largest over columns of ||analytic - fd|| / max(||fd||, floor), floor = 1e-6 * the largest
// column norm (columns that are numerically zero are compared absolutely against that floor).
template <class F>
double fd_check(const BodyModel& m, const Params& p0, int rows, const std::vector<double>& jac, F eval) {
  const int P = m.num_params();
  std::vector<double> fp(rows), fm(rows), fd(size_t(rows) * P);
  double maxnorm = 0;
  for (int c = 0; c < P; ++c) {
    Params a = p0, b = p0;
    perturb(m, &a, c, kFdStep);
    perturb(m, &b, c, -kFdStep);
    eval(a, fp.data());
    eval(b, fm.data());
    double n = 0;
    for (int r = 0; r < rows; ++r) {
      fd[size_t(r) * P + c] = (fp[r] - fm[r]) / (2 * kFdStep);
      n += fd[size_t(r) * P + c] * fd[size_t(r) * P + c];
    }
    maxnorm = std::fmax(maxnorm, std::sqrt(n));
  }
  double worst = 0;
  for (int c = 0; c < P; ++c) {
    double e = 0, n = 0;
    for (int r = 0; r < rows; ++r) {
      const double d = jac[size_t(r) * P + c] - fd[size_t(r) * P + c];
      e += d * d;
      n += fd[size_t(r) * P + c] * fd[size_t(r) * P + c];
    }
    worst = std::fmax(worst, std::sqrt(e) / std::fmax(std::sqrt(n), 1e-6 * maxnorm));
  }
  return worst;
}

bool in_subtree(int k, int j) {
  for (int a = k; a >= 0; a = kJointParents[a])
    if (a == j) return true;
  return false;
}

// Positions of the MakeHuman base mesh read straight from human.dae, extracted by Python's
// zipfile (an implementation independent of weights_tool's ZIP reader).
bool source_positions(std::vector<double>* out) {
  const std::string zae = mtc_test::asset_path("human.zae");
  if (zae.empty()) return false;
  const std::string dir = "build/test_model_tmp";
  const std::string cmd = "mkdir -p " + dir + " && python3 -m zipfile -e '" + zae + "' " + dir + " 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    FAIL_CHECK("could not extract human.dae with python3 -m zipfile");
    return false;
  }
  std::ifstream f(dir + "/human.dae");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string x = ss.str();
  const std::string key = "id=\"human-base-Position-array\">";
  const size_t a = x.find(key);
  if (a == std::string::npos) {
    FAIL_CHECK("human.dae: no human-base-Position-array");
    return false;
  }
  std::istringstream in(x.substr(a + key.size(), x.find('<', a + key.size()) - a - key.size()));
  double v;
  while (in >> v) out->push_back(v);
  return true;
}

}  // namespace

TEST_SUITE("model") {

TEST_CASE("skeleton tables are consistent") {
  for (int j = 1; j < kNumJoints; ++j) {
    CHECK(kJointParents[j] >= 0);
    CHECK(kJointParents[j] < j);
  }
  CHECK(kJointParents[0] == -1);
  CHECK(std::string(kJointNames[hand_joint(kLeft, kThumb, 0)]) == "l_thumb1");
  CHECK(std::string(kJointNames[hand_joint(kRight, kPinky, 3)]) == "r_pinky4");
  CHECK(std::string(keypoint_name(kKpBody + kLeftHeel)) == "body/left_heel");
  CHECK(std::string(keypoint_name(kKpFace + 152)) == "face/152");
}

TEST_CASE("skinning weights are non-negative, sum to 1, fingers and face bound correctly") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  const int V = m->num_vertices();
  CHECK(V == 13380);
  int bad = 0;
  for (int v = 0; v < V; ++v) {
    double s = 0;
    for (int k = 0; k < kMaxInfluences; ++k) {
      const float w = m->skin_weights()[4 * v + k];
      if (w < 0) ++bad;
      s += w;
    }
    if (std::fabs(s - 1) > kWeightSumTol) ++bad;
  }
  CHECK(bad == 0);
  // Every vertex of a fingertip joint's regressor set (the finger's end cap) is skinned only to
  // joints of that same finger.
  for (int s = 0; s < 2; ++s)
    for (int f = 0; f < 5; ++f) {
      const int tip = hand_joint(Side(s), Finger(f), 3);
      const int first = hand_joint(Side(s), Finger(f), 0);
      for (int q = m->joint_regressor_ptr()[tip]; q < m->joint_regressor_ptr()[tip + 1]; ++q) {
        const int v = m->joint_regressor_terms()[q].index;
        for (int k = 0; k < kMaxInfluences; ++k) {
          const int j = m->skin_joints()[4 * v + k];
          if (m->skin_weights()[4 * v + k] > 0) CHECK_MESSAGE((j >= first && j < first + 4), "tip vertex " << v << " of " << std::string(kJointNames[tip]) << " skinned to " << std::string(kJointNames[j]));
        }
      }
    }
  // Face landmark vertices: head (and, at the jaw line, neck) only.
  int face_bad = 0;
  for (int k = kKpFace; k < kKpFace + kNumFaceKp; ++k) {
    const Term* t = nullptr;
    const int n = m->keypoint_vertex_terms(k, &t);
    CHECK(n == 3);
    for (int i = 0; i < n; ++i)
      for (int q = 0; q < kMaxInfluences; ++q) {
        const int j = m->skin_joints()[4 * t[i].index + q];
        if (m->skin_weights()[4 * t[i].index + q] > 0 && j != kHead && j != kNeck) ++face_bad;
      }
  }
  CHECK(face_bad == 0);
}

TEST_CASE("skinning weights are smooth over the mesh (no specks) and no vertex mixes two fingers") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  const int V = m->num_vertices(), T = m->num_triangles();
  std::vector<std::vector<int>> nb(V);
  for (int t = 0; t < T; ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = m->triangles()[3 * t + k], b = m->triangles()[3 * t + (k + 1) % 3];
      nb[a].push_back(b);
      nb[b].push_back(a);
    }
  auto dense = [&](int v, double* w) {
    for (int j = 0; j < kNumJoints; ++j) w[j] = 0;
    for (int k = 0; k < kMaxInfluences; ++k) w[m->skin_joints()[4 * v + k]] += m->skin_weights()[4 * v + k];
  };
  // A speck is a vertex whose weights differ from the mean of its neighbours' by more than half
  // of the total weight (L1 > 1): a vertex bound to another bone than everything around it.
  double worst = 0;
  int specks = 0, mixed = 0;
  std::vector<double> w(kNumJoints), mean(kNumJoints), u(kNumJoints);
  for (int v = 0; v < V; ++v) {
    std::sort(nb[v].begin(), nb[v].end());
    nb[v].erase(std::unique(nb[v].begin(), nb[v].end()), nb[v].end());
    dense(v, w.data());
    std::fill(mean.begin(), mean.end(), 0.0);
    for (int n : nb[v]) {
      dense(n, u.data());
      for (int j = 0; j < kNumJoints; ++j) mean[j] += u[j] / double(nb[v].size());
    }
    double l1 = 0;
    for (int j = 0; j < kNumJoints; ++j) l1 += std::fabs(w[j] - mean[j]);
    worst = std::fmax(worst, l1);
    if (l1 > 1.0) {
      ++specks;
      MESSAGE("speck: vertex " << v << " top joint " << std::string(kJointNames[m->skin_joints()[4 * v]]) << " w " << m->skin_weights()[4 * v] << ", L1 " << l1);
    }
    int fingers = 0;
    for (int s = 0; s < 2; ++s)
      for (int f = 0; f < 5; ++f) {
        double fw = 0;
        for (int k = 0; k < 4; ++k) fw += w[hand_joint(Side(s), Finger(f), k)];
        if (fw > 0.02) ++fingers;
      }
    if (fingers > 1 && w[kWristL] + w[kWristR] < 0.02) ++mixed;  // finger vertices (no wrist share)
  }
  MESSAGE("largest L1 gap between a vertex's weights and its neighbours' mean: " << worst << "; specks (> 1): " << specks
          << "; wrist-free vertices on two fingers: " << mixed);
  CHECK(specks == 0);
  CHECK(mixed == 0);
}

TEST_CASE("rest pose reproduces the source mesh") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  std::vector<double> src;
  REQUIRE(source_positions(&src));
  REQUIRE(src.size() == size_t(3 * m->num_vertices()));
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  Params p;  // θ = 0, φ = 0, σ = 0; t puts the pelvis at C·J_pelvis so that C·X_cam = model frame
  const double* J = m->rest_joints();
  p.t[0] = J[0];
  p.t[1] = -J[1];
  p.t[2] = -J[2];
  std::vector<double> v(src.size());
  ev.vertices(p, v.data(), nullptr, 0, nullptr);
  // The rest mesh is the source made sex-neutral: only the front of the chest moves, back along
  // −z (half the source's breasts taken off). Everywhere else, and in x and y everywhere, it is
  // the source.
  double worst = 0, worst_chest_z = 0;
  int moved = 0, outside = 0;
  for (int i = 0; i < m->num_vertices(); ++i) {
    worst = std::fmax(worst, std::fabs(v[3 * i] - src[3 * i]));
    worst = std::fmax(worst, std::fabs(-v[3 * i + 1] - src[3 * i + 1]));
    const double dz = -v[3 * i + 2] - src[3 * i + 2];
    if (std::fabs(dz) < kRestTol) continue;
    ++moved;
    worst_chest_z = std::fmax(worst_chest_z, std::fabs(dz));
    // the torso's front half (z > 0; its back is at z ≈ −0.08) between the waist and the neck
    const bool chest = std::fabs(src[3 * i]) < 0.2 && src[3 * i + 1] > 1.0 && src[3 * i + 1] < 1.46 && src[3 * i + 2] > 0;
    if (!chest) ++outside;
  }
  MESSAGE("rest pose vs human.dae: max abs difference in x, y " << worst << " m; " << moved << " vertices moved in z, at most "
                                                                  << worst_chest_z << " m, " << outside << " outside the front chest");
  CHECK(worst < kRestTol);
  CHECK(outside == 0);
  CHECK(moved > 100);
  CHECK(worst_chest_z > 0.005);  // the breasts were there
  CHECK(worst_chest_z < 0.03);
  // φ_sex = +1 gives back the source's chest: the sex basis's z part is what the rest took off.
  int ks = -1;
  for (int k = 0; k < m->num_shape(); ++k)
    if (m->shape_name(k) == "sex") ks = k;
  REQUIRE(ks >= 0);
  const float* S = m->shape_basis() + size_t(ks) * 3 * m->num_vertices();
  double worst_f = 0;
  for (int i = 0; i < m->num_vertices(); ++i)
    worst_f = std::fmax(worst_f, std::fabs(double(m->rest_vertices()[3 * i + 2]) + S[3 * i + 2] - src[3 * i + 2]));
  MESSAGE("rest + sex basis vs human.dae, z: max abs difference " << worst_f << " m");
  CHECK(worst_f < kRestTol);
}

TEST_CASE("rotating one joint moves only its subtree") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  const int V = m->num_vertices();
  std::vector<double> v0(3 * V), v1(3 * V), j0(3 * kNumJoints), j1(3 * kNumJoints);
  Params p0 = random_params(*m, 7);
  ev.vertices(p0, v0.data(), nullptr, 0, nullptr);
  ev.joints(p0, j0.data(), nullptr);
  for (int j : {int(kElbowL), int(kKneeR), int(kSpine2), int(kHead), hand_joint(kLeft, kIndex, 1),
                hand_joint(kRight, kThumb, 0), int(kCollarR)}) {
    CAPTURE(kJointNames[j]);
    Params p = p0;
    p.theta[j][0] += 0.4;
    p.theta[j][1] -= 0.3;
    ev.vertices(p, v1.data(), nullptr, 0, nullptr);
    ev.joints(p, j1.data(), nullptr);
    int moved_outside = 0, moved_inside = 0;
    for (int i = 0; i < V; ++i) {
      double w_sub = 0;
      for (int k = 0; k < kMaxInfluences; ++k)
        if (in_subtree(m->skin_joints()[4 * i + k], j)) w_sub += m->skin_weights()[4 * i + k];
      const double d = std::fabs(v1[3 * i] - v0[3 * i]) + std::fabs(v1[3 * i + 1] - v0[3 * i + 1]) +
                       std::fabs(v1[3 * i + 2] - v0[3 * i + 2]);
      if (w_sub == 0 && d > 1e-12) ++moved_outside;
      if (w_sub > 0.5 && d > 1e-4) ++moved_inside;
    }
    CHECK(moved_outside == 0);
    CHECK(moved_inside > 0);
    for (int k = 0; k < kNumJoints; ++k) {
      const double d = std::fabs(j1[3 * k] - j0[3 * k]) + std::fabs(j1[3 * k + 1] - j0[3 * k + 1]) +
                       std::fabs(j1[3 * k + 2] - j0[3 * k + 2]);
      if (!in_subtree(k, j) || k == j) CHECK(d < 1e-12);
    }
  }
}

TEST_CASE("analytic Jacobians match central finite differences") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  const int P = m->num_params();
  const Params p = random_params(*m, 11);
  {
    std::vector<double> out(3 * kNumJoints), jac(size_t(3 * kNumJoints) * P);
    ev.joints(p, out.data(), jac.data());
    const double e = fd_check(*m, p, 3 * kNumJoints, jac, [&](const Params& q, double* o) { ev.joints(q, o, nullptr); });
    MESSAGE("joints: worst column relative error " << e);
    CHECK(e <= kFdRelTol);
  }
  {
    // Body keypoints (joints, face landmarks, ear/heel/toe vertices), hand tips, face landmarks.
    std::vector<int> ids;
    for (int k = 0; k < kNumBodyKp; ++k) ids.push_back(kKpBody + k);
    for (int k : {0, 4, 8, 12, 20}) ids.push_back(kKpHandL + k);
    for (int k : {1, 5, 16}) ids.push_back(kKpHandR + k);
    for (int k : {1, 13, 14, 61, 152, 291, 386}) ids.push_back(kKpFace + k);
    const int n = int(ids.size());
    std::vector<double> out(3 * n), jac(size_t(3 * n) * P);
    ev.keypoints(p, ids.data(), n, out.data(), jac.data());
    const double e = fd_check(*m, p, 3 * n, jac, [&](const Params& q, double* o) { ev.keypoints(q, ids.data(), n, o, nullptr); });
    MESSAGE("keypoints: worst column relative error " << e);
    CHECK(e <= kFdRelTol);
  }
  {
    // Vertices: a face vertex (expression), fingertip, foot, armpit, random ones.
    std::vector<int> ids = {m->expr_vertices()[m->num_expr_vertices() / 2], m->joint_regressor_terms()[m->joint_regressor_ptr()[hand_joint(kLeft, kMiddle, 3)]].index};
    Prng r(3);
    for (int k = 0; k < 10; ++k) ids.push_back(int(r.below(uint64_t(m->num_vertices()))));
    const int n = int(ids.size());
    std::vector<double> all(3 * size_t(m->num_vertices())), jac(size_t(3 * n) * P);
    ev.vertices(p, all.data(), ids.data(), n, jac.data());
    const double e = fd_check(*m, p, 3 * n, jac, [&](const Params& q, double* o) {
      ev.vertices(q, all.data(), nullptr, 0, nullptr);
      for (int i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) o[3 * i + a] = all[3 * size_t(ids[i]) + a];
    });
    MESSAGE("vertices: worst column relative error " << e);
    CHECK(e <= kFdRelTol);
  }
}

TEST_CASE("shape bases move the regressed joints consistently") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  const int V = m->num_vertices();
  std::vector<double> verts(3 * V), joints(3 * kNumJoints);
  // 1. For random φ, the posed joints at θ = 0 equal the regressor applied to the shaped mesh.
  Params p = random_params(*m, 5);
  for (auto& th : p.theta) th[0] = th[1] = th[2] = 0;
  for (int k = 0; k < m->num_expr(); ++k) p.sigma[k] = 0;
  ev.vertices(p, verts.data(), nullptr, 0, nullptr);
  ev.joints(p, joints.data(), nullptr);
  double worst = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    double r[3] = {0, 0, 0};
    for (int q = m->joint_regressor_ptr()[j]; q < m->joint_regressor_ptr()[j + 1]; ++q)
      for (int a = 0; a < 3; ++a) r[a] += m->joint_regressor_terms()[q].weight * verts[3 * m->joint_regressor_terms()[q].index + a];
    for (int a = 0; a < 3; ++a) worst = std::fmax(worst, std::fabs(r[a] - joints[3 * j + a]));
  }
  CHECK(worst < 1e-9);
  // 2. Every one of the 62 joints is an affine combination of vertices (weights sum to 1), so
  //    under the stature basis — a vertical stretch of the mesh about the floor y = 0 — every joint
  //    keeps its x and z and its height scales by the same factor as the mesh's top vertex.
  {
    auto pose_rest = [&](double st, std::vector<double>* vv, std::vector<double>* jj) {
      Params q;
      for (int k = 0; k < m->num_shape(); ++k)
        if (m->shape_name(k) == "stature") q.phi[k] = st;
      ev.vertices(q, vv->data(), nullptr, 0, nullptr);
      ev.joints(q, jj->data(), nullptr);
    };
    std::vector<double> v0(3 * V), j0(3 * kNumJoints);
    pose_rest(0, &v0, &j0);
    pose_rest(1, &verts, &joints);
    // Camera frame at θ = 0, t = 0: y_cam = −(y_model − y_pelvis(φ)), z_cam = −(z_model − z_pelvis);
    // a vertical stretch y -> r·y about the floor scales every y_cam by r and keeps x, z.
    auto top = [&](const std::vector<double>& vv) {
      double lo = 1e9;
      for (int i = 0; i < V; ++i) lo = std::fmin(lo, vv[3 * i + 1]);
      return lo;
    };
    const double ratio = top(verts) / top(v0);
    double worst_xz = 0, worst_y = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      worst_xz = std::fmax(worst_xz, std::fabs(joints[3 * j] - j0[3 * j]) + std::fabs(joints[3 * j + 2] - j0[3 * j + 2]));
      worst_y = std::fmax(worst_y, std::fabs(joints[3 * j + 1] - ratio * j0[3 * j + 1]));
    }
    MESSAGE("stature +1: top-vertex height ratio " << ratio << "; joints: worst x/z change " << worst_xz
                                                      << " m, worst height off the common ratio " << worst_y << " m");
    CHECK(ratio > 1.02);  // 4.2 % per unit, the build's stature SD
    CHECK(worst_xz < 1e-6);
    CHECK(worst_y < 1e-6);
  }
}

// Measurements a tape measure would take, written here independently of weights_tool's own, on
// the rest pose (θ = 0) in the model frame (camera y and z flipped back).
struct BodyMeasures {
  double v[12];
};
BodyMeasures measure_body(const BodyModel& m, Evaluator& ev, const Params& q, std::vector<double>& verts) {
  const int V = m.num_vertices();
  double J[3 * kNumJoints];
  ev.vertices(q, verts.data(), nullptr, 0, nullptr);
  ev.joints(q, J, nullptr);
  for (int i = 0; i < V; ++i) { verts[3 * i + 1] *= -1; verts[3 * i + 2] *= -1; }
  for (int j = 0; j < kNumJoints; ++j) { J[3 * j + 1] *= -1; J[3 * j + 2] *= -1; }
  int ids[3] = {kKpFace + 152, kKpBody + kLeftHeel, kKpBody + kLeftFootIndex};
  double kp[9];
  ev.keypoints(q, ids, 3, kp, nullptr);
  for (int k = 0; k < 3; ++k) { kp[3 * k + 1] *= -1; kp[3 * k + 2] *= -1; }
  auto jd = [&](int a, int b) {
    return std::sqrt((J[3 * a] - J[3 * b]) * (J[3 * a] - J[3 * b]) + (J[3 * a + 1] - J[3 * b + 1]) * (J[3 * a + 1] - J[3 * b + 1]) +
                     (J[3 * a + 2] - J[3 * b + 2]) * (J[3 * a + 2] - J[3 * b + 2]));
  };
  double lo = 1e9, hi = -1e9;
  for (int i = 0; i < V; ++i) { lo = std::fmin(lo, verts[3 * i + 1]); hi = std::fmax(hi, verts[3 * i + 1]); }
  // Waist: mean horizontal distance of the torso's vertices at spine1 height from the spine1 joint.
  double waist = 0;
  int nw = 0;
  for (int i = 0; i < V; ++i)
    if (std::fabs(verts[3 * i + 1] - J[3 * kSpine1 + 1]) < 0.01 && std::fabs(verts[3 * i]) < 0.16) {
      waist += std::hypot(verts[3 * i] - J[3 * kSpine1], verts[3 * i + 2] - J[3 * kSpine1 + 2]);
      ++nw;
    }
  // Thigh: mean distance from the hip->knee segment of the vertices around its middle fifth.
  double thigh = 0;
  int nt = 0;
  {
    const double* a = J + 3 * kHipL;
    const double* b = J + 3 * kKneeL;
    const double e[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double L2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    for (int i = 0; i < V; ++i) {
      const double* p = &verts[3 * i];
      const double t = ((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1] + (p[2] - a[2]) * e[2]) / L2;
      if (t < 0.4 || t > 0.6 || p[0] < 0.02) continue;
      const double r = std::sqrt(std::pow(p[0] - a[0] - t * e[0], 2) + std::pow(p[1] - a[1] - t * e[1], 2) + std::pow(p[2] - a[2] - t * e[2], 2));
      if (r < 0.15) { thigh += r; ++nt; }
    }
  }
  BodyMeasures r;
  r.v[0] = hi - lo;                                                    // stature
  r.v[1] = jd(kHipL, kKneeL) + jd(kKneeL, kAnkleL);                    // leg length
  r.v[2] = jd(kShoulderR, kElbowR) + jd(kElbowR, kWristR);             // arm length
  r.v[3] = jd(kPelvis, kNeck);                                         // torso length
  r.v[4] = jd(kShoulderL, kShoulderR);                                 // shoulder width
  r.v[5] = jd(kHipL, kHipR);                                           // hip width
  r.v[6] = nw ? waist / nw : 0;                                        // torso girth (mean radius)
  r.v[7] = nt ? thigh / nt : 0;                                        // limb girth (thigh radius)
  r.v[8] = hi - kp[1];                                                 // head: top to chin
  r.v[9] = jd(kWristL, hand_joint(kLeft, kMiddle, 3));                 // hand length
  r.v[10] = std::hypot(kp[3] - kp[6], kp[5] - kp[8]);                  // foot length (heel-toe)
  r.v[11] = jd(kNeck, kHead);                                          // neck length
  return r;
}

TEST_CASE("each named shape basis changes what its name says, by an adult-sized amount") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  const int V = m->num_vertices();
  std::vector<double> verts(3 * V);
  // Name, measurement index, plausible change per unit (1 SD) in metres: bounds from adult
  // anthropometric spreads (stature SD ~7 cm, segment lengths 1-3 cm, girths < 1.5 cm) — wide on
  // purpose, they catch a basis that does nothing or explodes, not tuned to the build's numbers.
  struct Case { const char* name; int meas; double lo, hi; };
  const Case cases[] = {{"stature", 0, 0.04, 0.10},       {"leg_length", 1, 0.01, 0.05},   {"arm_length", 2, 0.008, 0.04},
                        {"torso_length", 3, 0.008, 0.04}, {"shoulder_width", 4, 0.01, 0.04}, {"hip_width", 5, 0.008, 0.04},
                        {"torso_girth", 6, 0.002, 0.02},  {"limb_girth", 7, 0.001, 0.012}, {"head_size", 8, 0.003, 0.02},
                        {"hand_size", 9, 0.004, 0.02},    {"foot_size", 10, 0.004, 0.02},  {"neck_length", 11, 0.004, 0.03}};
  REQUIRE(m->num_shape() >= 12);
  const BodyMeasures b0 = measure_body(*m, ev, Params(), verts);
  for (const Case& c : cases) {
    const std::string name = c.name;
    CAPTURE(name);
    int k = -1;
    for (int q = 0; q < m->num_shape(); ++q)
      if (m->shape_name(q) == c.name) k = q;
    REQUIRE(k >= 0);
    Params pp, pm;
    pp.phi[k] = 1;
    pm.phi[k] = -1;
    const BodyMeasures bp = measure_body(*m, ev, pp, verts), bm = measure_body(*m, ev, pm, verts);
    const double up = bp.v[c.meas] - b0.v[c.meas], down = b0.v[c.meas] - bm.v[c.meas];
    MESSAGE(name << ": +1 changes its measurement by " << up << " m, -1 by " << -down << " m; stature by "
                   << bp.v[0] - b0.v[0] << " m");
    CHECK(up > c.lo);
    CHECK(up < c.hi);
    CHECK(down > c.lo);
    CHECK(down < c.hi);
    // Not just a disguised change of size: relative to its value, the named measurement changes
    // more than stature does.
    if (c.meas != 0) CHECK(std::fabs(up) / b0.v[c.meas] > std::fabs(bp.v[0] - b0.v[0]) / b0.v[0]);
  }
  // φ ~ N(0, I) gives plausible adults: 200 seeded draws; stature within adult range, every other
  // measurement within ±25 % of the rest body's (adult ±3 SD of breadths and lengths is ~±20 %;
  // girths ±35 %).
  // The first 12 bases draw from one stream (the same draws as a 12-basis model), the sex axis
  // from its own.
  Prng r(2024), rsex(2025);
  double smin = 1e9, smax = 0, worst_rel = 0, rel[12] = {};
  for (int n = 0; n < 200; ++n) {
    Params q;
    for (int k = 0; k < m->num_shape(); ++k) q.phi[k] = m->shape_name(k) == "sex" ? rsex.normal() : r.normal();
    const BodyMeasures b = measure_body(*m, ev, q, verts);
    smin = std::fmin(smin, b.v[0]);
    smax = std::fmax(smax, b.v[0]);
    CHECK(b.v[0] > 1.40);
    CHECK(b.v[0] < 2.00);
    for (int k = 1; k < 12; ++k) rel[k] = std::fmax(rel[k], std::fabs(b.v[k] / b0.v[k] - 1));
  }
  for (int k = 1; k < 12; ++k) worst_rel = std::fmax(worst_rel, rel[k]);
  MESSAGE("largest relative change per measurement: leg " << rel[1] << " arm " << rel[2] << " torso " << rel[3] << " shoulder " << rel[4]
          << " hip " << rel[5] << " waist " << rel[6] << " thigh " << rel[7] << " head " << rel[8] << " hand " << rel[9] << " foot "
          << rel[10] << " neck " << rel[11]);
  for (int k = 1; k < 12; ++k) {
    CAPTURE(k);
    // Girths vary more (body mass); the neck joint pair is only 12 cm apart, so the few mm that
    // stature, torso and head bases move those joints show up large in relative terms; shoulder
    // width also spans the two sexes (the sex axis: 2 cm per unit on 27 cm between the joints).
    CHECK(rel[k] < (k == 6 || k == 7 ? 0.35 : k == 11 || k == 4 ? 0.30 : 0.25));
  }
  MESSAGE("rest measurements (m): stature " << b0.v[0] << ", leg " << b0.v[1] << ", arm " << b0.v[2] << ", torso " << b0.v[3]
          << ", shoulder " << b0.v[4] << ", hip " << b0.v[5] << ", waist r " << b0.v[6] << ", thigh r " << b0.v[7]
          << ", head " << b0.v[8] << ", hand " << b0.v[9] << ", foot " << b0.v[10] << ", neck " << b0.v[11]);
  MESSAGE("largest relative change of a non-stature measurement over the draws: " << worst_rel);
  MESSAGE("200 draws of φ ~ N(0, I): stature " << smin << " .. " << smax << " m (rest " << b0.v[0] << ")");
}

TEST_CASE("shape bases are orthogonal in the mesh-edge inner product") {
  // Σ over unique triangle edges (a, b) of (S_a − S_b)·(T_a − T_b) (weights_tool build_shape).
  const BodyModel* m = shared_model();
  REQUIRE(m);
  const int V = m->num_vertices(), T = m->num_triangles(), S = m->num_shape();
  std::vector<std::pair<int, int>> edges;
  for (int t = 0; t < T; ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = m->triangles()[3 * t + k], b = m->triangles()[3 * t + (k + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b)});
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<double> G(size_t(S) * S, 0.0);
  for (int a = 0; a < S; ++a)
    for (int b = a; b < S; ++b) {
      const float* A = m->shape_basis() + size_t(a) * 3 * V;
      const float* B = m->shape_basis() + size_t(b) * 3 * V;
      double d = 0;
      for (auto& e : edges)
        for (int c = 0; c < 3; ++c)
          d += (double(A[3 * e.first + c]) - A[3 * e.second + c]) * (double(B[3 * e.first + c]) - B[3 * e.second + c]);
      G[size_t(a) * S + b] = G[size_t(b) * S + a] = d;
    }
  // The sex axis is left out of Gram–Schmidt by design (chest, shoulders and hips together);
  // it must still be no duplicate of another basis.
  double worst = 0, worst_sex = 0;
  for (int a = 0; a < S; ++a)
    for (int b = a + 1; b < S; ++b) {
      const double c = std::fabs(G[size_t(a) * S + b]) / std::sqrt(G[size_t(a) * S + a] * G[size_t(b) * S + b]);
      if (m->shape_name(a) == "sex" || m->shape_name(b) == "sex")
        worst_sex = std::fmax(worst_sex, c);
      else
        worst = std::fmax(worst, c);
    }
  MESSAGE("largest |cos| between two shape bases: " << worst << "; between sex and another: " << worst_sex);
  CHECK(worst < 1e-3);  // float storage of the bases
  CHECK(worst_sex < 0.95);
}

TEST_CASE("the sex basis flattens or fills the chest, moves shoulders and hips, leaves hands and face alone") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  const int V = m->num_vertices();
  int ks = -1;
  for (int k = 0; k < m->num_shape(); ++k)
    if (m->shape_name(k) == "sex") ks = k;
  REQUIRE(ks >= 0);
  const float* R = m->rest_vertices();
  const float* S = m->shape_basis() + size_t(ks) * 3 * V;
  // 1. Chest projection (model frame): the foremost point of each breast box (4–13 cm off the
  //    midline, 1.15–1.28 m high) ahead of the foremost midline point in the same height band.
  auto projection = [&](double phi) {
    double mid = -1e9, side[2] = {-1e9, -1e9};
    for (int i = 0; i < V; ++i) {
      const double x = R[3 * i] + phi * S[3 * i], y = R[3 * i + 1] + phi * S[3 * i + 1], z = R[3 * i + 2] + phi * S[3 * i + 2];
      if (y < 1.15 || y > 1.28) continue;
      if (std::fabs(x) < 0.015) mid = std::fmax(mid, z);
      if (std::fabs(x) > 0.04 && std::fabs(x) < 0.13) side[x > 0] = std::fmax(side[x > 0], z);
    }
    return 0.5 * (side[0] + side[1]) - mid;
  };
  const double pm = projection(-1), p0 = projection(0), pp = projection(1);
  MESSAGE("chest ahead of the sternum: male end (-1) " << pm << " m, rest " << p0 << " m, female end (+1) " << pp << " m");
  CHECK(pp - pm > 0.01);
  CHECK(pm < p0);
  CHECK(p0 < pp);
  CHECK(pm < 0.006);  // flat: at most a few mm of pectoral ahead of the sternum
  // 2. Joints: shoulders closer and hips wider at +1; left and right mirror each other; midline
  //    joints stay on the midline; every hand joint moves exactly with its wrist.
  std::vector<double> J0(3 * kNumJoints), J1(3 * kNumJoints);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  Params q;
  ev.joints(q, J0.data(), nullptr);
  q.phi[ks] = 1;
  ev.joints(q, J1.data(), nullptr);
  auto dist = [](const std::vector<double>& J, int a, int b) {
    return std::sqrt(std::pow(J[3 * a] - J[3 * b], 2) + std::pow(J[3 * a + 1] - J[3 * b + 1], 2) + std::pow(J[3 * a + 2] - J[3 * b + 2], 2));
  };
  const double dsh = dist(J1, kShoulderL, kShoulderR) - dist(J0, kShoulderL, kShoulderR);
  const double dhip = dist(J1, kHipL, kHipR) - dist(J0, kHipL, kHipR);
  MESSAGE("sex +1: shoulder joints " << dsh << " m apart, hip joints " << dhip << " m");
  CHECK(dsh < -0.01);
  CHECK(dsh > -0.04);
  CHECK(dhip > 0.003);
  CHECK(dhip < 0.03);
  // Joint offsets relative to the pelvis (the evaluator's frame follows the pelvis).
  auto d = [&](int j, int a) { return (J1[3 * j + a] - J1[a]) - (J0[3 * j + a] - J0[a]); };
  const int pairs[][2] = {{kHipL, kHipR}, {kKneeL, kKneeR}, {kAnkleL, kAnkleR}, {kCollarL, kCollarR},
                          {kShoulderL, kShoulderR}, {kElbowL, kElbowR}, {kWristL, kWristR}};
  double asym = 0, off_mid = 0, hand_off = 0;
  for (auto& pr : pairs)
    asym = std::fmax(asym, std::fabs(d(pr[0], 0) + d(pr[1], 0)) + std::fabs(d(pr[0], 1) - d(pr[1], 1)) + std::fabs(d(pr[0], 2) - d(pr[1], 2)));
  for (int j : {kSpine1, kSpine2, kSpine3, kNeck, kHead}) off_mid = std::fmax(off_mid, std::fabs(d(j, 0)));
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 20; ++k)
      for (int a = 0; a < 3; ++a)
        hand_off = std::fmax(hand_off, std::fabs(d((s ? kHandR : kHandL) + k, a) - d(s ? kWristR : kWristL, a)));
  MESSAGE("sex +1: left/right asymmetry of joint moves " << asym << " m; midline joints off the midline by " << off_mid
                                                          << " m; hand joints off their wrist's move by " << hand_off << " m");
  CHECK(asym < 2e-3);
  CHECK(off_mid < 1e-3);
  CHECK(hand_off < 1e-6);
  // 3. Hands and face keep their shape: the face (the expression region's vertices skinned
  //    mainly to the head; the region's neck part follows the shoulders by a mm) does not move, a
  //    hand's vertices move with its wrist joint (rigidly, a translation).
  double face = 0, hand = 0;
  for (int f = 0; f < m->num_expr_vertices(); ++f) {
    const int i = m->expr_vertices()[f];
    if (m->skin_joints()[4 * i] != kHead) continue;
    face = std::fmax(face, std::fabs(S[3 * i]) + std::fabs(S[3 * i + 1]) + std::fabs(S[3 * i + 2]));
  }
  const double* dJ = m->joint_shape_jacobian();
  const int NS = m->num_shape();
  for (int i = 0; i < V; ++i) {
    const int j0 = m->skin_joints()[4 * i];
    const bool in_hand = (j0 >= kHandL || j0 == kWristL || j0 == kWristR) && m->skin_weights()[4 * i] > 0.999;
    if (!in_hand) continue;
    const int w = (j0 >= kHandR || j0 == kWristR) ? kWristR : kWristL;
    for (int a = 0; a < 3; ++a) hand = std::fmax(hand, std::fabs(S[3 * i + a] - dJ[size_t(3 * w + a) * NS + ks]));
  }
  MESSAGE("sex basis: largest face-region move " << face << " m; hand vertices off their wrist's move by " << hand << " m");
  CHECK(face < 1e-5);  // 10 µm: float storage and the shoulder field's fade at the neck
  CHECK(hand < 1e-5);
  // 4. Smooth: no vertex moves much unlike its neighbours (a speck or a crease would). The largest
  //    gap between a vertex's move and its neighbours' mean, against the largest move.
  std::vector<std::vector<int>> nb(V);
  for (int t = 0; t < m->num_triangles(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = m->triangles()[3 * t + k], b = m->triangles()[3 * t + (k + 1) % 3];
      nb[a].push_back(b);
      nb[b].push_back(a);
    }
  double gap = 0, big = 0;
  for (int i = 0; i < V; ++i) {
    if (nb[i].empty()) continue;
    double mean[3] = {0, 0, 0};
    for (int o : nb[i])
      for (int a = 0; a < 3; ++a) mean[a] += S[3 * o + a] / double(nb[i].size());
    gap = std::fmax(gap, std::sqrt(std::pow(S[3 * i] - mean[0], 2) + std::pow(S[3 * i + 1] - mean[1], 2) + std::pow(S[3 * i + 2] - mean[2], 2)));
    big = std::fmax(big, std::sqrt(std::pow(S[3 * i], 2) + std::pow(S[3 * i + 1], 2) + std::pow(S[3 * i + 2], 2)));
  }
  MESSAGE("sex basis: largest move " << big << " m, largest gap to the neighbours' mean " << gap << " m (" << gap / big << ")");
  CHECK(gap < 0.1 * big);
}

TEST_CASE("expression bases: jaw open parts the lips, every basis stays on the face") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  REQUIRE(m->num_expr() >= 12);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  int jaw = -1;
  for (int k = 0; k < m->num_expr(); ++k)
    if (m->expr_name(k) == "jaw_open") jaw = k;
  REQUIRE(jaw >= 0);
  // Face landmarks: 13 upper inner lip, 14 lower inner lip, 0 upper outer, 17 lower outer, 152 chin,
  // 1 nose tip, 10 forehead (MediaPipe numbering).
  const int lms[] = {13, 14, 0, 17, 152, 1, 10};
  int ids[7];
  for (int i = 0; i < 7; ++i) ids[i] = kKpFace + lms[i];
  double a[21], b[21];
  Params p;
  ev.keypoints(p, ids, 7, a, nullptr);
  p.sigma[jaw] = 1;
  ev.keypoints(p, ids, 7, b, nullptr);
  auto moved = [&](int i) { return std::sqrt(std::pow(b[3 * i] - a[3 * i], 2) + std::pow(b[3 * i + 1] - a[3 * i + 1], 2) + std::pow(b[3 * i + 2] - a[3 * i + 2], 2)); };
  // Camera frame: y down. The lower lip and chin drop by centimetres, the upper lip, nose and
  // forehead stay (within 2 mm).
  const double gap0 = a[3 * 1 + 1] - a[3 * 0 + 1], gap1 = b[3 * 1 + 1] - b[3 * 0 + 1];
  MESSAGE("jaw_open = 1: inner-lip gap " << gap0 * 1000 << " -> " << gap1 * 1000 << " mm; chin moved " << moved(4) * 1000
                                         << " mm, upper lip " << moved(2) * 1000 << " mm, nose " << moved(5) * 1000 << " mm");
  CHECK(gap1 - gap0 > 0.01);
  CHECK(moved(4) > 0.01);
  CHECK(moved(3) > 0.01);
  CHECK(moved(2) < 0.002);
  CHECK(moved(5) < 0.002);
  CHECK(moved(6) < 1e-9);
  // Every expression basis is zero outside the face region (vertices above the neck joint).
  const int V = m->num_vertices();
  std::vector<double> v0(3 * V), v1(3 * V);
  Params q;
  ev.vertices(q, v0.data(), nullptr, 0, nullptr);
  for (int k = 0; k < m->num_expr(); ++k) q.sigma[k] = 1;
  ev.vertices(q, v1.data(), nullptr, 0, nullptr);
  const double neck_y = -(m->rest_joints()[3 * kNeck + 1] - m->rest_joints()[1]);  // camera y of the neck joint
  int off_face = 0, on_face = 0;
  for (int i = 0; i < V; ++i) {
    const double d = std::fabs(v1[3 * i] - v0[3 * i]) + std::fabs(v1[3 * i + 1] - v0[3 * i + 1]) + std::fabs(v1[3 * i + 2] - v0[3 * i + 2]);
    if (d > 1e-12) (v0[3 * i + 1] < neck_y ? on_face : off_face)++;
  }
  MESSAGE(on_face << " vertices move under the expressions, " << off_face << " of them below the neck joint");
  CHECK(on_face > 200);
  CHECK(off_face == 0);
}

TEST_CASE("the CMU pose prior scores held-out frames far better than random poses") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  const GaussianPrior pr = m->body_prior();
  REQUIRE(pr.dim == 63);
  REQUIRE(m->num_holdout() > 50);
  double held = 0;
  std::vector<double> th(kNumDof, 0.0);
  for (int f = 0; f < m->num_holdout(); ++f) {
    for (int i = 0; i < 63; ++i) th[3 + i] = m->holdout_theta()[63 * f + i];
    held += prior_score(pr, th.data());
  }
  held /= m->num_holdout();
  Prng r(99);
  double rnd = 0, rnd_lim = 0;
  const int N = 500;
  for (int f = 0; f < N; ++f) {
    for (int i = 0; i < 63; ++i) th[3 + i] = r.uniform(-M_PI, M_PI);
    rnd += prior_score(pr, th.data());
    for (int i = 0; i < 63; ++i) th[3 + i] = r.uniform(m->limit_lo()[3 + i], m->limit_hi()[3 + i]);
    rnd_lim += prior_score(pr, th.data());
  }
  rnd /= N;
  rnd_lim /= N;
  MESSAGE("mean ||A(θ-μ)||²: held-out CMU " << held << ", uniform [-π,π] " << rnd << ", uniform within limits " << rnd_lim);
  CHECK(held * 20 < rnd);
  CHECK(held * 5 < rnd_lim);
  // Hand prior: the mean pose scores 0, a hyper-extended sideways finger scores high.
  const GaussianPrior hp = m->hand_prior(kLeft);
  std::vector<double> h(kNumDof, 0.0);
  for (int i = 0; i < hp.dim; ++i) h[hp.first_dof + i] = hp.mean[i];
  CHECK(prior_score(hp, h.data()) < 1e-9);
  h[3 * hand_joint(kLeft, kIndex, 1) + 0] += 1.0;
  h[3 * hand_joint(kLeft, kIndex, 1) + 2] += 1.0;
  CHECK(prior_score(hp, h.data()) > 25);
}

TEST_CASE("corrupt, wrong-kind and wrong-version model files fail with a clear message") {
  const std::string path = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!path.empty());
  std::ifstream f(path, std::ios::binary);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.size() > 1000);
  auto aligned_load = [](const std::vector<uint8_t>& b, const std::string& label) {
    std::vector<uint8_t> buf(b.size() + 64);
    uint8_t* p = buf.data() + (64 - reinterpret_cast<uintptr_t>(buf.data()) % 64) % 64;
    std::memcpy(p, b.data(), b.size());
    BodyModel m;
    return BodyModel::load_memory(p, b.size(), label, &m);
  };
  CHECK(aligned_load(bytes, "good").ok());
  {  // a flipped byte in the data: checksum
    std::vector<uint8_t> b = bytes;
    b[b.size() / 2] ^= 0x5a;
    const Status s = aligned_load(b, "flipped.mtcmodel");
    CHECK(!s.ok());
    CHECK(s.message().find("flipped.mtcmodel") != std::string::npos);
  }
  {  // truncated
    std::vector<uint8_t> b(bytes.begin(), bytes.begin() + bytes.size() / 3);
    CHECK(!aligned_load(b, "short.mtcmodel").ok());
  }
  // Rebuild the file with one change each, through the container writer.
  Container c;
  REQUIRE(Container::open_file(path, &c).ok());
  auto rebuild = [&](const char* kind, const std::string& meta, const std::string& drop, const std::string& reshape) {
    ContainerWriter w(kind);
    for (const TensorView& t : c.tensors()) {
      if (t.name == drop) continue;
      std::vector<int64_t> shape = t.shape;
      uint64_t bytes_n = t.byte_size;
      if (t.name == reshape) { shape = {t.shape[0], 3}; bytes_n = uint64_t(t.shape[0]) * 3 * 4; }
      REQUIRE(w.add(t.name, t.dtype, shape, t.data, size_t(bytes_n)).ok());
    }
    w.set_metadata(meta);
    return w.serialize();
  };
  std::string meta = c.metadata();
  {
    std::string m2 = meta;
    m2.replace(m2.find("model_version=1"), 15, "model_version=2");
    const Status s = aligned_load(rebuild("BODY", m2, "", ""), "v2.mtcmodel");
    CHECK(!s.ok());
    CHECK(s.message().find("model_version=2") != std::string::npos);
    MESSAGE(s.message());
  }
  {
    const Status s = aligned_load(rebuild("NET", meta, "", ""), "net.mtcnet");
    CHECK(!s.ok());
    MESSAGE(s.message());
  }
  {
    const Status s = aligned_load(rebuild("BODY", meta, "skin_weights", ""), "missing.mtcmodel");
    CHECK(!s.ok());
    CHECK(s.message().find("skin_weights") != std::string::npos);
    MESSAGE(s.message());
  }
  {
    const Status s = aligned_load(rebuild("BODY", meta, "", "skin_weights"), "shape.mtcmodel");
    CHECK(!s.ok());
    CHECK(s.message().find("skin_weights") != std::string::npos);
    MESSAGE(s.message());
  }
  // One basis more than Params holds (kMaxShape φ, kMaxExpr σ): refused at load, naming the bound.
  for (const char* basis : {"shape_basis", "expr_basis"}) {
    const int64_t cap = std::string(basis) == "shape_basis" ? kMaxShape : kMaxExpr;
    ContainerWriter w("BODY");
    std::vector<float> grown;
    for (const TensorView& t : c.tensors()) {
      if (t.name != basis) {
        REQUIRE(w.add(t.name, t.dtype, t.shape, t.data, size_t(t.byte_size)).ok());
        continue;
      }
      REQUIRE(t.shape[0] <= cap);
      grown.assign(size_t(cap + 1) * size_t(t.shape[1]) * 3, 0.f);
      std::memcpy(grown.data(), t.data, size_t(t.byte_size));
      REQUIRE(w.add(t.name, t.dtype, {cap + 1, t.shape[1], 3}, grown.data(), grown.size() * 4).ok());
    }
    w.set_metadata(meta);
    const Status s = aligned_load(w.serialize(), "grown.mtcmodel");
    CHECK(!s.ok());
    CHECK_MESSAGE(s.message().find("grown.mtcmodel") != std::string::npos, s.message());
    CHECK_MESSAGE(s.message().find("at most " + std::to_string(cap)) != std::string::npos, s.message());
  }
}

// The mesh as the plain formula: blend (rest + Σ φ_k S_k + Σ σ_k E_k, zero coefficients skipped),
// then per vertex M = Σ_q w_q Rg_j, b = Σ_q w_q (T_j − Rg_j J_j) over every q with w_q != 0 in
// increasing q, x' = M x + b, from the evaluator's own forward kinematics of the same call.
void direct_vertices(const BodyModel& m, const Evaluator& ev, const Params& p, std::vector<double>* out) {
  const int V = m.num_vertices(), S = m.num_shape(), E = m.num_expr(), F = m.num_expr_vertices();
  std::vector<double> x(3 * size_t(V));
  for (size_t i = 0; i < x.size(); ++i) x[i] = m.rest_vertices()[i];
  for (int k = 0; k < S; ++k)
    if (p.phi[k] != 0)
      for (size_t i = 0; i < x.size(); ++i) x[i] += p.phi[k] * m.shape_basis()[size_t(k) * 3 * V + i];
  for (int k = 0; k < E; ++k)
    if (p.sigma[k] != 0)
      for (int f = 0; f < F; ++f)
        for (int a = 0; a < 3; ++a)
          x[3 * size_t(m.expr_vertices()[f]) + a] += p.sigma[k] * m.expr_basis()[(size_t(k) * F + f) * 3 + a];
  const double* rg = ev.global_rotations();
  const double* tj = ev.joint_positions();
  const double* jr = ev.rest_joints();
  out->assign(3 * size_t(V), 0);
  for (int v = 0; v < V; ++v) {
    double s = 0;
    for (int q = 0; q < kMaxInfluences; ++q) s += m.skin_weights()[kMaxInfluences * v + q];
    double M[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0};
    for (int q = 0; q < kMaxInfluences; ++q) {
      const double w = m.skin_weights()[kMaxInfluences * v + q] / s;
      if (w == 0) continue;
      const int j = m.skin_joints()[kMaxInfluences * v + q];
      const double* R = rg + 9 * j;
      for (int e = 0; e < 9; ++e) M[e] += w * R[e];
      for (int a = 0; a < 3; ++a) {
        const double bj = tj[3 * j + a] - (R[3 * a] * jr[3 * j] + R[3 * a + 1] * jr[3 * j + 1] + R[3 * a + 2] * jr[3 * j + 2]);
        b[a] += w * bj;
      }
    }
    const double* xv = &x[3 * size_t(v)];
    for (int a = 0; a < 3; ++a)
      (*out)[3 * size_t(v) + a] = M[3 * a] * xv[0] + M[3 * a + 1] * xv[1] + M[3 * a + 2] * xv[2] + b[a];
  }
}

TEST_CASE("vertices: the grouped SSE2 skinning and the reused blend equal the plain formula bit for bit") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev, fresh;
  REQUIRE(ev.init(m).ok());
  REQUIRE(fresh.init(m).ok());
  const size_t n = 3 * size_t(m->num_vertices());
  std::vector<double> got(n), ref, again(n);
  Params p = random_params(*m, 7);
  p.phi[2] = 0;    // a skipped shape coefficient
  p.sigma[3] = 0;  // and a skipped expression one
  for (int call = 0; call < 4; ++call) {
    // 0: fresh blend; 1: new pose, same φ, σ (the blend reused); 2: σ changed; 3: φ changed.
    if (call == 1) p.theta[5][1] += 0.2, p.t[0] += 0.05;
    if (call == 2) p.sigma[0] += 0.1;
    if (call == 3) p.phi[1] = -p.phi[1];
    CAPTURE(call);
    ev.vertices(p, got.data(), nullptr, 0, nullptr);
    direct_vertices(*m, ev, p, &ref);
    CHECK(std::memcmp(got.data(), ref.data(), n * sizeof(double)) == 0);
    fresh.init(m);  // a new evaluator: no blend to reuse
    fresh.vertices(p, again.data(), nullptr, 0, nullptr);
    CHECK(std::memcmp(got.data(), again.data(), n * sizeof(double)) == 0);
  }
}

TEST_CASE("evaluator calls allocate nothing") {
  const BodyModel* m = shared_model();
  REQUIRE(m);
  Evaluator ev;
  REQUIRE(ev.init(m).ok());
  const int P = m->num_params();
  const Params p = random_params(*m, 1);
  std::vector<int> ids(kNumKeypoints);
  for (int k = 0; k < kNumKeypoints; ++k) ids[k] = k;
  std::vector<double> kp(3 * kNumKeypoints), kjac(size_t(3 * kNumKeypoints) * P), jo(3 * kNumJoints),
      jjac(size_t(3 * kNumJoints) * P), verts(3 * size_t(m->num_vertices())), vjac(size_t(3 * 8) * P);
  const int vids[8] = {0, 1, 100, 5000, 9000, 12000, 13000, 13379};
  mtc_test::AllocCounter counter;
  ev.joints(p, jo.data(), jjac.data());
  ev.keypoints(p, ids.data(), kNumKeypoints, kp.data(), kjac.data());
  ev.keypoints(p, ids.data(), kNumBodyKp, kp.data(), nullptr);
  ev.vertices(p, verts.data(), vids, 8, vjac.data());
  ev.vertices(p, verts.data(), nullptr, 0, nullptr);
  CHECK(counter.count() == 0);
}

}  // TEST_SUITE
