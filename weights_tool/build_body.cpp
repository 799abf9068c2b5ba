// weights_tool build-body — builds models/body.mtcmodel, mtc's open total-body model, from:
//   --mesh human.zae        MakeHuman base mesh (Collada in a ZIP; 13,380 vertices, metres, Y up)
//   --face FILE.data --face-js LOADER.js   MediaPipe canonical face model (468 landmarks)
//   --bvh 01_01.bvh --bvh 01_03.bvh        CMU mocap for the body pose prior
//   -o OUT.mtcmodel
// Everything is deterministic (no randomness, fixed iteration orders): the same inputs give the
// same bytes. The tensor table written here is documented in src/model/body_model.cpp.
//
// Method (model frame: metres, Y up, facing +Z, the person's left = +X)
//  1. Mesh: quads split into triangles (a,b,c)+(a,c,d); per-corner UVs kept.
//  2. Joints (62, Adam layout) from the geometry of the A-pose mesh. No skeleton ships with the
//     mesh, so each joint is the centroid of a vertex set located geometrically:
//       torso/neck/head: horizontal slabs of the torso at heights set from the crotch height and the
//         stature H (anatomical proportions), centroid pulled half-way toward the back half
//         (the spine is dorsal); hips/collars: half-slabs of one side;
//       limbs: rings of vertices perpendicular to the limb axis (arm axis = principal axis of the
//         arm's vertices; leg axis hip->ankle) at proportional positions, re-centred twice;
//       fingers: geodesic distance (Dijkstra over mesh edges) from the wrist ring; fingertips are
//         the maxima of separate finger components, a finger's web is the geodesic level where
//         its component merges with a neighbour's; joints are centroids of iso-distance bands at
//         phalanx proportions (proximal:middle:distal = 0.45:0.30:0.25 of MCP->tip).
//     The same vertex sets form the joint regressor R_J (uniform weights), so J(φ) = R_J x(φ).
//  3. Skinning: bone heat (weights_tool/skin_heat.h): per bone a heat field diffused over the
//     surface from the vertices whose nearest *visible* bone it is, so weights are smooth across
//     every joint and an arm never pulls the waist it hangs beside; restricted by region (each
//     finger to its own bones, the face faded onto the head above the chin); arm-chain weights that leaked onto the
//     torso flank fade out by the surface/space distance ratio from the wrist; top 4 kept,
//     normalised.
//  4. Shape: 12 hand-designed displacement fields, each one standard deviation of adult
//     variation, in priority order: stature (vertical stretch about the floor), leg / arm / torso
//     length, shoulder / hip width, torso / limb girth, head / hand / foot size, neck length.
//     Gram–Schmidt in that order under the mesh-edge (Dirichlet) inner product
//     Σ_edges (d1_a − d1_b)·(d2_a − d2_b), so the first ones keep their meaning; each orthogonal
//     field is rescaled so one unit still changes its named measurement (measure_shape) by the
//     raw 1-SD amount, hence φ ~ N(0, I) spans plausible adults (tests/test_model.cpp checks).
//  5. Face: the canonical face model is registered onto the head (similarity ICP, closest
//     vertices), each landmark snapped to its closest head triangle (barycentric point).
//     Expressions: 18 displacement fields placed from the registered landmarks.
//  6. Keypoints: BlazePose 33 from joints, face landmarks and foot vertices; hands from joints.
//  7. Priors: CMU BVH retargeted (global bone rotations mapped through rest-pose alignment
//     rotations), μ and A = Σ^(-1/2) of joints 1..21; the hand prior from anatomical finger
//     frames (flexion axis ⟂ bone and palm normal); joint limits.
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // false positives inside Eigen's products
#endif
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <queue>
#include <string>
#include <vector>

#include "body_assets.h"
#include "skin_heat.h"
#include "core/container.h"
#include "model/body_model.h"
#include "tool.h"

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using mtc::Status;
namespace M = mtc::model;

namespace {

struct Mesh {
  std::vector<Vector3d> v;
  std::vector<std::array<int, 3>> tri, tri_uv;
  std::vector<float> uv;
  std::vector<std::vector<std::pair<int, double>>> adj;  // neighbours with edge lengths
};

bool g_verbose = false;
#define LOG(...) \
  do {           \
    if (g_verbose) std::fprintf(stderr, __VA_ARGS__); \
  } while (0)

// ------------------------------------------------------------------------------ vertex sets
using VSet = std::vector<int>;
Vector3d centroid(const Mesh& m, const VSet& s) {
  Vector3d c = Vector3d::Zero();
  for (int i : s) c += m.v[i];
  return s.empty() ? c : Vector3d(c / double(s.size()));
}
// Vertices with |(v-p).n| < h and distance from the axis line (p, n) < r, filtered by KEEP.
template <class F>
VSet ring(const Mesh& m, const Vector3d& p, const Vector3d& n, double h, double r, F keep) {
  VSet s;
  for (int i = 0; i < int(m.v.size()); ++i) {
    const Vector3d d = m.v[i] - p;
    const double a = d.dot(n);
    if (std::fabs(a) < h && (d - a * n).norm() < r && keep(i)) s.push_back(i);
  }
  return s;
}

// Torso joint: slab at height y (half-height h), |x| < xmax, centroid pulled toward the back half.
// Returns the vertex set with per-vertex weights (uniform over the slab + uniform over its back half,
// averaged), so the regressor stays a fixed linear combination of vertices.
struct WSet {
  std::vector<std::pair<int, double>> w;
  Vector3d pos(const Mesh& m) const {
    Vector3d c = Vector3d::Zero();
    for (auto& e : w) c += e.second * m.v[e.first];
    return c;
  }
};
WSet uniform(const VSet& s) {
  WSet r;
  for (int i : s) r.w.push_back({i, 1.0 / double(s.size())});
  return r;
}
WSet torso_slab(const Mesh& m, double y, double h, double xlo, double xhi, double back_blend) {
  // The slab's four extreme vertices (min/max x, min/max z): their mean is the centre of the
  // slab's bounding box, insensitive to uneven vertex density; BACK_BLEND moves weight from the
  // front vertex to the back one (the spine lies dorsally).
  int e[4] = {-1, -1, -1, -1};  // xmin, xmax, zmin (back), zmax (front)
  for (int i = 0; i < int(m.v.size()); ++i) {
    const Vector3d& p = m.v[i];
    if (std::fabs(p.y() - y) >= h || p.x() <= xlo || p.x() >= xhi) continue;
    if (e[0] < 0 || p.x() < m.v[e[0]].x()) e[0] = i;
    if (e[1] < 0 || p.x() > m.v[e[1]].x()) e[1] = i;
  }
  if (e[0] < 0) return WSet();
  // Front/back extremes within a strip around the slab's mid x (so they lie on its mid line).
  const double xc = 0.5 * (m.v[e[0]].x() + m.v[e[1]].x());
  for (int i = 0; i < int(m.v.size()); ++i) {
    const Vector3d& p = m.v[i];
    if (std::fabs(p.y() - y) >= h || std::fabs(p.x() - xc) > 0.012) continue;
    if (e[2] < 0 || p.z() < m.v[e[2]].z()) e[2] = i;
    if (e[3] < 0 || p.z() > m.v[e[3]].z()) e[3] = i;
  }
  if (e[2] < 0) return WSet();
  WSet r;
  std::map<int, double> acc;
  acc[e[0]] += 0.25;
  acc[e[1]] += 0.25;
  acc[e[2]] += 0.25 + 0.25 * back_blend;
  acc[e[3]] += 0.25 - 0.25 * back_blend;
  for (auto& q : acc)
    if (q.second > 0) r.w.push_back(q);
  return r;
}

// ----------------------------------------------------------------------------- small helpers
Vector3d principal_axis(const Mesh& m, const VSet& s, Vector3d* mean) {
  *mean = centroid(m, s);
  Matrix3d C = Matrix3d::Zero();
  for (int i : s) C += (m.v[i] - *mean) * (m.v[i] - *mean).transpose();
  Eigen::SelfAdjointEigenSolver<Matrix3d> es(C);
  return es.eigenvectors().col(2);
}
Matrix3d rot_between(const Vector3d& a, const Vector3d& b) {  // minimal rotation taking a to b
  const Vector3d u = a.normalized(), w = b.normalized();
  const Vector3d c = u.cross(w);
  const double s = c.norm(), d = u.dot(w);
  if (s < 1e-12) return Matrix3d::Identity();
  return Eigen::AngleAxisd(std::atan2(s, d), c / s).toRotationMatrix();
}
Vector3d log_so3(const Matrix3d& R) {
  Eigen::AngleAxisd aa(R);
  Vector3d w = aa.axis() * aa.angle();
  if (!std::isfinite(w.x())) w.setZero();
  return w;
}
double smoothstep(double e0, double e1, double x) {
  double t = std::min(1.0, std::max(0.0, (x - e0) / (e1 - e0)));
  return t * t * (3 - 2 * t);
}

// -------------------------------------------------------------------------------- the builder
struct Builder {
  Mesh m;
  int V = 0;
  double H = 0, crotch_y = 0;
  WSet jset[M::kNumJoints];
  Vector3d J[M::kNumJoints];
  Vector3d arm_dir[2], hand_end[2];
  std::vector<int> hand_of;    // vertex -> side (0/1) if in a hand, else -1
  std::vector<int> finger_of;  // vertex -> finger 0..4 if beyond that finger's web, else -1
  std::vector<double> geo[2];  // geodesic distance from the wrist ring (hand vertices)
  Vector3d head_top, toe_tip[2];
  int toe_tip_v[2] = {0, 0}, heel_v[2][2] = {{0, 0}, {0, 0}}, head_top_v = 0;
  std::vector<std::array<int, 4>> skin_j;
  std::vector<std::array<double, 4>> skin_w;
  std::vector<std::vector<double>> wfull;  // [V][62] before pruning
  // face registration
  std::vector<std::array<int, 3>> lm_tri;
  std::vector<Vector3d> lm_bary, lm_pos;
  // shape / expression
  std::vector<VectorXd> shape;
  std::vector<std::string> shape_names;
  std::vector<int> expr_verts;
  std::vector<VectorXd> expr;  // each [F*3]
  std::vector<std::string> expr_names;

  Status load_mesh(const std::string& zae) {
    std::vector<uint8_t> z, dae;
    MTC_TRY(wt::read_file_bytes(zae, &z));
    MTC_TRY(wt::zip_extract(z, zae, "human.dae", &dae));
    wt::ColladaMesh cm;
    MTC_TRY(wt::collada_read_mesh(std::string(dae.begin(), dae.end()), zae + ":human.dae", "human-baseMesh", &cm));
    V = int(cm.positions.size() / 3);
    if (V != 13380) return Status::Errorf("%s: base mesh has %d vertices, expected 13380 (MakeHuman hm08)", zae.c_str(), V);
    m.v.resize(V);
    for (int i = 0; i < V; ++i) m.v[i] = Vector3d(cm.positions[3 * i], cm.positions[3 * i + 1], cm.positions[3 * i + 2]);
    m.uv = cm.uvs;
    size_t c = 0;
    for (int32_t n : cm.face_vcount) {
      for (int k = 1; k + 1 < n; ++k) {
        m.tri.push_back({cm.corner_vertex[c], cm.corner_vertex[c + k], cm.corner_vertex[c + k + 1]});
        m.tri_uv.push_back({cm.corner_uv[c], cm.corner_uv[c + k], cm.corner_uv[c + k + 1]});
      }
      c += size_t(n);
    }
    m.adj.assign(V, {});
    std::vector<std::vector<int>> seen(V);
    c = 0;
    for (int32_t n : cm.face_vcount) {
      for (int k = 0; k < n; ++k) {
        const int a = cm.corner_vertex[c + k], b = cm.corner_vertex[c + (k + 1) % n];
        const int lo = std::min(a, b), hi = std::max(a, b);
        if (std::find(seen[lo].begin(), seen[lo].end(), hi) != seen[lo].end()) continue;
        seen[lo].push_back(hi);
        const double d = (m.v[a] - m.v[b]).norm();
        m.adj[a].push_back({b, d});
        m.adj[b].push_back({a, d});
      }
      c += size_t(n);
    }
    for (auto& a : m.adj) std::sort(a.begin(), a.end());
    H = 0;
    for (auto& p : m.v) H = std::max(H, p.y());
    LOG("mesh: %d vertices, %zu triangles, %zu uvs, H=%.4f\n", V, m.tri.size(), m.uv.size() / 2, H);
    return Status::Ok();
  }

  // ------------------------------------------------------------------------------ skeleton
  Status place_joints() {
    // Crotch: the lowest vertex near the mid-sagittal plane above the knees.
    crotch_y = 1e9;
    for (auto& p : m.v)
      if (std::fabs(p.x()) < 0.012 && p.y() > 0.3 * H) crotch_y = std::min(crotch_y, p.y());
    LOG("crotch y=%.4f\n", crotch_y);
    const double tx = 0.125 * H;  // torso half-width bound used to exclude the arms from slabs
    // Spine: pelvis, spine1..3 (heights from the crotch), neck base, head.
    const double y_pelvis = crotch_y + 0.085 * H;
    const double y_sp1 = y_pelvis + 0.065 * H, y_sp2 = y_sp1 + 0.065 * H, y_sp3 = y_sp2 + 0.05 * H;
    const double y_neck = 0.845 * H, y_head = 0.905 * H;
    jset[M::kPelvis] = torso_slab(m, y_pelvis, 0.015, -tx, tx, 0.3);
    jset[M::kSpine1] = torso_slab(m, y_sp1, 0.015, -tx, tx, 0.5);
    jset[M::kSpine2] = torso_slab(m, y_sp2, 0.015, -tx, tx, 0.5);
    jset[M::kSpine3] = torso_slab(m, y_sp3, 0.015, -tx, tx, 0.5);
    jset[M::kNeck] = torso_slab(m, y_neck, 0.012, -0.05 * H, 0.05 * H, 0.3);
    jset[M::kHead] = torso_slab(m, y_head, 0.012, -0.06 * H, 0.06 * H, 0.2);
    for (int s = 0; s < 2; ++s) {
      const double sx = s == 0 ? 1 : -1;
      auto side = [&](double lo, double hi) { return std::make_pair(sx > 0 ? lo : -hi, sx > 0 ? hi : -lo); };
      auto hp = side(0.012 * H, 0.11 * H);
      jset[s == 0 ? M::kHipL : M::kHipR] = torso_slab(m, crotch_y + 0.045 * H, 0.015, hp.first, hp.second, 0.0);
      auto cp = side(0.015 * H, 0.07 * H);
      jset[s == 0 ? M::kCollarL : M::kCollarR] = torso_slab(m, y_neck - 0.025 * H, 0.015, cp.first, cp.second, 0.3);
    }
    for (int j : {M::kPelvis, M::kSpine1, M::kSpine2, M::kSpine3, M::kNeck, M::kHead, M::kHipL, M::kHipR, M::kCollarL, M::kCollarR})
      J[j] = jset[j].pos(m);
    // Legs: ankle ring (horizontal slab above the foot), knee ring on the hip->ankle axis.
    for (int s = 0; s < 2; ++s) {
      const double sx = s == 0 ? 1 : -1;
      const int hip = s == 0 ? M::kHipL : M::kHipR, knee = s == 0 ? M::kKneeL : M::kKneeR;
      const int ankle = s == 0 ? M::kAnkleL : M::kAnkleR, toe = s == 0 ? M::kToeL : M::kToeR;
      auto leg = [&](int i) { return sx * m.v[i].x() > 0.01 && m.v[i].y() < crotch_y; };
      // Foot extremes: toe tip (max z) and heel (min z) among the low foot vertices.
      int tip = -1, heel = -1;
      for (int i = 0; i < V; ++i) {
        if (!leg(i) || m.v[i].y() > 0.03 * H) continue;
        if (tip < 0 || m.v[i].z() > m.v[tip].z()) tip = i;
        if (heel < 0 || m.v[i].z() < m.v[heel].z()) heel = i;
      }
      if (tip < 0) return Status::Error("build-body: no foot vertices found");
      toe_tip_v[s] = tip;
      toe_tip[s] = m.v[tip];
      // Second heel vertex: the lowest-z vertex on the other side of the heel's x.
      int heel2 = -1;
      for (int i = 0; i < V; ++i) {
        if (!leg(i) || m.v[i].y() > 0.03 * H || i == heel) continue;
        if ((m.v[i] - m.v[heel]).norm() > 0.03) continue;
        if ((m.v[i].x() - m.v[heel].x()) * sx > -0.004) continue;  // medial of the first
        if (heel2 < 0 || m.v[i].z() < m.v[heel2].z()) heel2 = i;
      }
      if (heel2 < 0) heel2 = heel;
      heel_v[s][0] = heel;
      heel_v[s][1] = heel2;
      const double foot_x = m.v[heel].x();
      // Ankle: slab at 0.055 H within the shank column (behind the instep).
      const double zlo = m.v[heel].z(), zhi = m.v[heel].z() + 0.45 * (m.v[tip].z() - m.v[heel].z());
      VSet a;
      for (int i = 0; i < V; ++i)
        if (leg(i) && std::fabs(m.v[i].y() - 0.055 * H) < 0.006 && m.v[i].z() < zhi && m.v[i].z() > zlo - 0.05 &&
            std::fabs(m.v[i].x() - foot_x) < 0.08)
          a.push_back(i);
      jset[ankle] = uniform(a);
      J[ankle] = jset[ankle].pos(m);
      // Knee: ring perpendicular to hip->ankle at 0.285 H.
      Vector3d axis = (J[ankle] - J[hip]).normalized();
      Vector3d p = J[hip] + axis * ((J[hip].y() - 0.285 * H) / -axis.y());
      VSet k;
      for (int it = 0; it < 3; ++it) {
        k = ring(m, p, axis, 0.008, 0.09, leg);
        p = centroid(m, k);
      }
      jset[knee] = uniform(k);
      J[knee] = p;
      // Toe (ball of the foot): ring perpendicular to the foot axis at 73% heel->tip.
      const Vector3d fa = Vector3d(0, 0, 1);
      const double zb = m.v[heel].z() + 0.73 * (m.v[tip].z() - m.v[heel].z());
      VSet t = ring(m, Vector3d(m.v[tip].x(), 0.02, zb), fa, 0.006, 0.07,
                    [&](int i) { return leg(i) && m.v[i].y() < 0.06 * H; });
      jset[toe] = uniform(t);
      J[toe] = jset[toe].pos(m);
    }
    // Arms: principal axis of the arm vertices between the torso and the hand.
    for (int s = 0; s < 2; ++s) {
      const double sx = s == 0 ? 1 : -1;
      VSet armv;
      for (int i = 0; i < V; ++i)
        if (sx * m.v[i].x() > 0.145 * H && sx * m.v[i].x() < 0.24 * H && m.v[i].y() > crotch_y) armv.push_back(i);
      Vector3d mean;
      Vector3d d = principal_axis(m, armv, &mean);
      if (sx * d.x() < 0) d = -d;
      arm_dir[s] = d;
      int end = -1;
      for (int i = 0; i < V; ++i)
        if (sx * m.v[i].x() > 0.15 * H && (end < 0 || (m.v[i] - mean).dot(d) > (m.v[end] - mean).dot(d))) end = i;
      hand_end[s] = m.v[end];
      auto arm = [&](int i) { return sx * m.v[i].x() > 0.04 * H && m.v[i].y() > crotch_y - 0.05; };
      // Shoulder: on the arm axis where |x| = 0.106 H.
      const double ts = (sx * 0.106 * H - mean.x()) / d.x();
      Vector3d ps = mean + ts * d;
      const double te = (hand_end[s] - mean).dot(d);
      Vector3d pw = mean + (te - 0.108 * H) * d;
      VSet rs, rw, re;
      for (int it = 0; it < 3; ++it) {
        rs = ring(m, ps, d, 0.015, 0.05 * H, arm);
        ps = centroid(m, rs);
        rw = ring(m, pw, d, 0.005, 0.03 * H, arm);
        pw = centroid(m, rw);
      }
      Vector3d pe = ps + 0.555 * (pw - ps);
      for (int it = 0; it < 3; ++it) {
        re = ring(m, pe, (pw - ps).normalized(), 0.008, 0.04 * H, arm);
        pe = centroid(m, re);
      }
      const int sh = s == 0 ? M::kShoulderL : M::kShoulderR, el = s == 0 ? M::kElbowL : M::kElbowR;
      const int wr = s == 0 ? M::kWristL : M::kWristR;
      jset[sh] = uniform(rs);
      jset[el] = uniform(re);
      jset[wr] = uniform(rw);
      J[sh] = ps;
      J[el] = pe;
      J[wr] = pw;
      MTC_TRY(place_hand(s, rw));
    }
    // Head top: the highest vertex.
    int top = 0;
    for (int i = 0; i < V; ++i)
      if (m.v[i].y() > m.v[top].y()) top = i;
    head_top = m.v[top];
    head_top_v = top;
    for (int i = 0; i < V; ++i)  // torso slab at spine1 height for the girth measurement
      if (std::fabs(m.v[i].y() - J[M::kSpine1].y()) < 0.01 && std::fabs(m.v[i].x()) < 0.125 * H) girth_set.push_back(i);
    for (int j = 0; j < M::kNumJoints; ++j) {
      if (jset[j].w.empty()) return Status::Errorf("build-body: joint %s has an empty vertex set", M::kJointNames[j]);
      LOG("joint %-12s %8.4f %8.4f %8.4f  (%zu vertices)\n", M::kJointNames[j], J[j].x(), J[j].y(), J[j].z(), jset[j].w.size());
    }
    return Status::Ok();
  }

  Status place_hand(int s, const VSet& wrist_ring) {
    const Vector3d d = arm_dir[s];
    const Vector3d w = J[s == 0 ? M::kWristL : M::kWristR];
    if (hand_of.empty()) {
      hand_of.assign(V, -1);
      finger_of.assign(V, -1);
    }
    const double sx = s == 0 ? 1 : -1;
    for (int i = 0; i < V; ++i)
      if (sx * m.v[i].x() > 0.1 * H && (m.v[i] - w).dot(d) > 0 && (m.v[i] - w).norm() < 0.15 * H) hand_of[i] = s;
    // Geodesic distance from the wrist ring over hand vertices.
    std::vector<double>& g = geo[s];
    g.assign(V, 1e9);
    using QE = std::pair<double, int>;
    std::priority_queue<QE, std::vector<QE>, std::greater<QE>> q;
    for (int i : wrist_ring) {
      g[i] = 0;
      q.push({0.0, i});
    }
    while (!q.empty()) {
      auto [dist, i] = q.top();
      q.pop();
      if (dist > g[i]) continue;
      for (auto& e : m.adj[i]) {
        if (hand_of[e.first] != s && std::find(wrist_ring.begin(), wrist_ring.end(), e.first) == wrist_ring.end()) continue;
        const double nd = dist + e.second;
        if (nd < g[e.first]) {
          g[e.first] = nd;
          q.push({nd, e.first});
        }
      }
    }
    // Component of {g > level} containing vertex seed.
    auto component = [&](int seed, double level) {
      VSet comp;
      std::vector<char> in(V, 0);
      std::vector<int> st{seed};
      in[seed] = 1;
      while (!st.empty()) {
        int i = st.back();
        st.pop_back();
        comp.push_back(i);
        for (auto& e : m.adj[i])
          if (!in[e.first] && hand_of[e.first] == s && g[e.first] > level) {
            in[e.first] = 1;
            st.push_back(e.first);
          }
      }
      std::sort(comp.begin(), comp.end());
      return comp;
    };
    // Five fingertips: local maxima of g over their 2-ring, the five farthest that are more than
    // 1.2 cm apart.
    std::vector<std::pair<double, int>> cand;
    for (int i = 0; i < V; ++i) {
      if (hand_of[i] != s || g[i] > 1e8) continue;
      bool mx = true;
      for (auto& e : m.adj[i]) {
        if (g[e.first] > g[i] && g[e.first] < 1e8) mx = false;
        for (auto& e2 : m.adj[e.first])
          if (g[e2.first] > g[i] && g[e2.first] < 1e8) mx = false;
      }
      if (mx) cand.push_back({-g[i], i});
    }
    std::sort(cand.begin(), cand.end());
    std::vector<int> tips;
    for (auto& c : cand) {
      bool near = false;
      for (int t : tips)
        if ((m.v[t] - m.v[c.second]).norm() < 0.012) near = true;
      if (!near) tips.push_back(c.second);
      if (tips.size() == 5) break;
    }
    if (tips.size() < 5) return Status::Error("build-body: fewer than 5 fingertips found");
    // Web level of each tip: lower the level until its component holds another tip.
    double web[5];
    for (int f = 0; f < 5; ++f) {
      double lev = g[tips[f]] - 0.03;
      for (; lev > 0.005; lev -= 0.002) {
        VSet c = component(tips[f], lev);
        bool other = false;
        for (int u = 0; u < 5; ++u)
          if (u != f && std::binary_search(c.begin(), c.end(), tips[u])) other = true;
        if (other) break;
      }
      web[f] = lev + 0.002;
    }
    // Identify fingers: the thumb has the deepest web (it separates nearest the wrist); the
    // others in order of distance from the thumb tip (index nearest).
    int order[5] = {0, 1, 2, 3, 4};
    int thumb = 0;
    for (int f = 1; f < 5; ++f)
      if (web[f] < web[thumb]) thumb = f;
    // The others as a chain of nearest tips starting from the thumb: index, middle, ring, pinky.
    order[0] = thumb;
    {
      std::vector<char> used(5, 0);
      used[thumb] = 1;
      for (int k = 1; k < 5; ++k) {
        int best = -1;
        for (int f = 0; f < 5; ++f)
          if (!used[f] && (best < 0 || (m.v[tips[f]] - m.v[tips[order[k - 1]]]).norm() <
                                           (m.v[tips[best]] - m.v[tips[order[k - 1]]]).norm()))
            best = f;
        used[best] = 1;
        order[k] = best;
      }
    }
    for (int f = 0; f < 5; ++f)
      LOG("hand %d tip %d: vertex %d (%.3f %.3f %.3f) geodesic %.4f web %.4f\n", s, f, tips[f], m.v[tips[f]].x(),
          m.v[tips[f]].y(), m.v[tips[f]].z(), g[tips[f]], web[f]);
    for (int fi = 0; fi < 5; ++fi) {
      const int f = order[fi];
      const int tip = tips[f];
      const double gt = g[tip], gw = web[f];
      VSet fcomp = component(tip, gw);
      for (int i : fcomp) finger_of[i] = fi;
      auto band = [&](double level, double half, const Vector3d* near, double rad) {
        VSet b;
        for (int i = 0; i < V; ++i) {
          if (hand_of[i] != s || std::fabs(g[i] - level) > half) continue;
          if (near && (m.v[i] - *near).norm() > rad) continue;
          if (!near && finger_of[i] != fi) continue;
          b.push_back(i);
        }
        return b;
      };
      double lv[4];
      if (fi == 0) {  // thumb: CMC, MCP, IP, tip at fractions of the wrist->tip geodesic
        lv[0] = 0.25 * gt;
        lv[1] = 0.55 * gt;
        lv[2] = 0.78 * gt;
        lv[3] = gt - 0.004;
      } else {
        const double Lf = (gt - gw) / 0.82;
        lv[0] = gw - 0.18 * Lf;
        lv[1] = lv[0] + 0.45 * Lf;
        lv[2] = lv[0] + 0.75 * Lf;
        lv[3] = gt - 0.004;
      }
      Vector3d pos[4];
      VSet sets[4];
      // Distal joints first (inside the finger component), then extrapolate the finger axis
      // proximally to pick palm vertices for the joints below the web.
      for (int k = 3; k >= 0; --k) {
        const bool inside = lv[k] > gw + 0.003;
        if (k == 3) {
          for (int i : fcomp)
            if (g[i] > lv[3]) sets[3].push_back(i);
        } else if (inside) {
          sets[k] = band(lv[k], 0.0035, nullptr, 0);
        } else {
          const Vector3d ax = (pos[k + 1] - pos[std::min(3, k + 2)]).normalized();
          const double step = lv[k + 1] - lv[k];
          Vector3d guess = pos[k + 1] + ax * step;
          const double rad = fi == 0 ? 0.022 : 0.011;
          for (int it = 0; it < 2; ++it) {
            sets[k] = band(lv[k], 0.005, &guess, rad);
            if (!sets[k].empty()) guess = centroid(m, sets[k]);
          }
        }
        if (sets[k].empty()) return Status::Errorf("build-body: empty vertex set for finger %d joint %d (side %d)", fi, k, s);
        pos[k] = centroid(m, sets[k]);
      }
      for (int k = 0; k < 4; ++k) {
        const int j = M::hand_joint(M::Side(s), M::Finger(fi), k);
        jset[j] = uniform(sets[k]);
        J[j] = pos[k];
      }
    }
    return Status::Ok();
  }

  // ------------------------------------------------------------------------------ skinning
  int child_of(int j) const {  // the child that ends joint j's bone (-1 for leaves)
    switch (j) {
      case M::kPelvis: return M::kSpine1;
      case M::kSpine3: return M::kNeck;
      case M::kWristL: return M::hand_joint(M::kLeft, M::kMiddle, 0);
      case M::kWristR: return M::hand_joint(M::kRight, M::kMiddle, 0);
      default: break;
    }
    for (int c = 0; c < M::kNumJoints; ++c)
      if (M::kJointParents[c] == j) return c;
    return -1;
  }
  Vector3d bone_end(int j) const {
    const int c = child_of(j);
    if (c >= 0) return J[c];
    if (j == M::kHead) return head_top;
    if (j == M::kToeL) return toe_tip[0];
    if (j == M::kToeR) return toe_tip[1];
    return J[j];  // fingertips: a point
  }
  static int side_of_joint(int j) {
    static const int L[] = {M::kHipL, M::kKneeL, M::kAnkleL, M::kToeL, M::kCollarL, M::kShoulderL, M::kElbowL, M::kWristL};
    static const int R[] = {M::kHipR, M::kKneeR, M::kAnkleR, M::kToeR, M::kCollarR, M::kShoulderR, M::kElbowR, M::kWristR};
    for (int a : L) if (a == j) return 0;
    for (int a : R) if (a == j) return 1;
    if (j >= M::kHandL && j < M::kHandR) return 0;
    if (j >= M::kHandR) return 1;
    return -1;
  }
  // Bone segments for the heat solve: every joint's bone (joint -> child), plus the pelvis's
  // segments to the hips, the chest's to the collars and the wrist's to every finger base, so
  // the hip, chest and palm regions each have their own nearest bone.
  std::vector<wt::HeatBone> heat_bones() const {
    std::vector<wt::HeatBone> b;
    for (int j = 0; j < M::kNumJoints; ++j) {
      if (j >= M::kHandL && child_of(j) < 0) continue;  // fingertips carry no bone
      // Bones that end on the surface (head top, toe tips) stop short of it, inside the body.
      const bool to_surface = j == M::kHead || j == M::kToeL || j == M::kToeR;
      b.push_back({j, J[j], to_surface ? Vector3d(J[j] + 0.8 * (bone_end(j) - J[j])) : bone_end(j)});
    }
    for (int hp : {M::kHipL, M::kHipR}) b.push_back({M::kPelvis, J[M::kPelvis], J[hp]});
    for (int c : {M::kCollarL, M::kCollarR}) b.push_back({M::kSpine3, J[M::kSpine3], J[c]});
    for (int s = 0; s < 2; ++s)
      for (int f = 0; f < 5; ++f)
        b.push_back({M::wrist_joint(M::Side(s)), J[M::wrist_joint(M::Side(s))], J[M::hand_joint(M::Side(s), M::Finger(f), 0)]});
    return b;
  }
  // Region rules for the heat weights (only hands, face and skull: the surface diffusion
  // and the visibility test already keep legs, arms and torso apart).
  bool allowed_heat(int i, int j) const {
    const Vector3d& p = m.v[i];
    const int js = side_of_joint(j);
    const bool is_hand = j >= M::kHandL;
    const int hs = hand_of[i];
    if (hs >= 0) {  // hand vertex: its wrist or that hand's finger bones; fingers: own bones only
      if (j == M::wrist_joint(M::Side(hs))) return finger_of[i] < 0;
      if (!is_hand || js != hs) return false;
      const int f = (j - (hs == 0 ? M::kHandL : M::kHandR)) / 4;
      if (finger_of[i] >= 0) return f == finger_of[i];
      return true;
    }
    if (is_hand) return false;
    // No hard left/right cut: where a collar or hip field reaches the midline it must fade
    // smoothly into the other side's (a cut tears the shoulder-width basis at the sternum).
    const bool headneck = j == M::kHead || j == M::kNeck;
    if (p.y() > J[M::kHead].y() - 0.01) return headneck;  // the skull (the face: face_on_head())
    return true;
  }
  // The face (in front of the head joint, |x| < 10 cm) belongs to the head: every other joint's
  // weight fades out from 2 cm below the chin landmark to 1 cm above it (smoothstep, so no seam
  // on the throat), then each vertex is renormalised.
  void face_on_head() {
    const double chin = lm_pos[152].y();
    // First the whole lower head (jaw line and sides, in front of 5 cm behind the head joint):
    // only head and neck remain above the chin, faded in over the 3 cm below it.
    for (int i = 0; i < V; ++i) {
      const Vector3d& p = m.v[i];
      if (p.z() < J[M::kHead].z() - 0.05 || hand_of[i] >= 0) continue;
      const double f = 1 - smoothstep(chin - 0.03, chin, p.y());
      if (f >= 1) continue;
      double tot = 0;
      for (int j = 0; j < M::kNumJoints; ++j) {
        if (j != M::kHead && j != M::kNeck) wfull[i][j] *= f;
        tot += wfull[i][j];
      }
      if (tot <= 1e-12) {
        wfull[i][M::kHead] = 1;
        tot = 1;
      }
      for (double& w : wfull[i]) w /= tot;
    }
    for (int i = 0; i < V; ++i) {
      const Vector3d& p = m.v[i];
      if (p.z() < J[M::kHead].z() - 0.01 || std::fabs(p.x()) > 0.1) continue;
      const double f = 1 - smoothstep(chin - 0.02, chin + 0.01, p.y());
      if (f >= 1) continue;
      double tot = 0;
      for (int j = 0; j < M::kNumJoints; ++j) {
        if (j != M::kHead) wfull[i][j] *= f;
        tot += wfull[i][j];
      }
      if (tot <= 1e-12) {
        wfull[i][M::kHead] = 1;
        tot = 1;
      }
      for (double& w : wfull[i]) w /= tot;
    }
  }
  // The torso's flank below the armpit lies close to the hanging upper arm, and bone heat leaks
  // some arm weight onto it (a dent when the arm swings). Such a vertex is near the wrist in
  // space but far from it over the surface (the path climbs to the armpit and back down): with
  // ratio = geodesic(wrist ring -> vertex) / |vertex - wrist|, arm vertices have ratio ~1, the
  // flank > 1.4 (denominator floored at 0.2 m). The arm-chain weights (shoulder and below) fade out smoothly with that ratio
  // (1 - smoothstep(1.15, 1.45)), continuous over the mesh; then each vertex is renormalised.
  void fade_arm_weights_on_torso() {
    for (int s = 0; s < 2; ++s) {
      const int wr = M::wrist_joint(M::Side(s)), sh = s == 0 ? M::kShoulderL : M::kShoulderR;
      std::vector<double> g(V, 1e9);
      using QE = std::pair<double, int>;
      std::priority_queue<QE, std::vector<QE>, std::greater<QE>> q;
      for (auto& e : jset[wr].w) {
        g[e.first] = (m.v[e.first] - J[wr]).norm();
        q.push({g[e.first], e.first});
      }
      while (!q.empty()) {
        auto [d, i] = q.top();
        q.pop();
        if (d > g[i]) continue;
        for (auto& e : m.adj[i])
          if (d + e.second < g[e.first]) {
            g[e.first] = d + e.second;
            q.push({g[e.first], e.first});
          }
      }
      int faded = 0;
      for (int i = 0; i < V; ++i) {
        if (hand_of[i] >= 0) continue;
        // The denominator is floored at 0.2 m: near the wrist the ratio of two small numbers means
        // nothing (and the forearm must keep its arm weights).
        const double ratio = g[i] / std::max(0.2, (m.v[i] - J[wr]).norm());
        const double f = 1 - smoothstep(1.15, 1.45, ratio);
        double arm = 0;
        for (int j = 0; j < M::kNumJoints; ++j)
          if (in_subtree(j, sh)) arm += wfull[i][j];
        if (f >= 1 || arm == 0) continue;
        double tot = 0;
        for (int j = 0; j < M::kNumJoints; ++j) {
          if (in_subtree(j, sh)) wfull[i][j] *= f;
          tot += wfull[i][j];
        }
        if (tot <= 1e-12) {  // nothing else: give it to the chest
          wfull[i][M::kSpine3] = 1;
          tot = 1;
        }
        for (double& w : wfull[i]) w /= tot;
        ++faded;
      }
      LOG("arm weights faded on %d torso vertices (side %d)\n", faded, s);
    }
  }
  wt::HeatStats heat_stats;
  Status skin() {
    // Bone heat (weights_tool/skin_heat.h): smooth fields diffused over the surface.
    MTC_TRY(wt::bone_heat_weights(m.v, m.tri, heat_bones(), M::kNumJoints,
                                  [this](int i, int j) { return allowed_heat(i, j); }, &wfull, &heat_stats));
    LOG("bone heat: %d vertices saw no bone, %d edges with clamped cotangent\n", heat_stats.no_visible,
        heat_stats.nonpositive_cot);
    fade_arm_weights_on_torso();
    face_on_head();
    for (int j = 0; j < M::kNumJoints; ++j)
      if (heat_stats.no_visible_by_joint[j]) LOG("  no visible bone, nearest %s: %d\n", M::kJointNames[j], heat_stats.no_visible_by_joint[j]);
    skin_j.assign(V, {0, 0, 0, 0});
    skin_w.assign(V, {0, 0, 0, 0});
    for (int i = 0; i < V; ++i) {
      std::vector<std::pair<double, int>> o;
      for (int j = 0; j < M::kNumJoints; ++j)
        if (wfull[i][j] > 0) o.push_back({-wfull[i][j], j});
      std::sort(o.begin(), o.end());
      double tot = 0;
      for (int k = 0; k < 4 && k < int(o.size()); ++k) tot -= o[k].first;
      for (int k = 0; k < 4; ++k) {
        if (k < int(o.size()) && -o[k].first / tot > 1e-4) {
          skin_j[i][k] = o[k].second;
          skin_w[i][k] = -o[k].first / tot;
        } else {
          skin_j[i][k] = skin_j[i][0];
          skin_w[i][k] = 0;
        }
      }
      double t2 = skin_w[i][0] + skin_w[i][1] + skin_w[i][2] + skin_w[i][3];
      for (double& w : skin_w[i]) w /= t2;
      std::fill(wfull[i].begin(), wfull[i].end(), 0.0);
      for (int k = 0; k < 4; ++k) wfull[i][skin_j[i][k]] += skin_w[i][k];
    }
    return Status::Ok();
  }

  // --------------------------------------------------------------------------------- shape
  // Subtree test: is k in the subtree of j (inclusive)?
  static bool in_subtree(int k, int j) {
    for (int a = k; a >= 0; a = M::kJointParents[a])
      if (a == j) return true;
    return false;
  }
  // Displacement from stretching bones: bone b moves its distal part by delta_b * dir_b; vertices
  // skinned to b move in proportion to their position along the bone.
  VectorXd stretch(const std::vector<std::pair<int, Vector3d>>& bones) const {
    VectorXd d = VectorXd::Zero(3 * V);
    for (int i = 0; i < V; ++i) {
      Vector3d acc = Vector3d::Zero();
      for (int j = 0; j < M::kNumJoints; ++j) {
        const double w = wfull[i][j];
        if (w == 0) continue;
        for (auto& b : bones) {
          const int bj = b.first;
          // The distal part: every descendant of the bone's joint (for the pelvis only the spine
          // above it, so the legs stay).
          const int root = bj == M::kPelvis ? M::kSpine1 : bj;
          if (j == bj) {
            const Vector3d e = bone_end(bj) - J[bj];
            const double L2 = e.squaredNorm();
            const double t = L2 > 1e-12 ? std::min(1.0, std::max(0.0, (m.v[i] - J[bj]).dot(e) / L2)) : 0;
            acc += w * t * b.second;
          } else if (in_subtree(j, root)) {
            acc += w * b.second;
          }
        }
      }
      d.segment<3>(3 * i) = acc;
    }
    return d;
  }
  VectorXd radial(const std::vector<int>& joints, double frac, bool horizontal) const {
    VectorXd d = VectorXd::Zero(3 * V);
    for (int i = 0; i < V; ++i) {
      Vector3d acc = Vector3d::Zero();
      for (int j : joints) {
        const double w = wfull[i][j];
        if (w == 0) continue;
        const Vector3d a = J[j], b = bone_end(j);
        Vector3d e = b - a;
        if (horizontal) e = Vector3d(0, 1, 0);
        const double L2 = e.squaredNorm();
        const double t = L2 > 1e-12 ? (m.v[i] - a).dot(e) / L2 : 0;
        Vector3d r = m.v[i] - (a + (horizontal ? t : std::min(1.0, std::max(0.0, t))) * e);
        if (horizontal) r.y() = 0;
        acc += w * frac * r;
      }
      d.segment<3>(3 * i) = acc;
    }
    return d;
  }
  VectorXd scale_about(const std::vector<int>& joints, int center, double frac) const {
    VectorXd d = VectorXd::Zero(3 * V);
    for (int i = 0; i < V; ++i) {
      double w = 0;
      for (int j : joints) w += wfull[i][j];
      d.segment<3>(3 * i) = w * frac * (m.v[i] - J[center]);
    }
    return d;
  }
  std::vector<int> hand_joints(int s) const {
    std::vector<int> r{M::wrist_joint(M::Side(s))};
    for (int k = 0; k < 20; ++k) r.push_back((s == 0 ? M::kHandL : M::kHandR) + k);
    return r;
  }
  void build_shape() {
    std::vector<VectorXd> raw;
    auto add = [&](const char* name, VectorXd d) {
      shape_names.push_back(name);
      raw.push_back(std::move(d));
    };
    {  // stature: vertical stretch about the floor (y = 0), 4.2% (~7 cm). Vertical only: breadths
       // have their own bases, and in the edge inner product a vertical stretch is orthogonal to
       // the horizontal girth fields, so those keep their meaning after Gram–Schmidt.
      VectorXd d = VectorXd::Zero(3 * V);
      for (int i = 0; i < V; ++i) d[3 * i + 1] = 0.042 * m.v[i].y();
      add("stature", d);
    }
    const Vector3d X(1, 0, 0);
    auto along = [&](int j, double frac) { return std::make_pair(j, Vector3d(frac * (bone_end(j) - J[j]))); };
    add("leg_length", stretch({along(M::kHipL, 0.04), along(M::kKneeL, 0.04), along(M::kHipR, 0.04), along(M::kKneeR, 0.04)}));
    add("arm_length", stretch({along(M::kShoulderL, 0.045), along(M::kElbowL, 0.045), along(M::kShoulderR, 0.045), along(M::kElbowR, 0.045)}));
    add("torso_length", stretch({along(M::kPelvis, 0.06), along(M::kSpine1, 0.06), along(M::kSpine2, 0.06), along(M::kSpine3, 0.06)}));
    {  // shoulder width: each arm moves out by 0.6 cm, the upper chest widens with it, fading to
       // zero at the midline (so the two halves never cross) and below the chest
      VectorXd d = VectorXd::Zero(3 * V);
      const double xs = 0.5 * (J[M::kShoulderL].x() - J[M::kShoulderR].x());
      for (int i = 0; i < V; ++i) {
        const Vector3d& p = m.v[i];
        const int arm = p.x() >= 0 ? M::kShoulderL : M::kShoulderR;
        double a = 0, hn = wfull[i][M::kHead] + wfull[i][M::kNeck];
        for (int j = 0; j < M::kNumJoints; ++j)
          if (in_subtree(j, arm)) a += wfull[i][j];
        const double chest = smoothstep(0, xs, std::fabs(p.x())) * smoothstep(J[M::kSpine2].y(), J[M::kSpine3].y(), p.y());
        // The field is odd in x: it must vanish at the midline (the arm weights diffuse that far).
        const double f = (a + (1 - a) * (1 - hn) * chest) * smoothstep(0, 0.5 * xs, std::fabs(p.x()));
        d[3 * i] = (p.x() >= 0 ? 0.006 : -0.006) * f;
      }
      add("shoulder_width", d);
    }
    {  // hip width: pelvis-skinned vertices spread laterally, legs translated
      VectorXd d = stretch({{M::kPelvis, Vector3d::Zero()}});
      const double hx = std::fabs(J[M::kHipL].x());
      for (int i = 0; i < V; ++i) {
        double legw = 0;
        for (int j : {M::kHipL, M::kKneeL, M::kAnkleL, M::kToeL}) legw += wfull[i][j];
        double legwr = 0;
        for (int j : {M::kHipR, M::kKneeR, M::kAnkleR, M::kToeR}) legwr += wfull[i][j];
        const double torso = wfull[i][M::kPelvis] + wfull[i][M::kSpine1];
        const double fx = std::min(1.0, std::max(-1.0, m.v[i].x() / hx));
        d[3 * i] = 0.009 * (legw - legwr + torso * fx * (wfull[i][M::kPelvis] / std::max(1e-9, torso)));
      }
      add("hip_width", d);
    }
    add("torso_girth", radial({M::kPelvis, M::kSpine1, M::kSpine2, M::kSpine3}, 0.08, true));
    add("limb_girth", radial({M::kShoulderL, M::kElbowL, M::kShoulderR, M::kElbowR, M::kHipL, M::kKneeL, M::kHipR, M::kKneeR}, 0.08, false));
    add("head_size", scale_about({M::kHead}, M::kHead, 0.035));
    {
      VectorXd d = scale_about(hand_joints(0), M::kWristL, 0.04) + scale_about(hand_joints(1), M::kWristR, 0.04);
      add("hand_size", d);
    }
    add("foot_size", scale_about({M::kAnkleL, M::kToeL}, M::kAnkleL, 0.04) + scale_about({M::kAnkleR, M::kToeR}, M::kAnkleR, 0.04));
    add("neck_length", stretch({along(M::kNeck, 0.05)}));
    // Gram–Schmidt in the order above (stature first: each basis keeps what the earlier ones do
    // not explain), then each orthogonal direction rescaled so that one unit changes its own
    // named measurement (measure_shape) by as much as the raw 1-SD field did. The bases are
    // mutually orthogonal in shape_dot (edge-difference inner product) and φ ~ N(0, I) keeps each
    // measurement's SD.
    const int K = int(raw.size());
    VectorXd x0(3 * V);
    for (int i = 0; i < V; ++i) x0.segment<3>(3 * i) = m.v[i];
    std::vector<double> base(K);
    for (int k = 0; k < K; ++k) base[k] = measure_shape(k, x0);
    shape.clear();
    for (int k = 0; k < K; ++k) {
      VectorXd q = raw[k];
      for (int pass = 0; pass < 2; ++pass)  // twice: re-orthogonalisation against rounding
        for (int i = 0; i < k; ++i) q -= (shape_dot(shape[i], q) / shape_dot(shape[i], shape[i])) * shape[i];
      const double want = measure_shape(k, x0 + raw[k]) - base[k];
      const double got = measure_shape(k, x0 + q) - base[k];
      const double sc = std::fabs(got) > 1e-9 * std::fabs(want) ? want / got : 1.0;
      shape.push_back(sc * q);
      LOG("shape %-15s raw: %+.4f m on its measurement, orthogonalised: %+.4f m (scale %.3f), cos(raw, basis) %.3f\n",
          shape_names[k].c_str(), want, got, sc, shape_dot(raw[k], q) / std::sqrt(shape_dot(raw[k], raw[k]) * shape_dot(q, q)));
    }
  }
  // The inner product the shape bases are orthogonal in: the Dirichlet form Σ over mesh edges
  // (a, b) of (d1_a − d1_b)·(d2_a − d2_b) — it compares how two fields *deform* the surface, so a
  // field that lifts the whole upper body (torso length) is not mostly "the same" as stature.
  // Edges are those of the stored triangles (each unique edge once), so a reader of the file can
  // recompute the form (tests/test_model.cpp does).
  std::vector<std::pair<int, int>> tri_edges;
  double shape_dot(const VectorXd& d1, const VectorXd& d2) {
    if (tri_edges.empty()) {
      for (const auto& t : m.tri)
        for (int k = 0; k < 3; ++k) tri_edges.push_back({std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3])});
      std::sort(tri_edges.begin(), tri_edges.end());
      tri_edges.erase(std::unique(tri_edges.begin(), tri_edges.end()), tri_edges.end());
    }
    double s = 0;
    for (auto& e : tri_edges)
      s += (d1.segment<3>(3 * e.first) - d1.segment<3>(3 * e.second)).dot(d2.segment<3>(3 * e.first) - d2.segment<3>(3 * e.second));
    return s;
  }
  // The measurement each shape basis is named after (metres), on a full position vector X [3V]
  // (joints through the regressor R_J, so shape moves them). Index k follows build_shape's order.
  Vector3d joint_at(const VectorXd& x, int j) const {
    Vector3d c = Vector3d::Zero();
    for (auto& e : jset[j].w) c += e.second * x.segment<3>(3 * e.first);
    return c;
  }
  std::vector<int> girth_set;  // torso vertices of a horizontal slab at spine1 height
  double measure_shape(int k, const VectorXd& x) const {
    auto P = [&](int i) { return Vector3d(x.segment<3>(3 * i)); };
    auto jd = [&](int a, int b) { return (joint_at(x, a) - joint_at(x, b)).norm(); };
    auto ring_r = [&](int j) {  // mean distance of a joint's ring vertices to the joint
      const Vector3d c = joint_at(x, j);
      double r = 0;
      for (auto& e : jset[j].w) r += (P(e.first) - c).norm();
      return r / double(jset[j].w.size());
    };
    switch (k) {
      case 0: {  // stature: head top above the lower heel vertex
        return P(head_top_v).y() - 0.5 * (P(heel_v[0][0]).y() + P(heel_v[1][0]).y());
      }
      case 1: return 0.5 * (jd(M::kHipL, M::kKneeL) + jd(M::kKneeL, M::kAnkleL) + jd(M::kHipR, M::kKneeR) + jd(M::kKneeR, M::kAnkleR));
      case 2: return 0.5 * (jd(M::kShoulderL, M::kElbowL) + jd(M::kElbowL, M::kWristL) + jd(M::kShoulderR, M::kElbowR) + jd(M::kElbowR, M::kWristR));
      case 3: return joint_at(x, M::kNeck).y() - joint_at(x, M::kPelvis).y();
      case 4: return jd(M::kShoulderL, M::kShoulderR);
      case 5: return jd(M::kHipL, M::kHipR);
      case 6: {
        const Vector3d c = joint_at(x, M::kSpine1);
        double r = 0;
        for (int i : girth_set) r += Eigen::Vector2d(P(i).x() - c.x(), P(i).z() - c.z()).norm();
        return r / double(girth_set.size());
      }
      case 7: return 0.25 * (ring_r(M::kKneeL) + ring_r(M::kKneeR) + ring_r(M::kElbowL) + ring_r(M::kElbowR));
      case 8: return P(head_top_v).y() - (lm_bary[152][0] * P(lm_tri[152][0]) + lm_bary[152][1] * P(lm_tri[152][1]) + lm_bary[152][2] * P(lm_tri[152][2])).y();
      case 9: return 0.5 * (jd(M::kWristL, M::hand_joint(M::kLeft, M::kMiddle, 3)) + jd(M::kWristR, M::hand_joint(M::kRight, M::kMiddle, 3)));
      case 10: return 0.5 * ((P(heel_v[0][0]) - P(toe_tip_v[0])).norm() + (P(heel_v[1][0]) - P(toe_tip_v[1])).norm());
      case 11: return joint_at(x, M::kHead).y() - joint_at(x, M::kNeck).y();
      default: return 0;
    }
  }

  // ------------------------------------------------------------------------ face + expressions
  Status register_face(const wt::FaceModel& fm) {
    std::vector<Vector3d> c(468);
    for (int i = 0; i < 468; ++i) c[i] = 0.01 * Vector3d(fm.xyzuv[5 * i], fm.xyzuv[5 * i + 1], fm.xyzuv[5 * i + 2]);
    // Head vertices in front of the head joint.
    VSet head;
    for (int i = 0; i < V; ++i)
      if (m.v[i].y() > J[M::kNeck].y() + 0.02 && std::fabs(m.v[i].x()) < 0.1 && m.v[i].z() > J[M::kHead].z() - 0.02)
        head.push_back(i);
    int nose = head[0];
    for (int i : head)
      if (m.v[i].z() > m.v[nose].z()) nose = i;
    // Initial similarity: scale from face width (landmarks 234-454) vs the head's width at the
    // nose level; translation puts landmark 4 (nose tip) on the nose vertex.
    double hw = 0;
    for (int i : head)
      if (std::fabs(m.v[i].y() - m.v[nose].y()) < 0.01) hw = std::max(hw, std::fabs(m.v[i].x()));
    double s = 2 * hw / (c[454] - c[234]).norm();
    Matrix3d R = Matrix3d::Identity();
    Vector3d t = m.v[nose] - s * c[4];
    LOG("face init scale %.4f, nose vertex %d\n", s, nose);
    // ICP: closest head vertex for each landmark, Umeyama similarity, 30 iterations.
    for (int it = 0; it < 30; ++it) {
      MatrixXd src(3, 468), dst(3, 468);
      for (int i = 0; i < 468; ++i) {
        const Vector3d p = s * R * c[i] + t;
        int best = head[0];
        double bd = 1e9;
        for (int v : head) {
          const double dd = (m.v[v] - p).squaredNorm();
          if (dd < bd) { bd = dd; best = v; }
        }
        src.col(i) = c[i];
        dst.col(i) = m.v[best];
      }
      const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
      const double sc = std::cbrt(T.topLeftCorner<3, 3>().determinant());
      R = T.topLeftCorner<3, 3>() / sc;
      s = sc;
      t = T.topRightCorner<3, 1>();
    }
    LOG("face registered: scale %.5f\n", s);
    // Snap each landmark to its closest point on a head triangle.
    std::vector<char> is_head(V, 0);
    for (int v : head) is_head[v] = 1;
    std::vector<int> htri;
    for (int k = 0; k < int(m.tri.size()); ++k)
      if (is_head[m.tri[k][0]] && is_head[m.tri[k][1]] && is_head[m.tri[k][2]]) htri.push_back(k);
    lm_tri.resize(468);
    lm_bary.resize(468);
    lm_pos.resize(468);
    double err = 0;
    for (int i = 0; i < 468; ++i) {
      const Vector3d p = s * R * c[i] + t;
      double bd = 1e9;
      for (int k : htri) {
        const Vector3d a = m.v[m.tri[k][0]], b = m.v[m.tri[k][1]], cc = m.v[m.tri[k][2]];
        Vector3d bc = closest_bary(p, a, b, cc);
        const Vector3d q = bc[0] * a + bc[1] * b + bc[2] * cc;
        const double dd = (q - p).squaredNorm();
        if (dd < bd) {
          bd = dd;
          lm_tri[i] = m.tri[k];
          lm_bary[i] = bc;
          lm_pos[i] = q;
        }
      }
      err += std::sqrt(bd);
    }
    LOG("face landmarks: mean distance to the head surface %.2f mm\n", 1000 * err / 468);
    return Status::Ok();
  }
  static Vector3d closest_bary(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
    // Ericson, Real-Time Collision Detection 5.1.5.
    const Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
    const Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) { const double v = d1 / (d1 - d3); return {1 - v, v, 0}; }
    const Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) { const double w = d2 / (d2 - d6); return {1 - w, 0, w}; }
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
      const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
      return {0, 1 - w, w};
    }
    const double den = 1.0 / (va + vb + vc);
    const double v = vb * den, w = vc * den;
    return {1 - v - w, v, w};
  }
  // The jaw-open share of every face-region vertex (see build_expr); SLOT maps vertex -> index in
  // expr_verts or -1.
  std::vector<double> jaw_share(const std::vector<int>& slot, const Vector3d& hinge) const {
    const int F = int(expr_verts.size());
    std::vector<double> fixed(F, -1.0);
    auto pin = [&](int lm, double val) {  // the landmark's dominant triangle vertex
      int best = 0;
      for (int a = 1; a < 3; ++a)
        if (lm_bary[lm][a] > lm_bary[lm][best]) best = a;
      const int sl = slot[lm_tri[lm][best]];
      if (sl >= 0) fixed[sl] = val;
    };
    for (int f = 0; f < F; ++f) {
      const int i = expr_verts[f];
      bool rim = false;
      for (auto& e : m.adj[i])
        if (slot[e.first] < 0) rim = true;
      if (rim || m.v[i].z() < hinge.z() || m.v[i].y() > lm_pos[2].y()) fixed[f] = 0;  // rim, behind, above the nose base
    }
    for (int lm : {185, 40, 39, 37, 0, 267, 269, 270, 409, 1, 2, 98, 327, 50, 280, 205, 425}) pin(lm, 0.0);
    for (int lm : {146, 91, 181, 84, 17, 314, 405, 321, 375, 18, 200, 199, 175, 152, 148, 377}) pin(lm, 1.0);
    std::vector<int> idx(F, -1);
    int n = 0;
    for (int f = 0; f < F; ++f)
      if (fixed[f] < 0) idx[f] = n++;
    std::vector<Eigen::Triplet<double>> tr;
    VectorXd rhs = VectorXd::Zero(n);
    for (int f = 0; f < F; ++f) {
      if (idx[f] < 0) continue;
      const int i = expr_verts[f];
      double deg = 0;
      for (auto& e : m.adj[i]) {
        const int g = slot[e.first];
        if (g < 0) continue;
        deg += 1;
        if (idx[g] >= 0) tr.push_back({idx[f], idx[g], -1.0});
        else rhs[idx[f]] += fixed[g];
      }
      tr.push_back({idx[f], idx[f], deg});
    }
    Eigen::SparseMatrix<double> A(n, n);
    A.setFromTriplets(tr.begin(), tr.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
    const VectorXd x = solver.solve(rhs);
    std::vector<double> w(F);
    for (int f = 0; f < F; ++f) w[f] = idx[f] < 0 ? fixed[f] : std::min(1.0, std::max(0.0, x[idx[f]]));
    return w;
  }
  void build_expr() {
    // Face region: vertices with any head weight, above the neck joint.
    std::vector<int> slot(V, -1);
    for (int i = 0; i < V; ++i)
      if (wfull[i][M::kHead] > 0.0 && m.v[i].y() > J[M::kNeck].y()) {
        slot[i] = int(expr_verts.size());
        expr_verts.push_back(i);
      }
    const int F = int(expr_verts.size());
    auto L = [&](int k) { return lm_pos[k]; };
    auto bump = [&](const Vector3d& c, double r, const Vector3d& disp) {
      VectorXd d = VectorXd::Zero(3 * F);
      for (int f = 0; f < F; ++f) {
        const Vector3d& p = m.v[expr_verts[f]];
        const double g = std::exp(-(p - c).squaredNorm() / (2 * r * r));
        if (g > 1e-3 && p.z() > J[M::kHead].z()) d.segment<3>(3 * f) = g * disp;
      }
      return d;
    };
    auto add = [&](const char* name, VectorXd d) {
      expr_names.push_back(name);
      expr.push_back(std::move(d));
    };
    const Vector3d mouth_c = 0.5 * (L(13) + L(14));
    const double face_h = (L(10) - L(152)).norm();  // forehead-chin, ~0.18 m
    const double u = face_h / 0.18;                   // unit scale
    {  // jaw open: the lower face rotates about the jaw hinge (below the ears) by 0.35 rad, with
       // a per-vertex share w = the harmonic field over the face region (graph Laplacian, L w = 0)
       // that is 1 on the lower lip's outer contour and the chin, 0 on the upper lip's outer
       // contour, the nose, the cheekbones, everything behind the hinge and the region's rim.
       // The mesh has a mouth cavity joined to both lips, so the lips part along the mouth line
       // and the field fades smoothly into cheeks and neck.
      VectorXd d = VectorXd::Zero(3 * F);
      const Vector3d hinge(0, L(234).y() - 0.01 * u, 0.5 * (L(234).z() + L(454).z()));
      const double ang = 0.35;
      const Matrix3d Rx = Eigen::AngleAxisd(ang, Vector3d(1, 0, 0)).toRotationMatrix();
      const std::vector<double> w = jaw_share(slot, hinge);
      for (int f = 0; f < F; ++f) {
        const Vector3d& p = m.v[expr_verts[f]];
        d.segment<3>(3 * f) = w[f] * (Rx * (p - hinge) + hinge - p);
      }
      add("jaw_open", d);
    }
    const Vector3d up(0, 1, 0), back(0, 0, -1);
    const Vector3d lat_l(1, 0, 0), lat_r(-1, 0, 0);
    add("smile_l", bump(L(291), 0.012 * u, u * (0.006 * up + 0.003 * lat_l + 0.002 * back)));
    add("smile_r", bump(L(61), 0.012 * u, u * (0.006 * up + 0.003 * lat_r + 0.002 * back)));
    add("frown_l", bump(L(291), 0.012 * u, u * (-0.005 * up)));
    add("frown_r", bump(L(61), 0.012 * u, u * (-0.005 * up)));
    add("stretch_l", bump(L(291), 0.012 * u, u * 0.006 * lat_l));
    add("stretch_r", bump(L(61), 0.012 * u, u * 0.006 * lat_r));
    {  // pucker: lips toward the mouth centre and forward
      VectorXd d = VectorXd::Zero(3 * F);
      const double r = 0.016 * u;
      for (int f = 0; f < F; ++f) {
        const Vector3d& p = m.v[expr_verts[f]];
        const double g = std::exp(-(p - mouth_c).squaredNorm() / (2 * r * r));
        if (g > 1e-3 && p.z() > J[M::kHead].z())
          d.segment<3>(3 * f) = g * Vector3d(-0.35 * (p.x() - mouth_c.x()), 0, 0.006 * u);
      }
      add("pucker", d);
    }
    add("upper_lip_raise", bump(L(0), 0.009 * u, u * 0.004 * up));
    add("lower_lip_depress", bump(L(17), 0.009 * u, u * -0.004 * up));
    const Vector3d brow_l = 0.5 * (L(282) + L(334)), brow_r = 0.5 * (L(52) + L(105));
    add("brow_up_l", bump(brow_l, 0.016 * u, u * 0.007 * up));
    add("brow_up_r", bump(brow_r, 0.016 * u, u * 0.007 * up));
    add("brow_down_l", bump(brow_l, 0.014 * u, u * (-0.005 * up + 0.002 * lat_r)));
    add("brow_down_r", bump(brow_r, 0.014 * u, u * (-0.005 * up + 0.002 * lat_l)));
    for (int s = 0; s < 2; ++s) {  // eye closed: the upper lid comes down to the lid line
      const int a = s == 0 ? 263 : 33, b = s == 0 ? 362 : 133, top = s == 0 ? 386 : 159, bot = s == 0 ? 374 : 145;
      const Vector3d c = 0.25 * (L(a) + L(b) + L(top) + L(bot));
      const double ew = (L(a) - L(b)).norm();
      const double open = L(top).y() - L(bot).y();
      VectorXd d = VectorXd::Zero(3 * F);
      for (int f = 0; f < F; ++f) {
        const Vector3d& p = m.v[expr_verts[f]];
        if (p.z() < J[M::kHead].z()) continue;
        const double rx = (p.x() - c.x()) / (0.6 * ew);
        const double ry = (p.y() - c.y()) / (1.6 * std::max(open, 0.004 * u));
        const double g = std::exp(-2 * rx * rx) * (p.y() > c.y() - 0.1 * open ? std::exp(-0.5 * ry * ry) : 0);
        const double dy = -(p.y() - (c.y() - 0.35 * open));
        if (g > 1e-3 && dy < 0) d.segment<3>(3 * f) = g * Vector3d(0, std::max(dy, -1.2 * open), 0);
      }
      add(s == 0 ? "eye_close_l" : "eye_close_r", d);
    }
    const Vector3d hc = J[M::kHead];
    add("cheek_puff_l", bump(L(425), 0.02 * u, u * 0.005 * Vector3d(L(425) - hc).normalized()));
    add("cheek_puff_r", bump(L(205), 0.02 * u, u * 0.005 * Vector3d(L(205) - hc).normalized()));
  }

  // ---------------------------------------------------------------------------- keypoints
  struct KP {
    std::vector<std::pair<int, double>> joints, verts;
  };
  std::vector<KP> kps;
  KP lmk(int k) const {
    KP r;
    for (int a = 0; a < 3; ++a) r.verts.push_back({lm_tri[k][a], lm_bary[k][a]});
    return r;
  }
  KP avg(std::initializer_list<KP> list) const {
    KP r;
    const double n = double(list.size());
    for (const KP& k : list) {
      for (auto e : k.joints) r.joints.push_back({e.first, e.second / n});
      for (auto e : k.verts) r.verts.push_back({e.first, e.second / n});
    }
    return r;
  }
  static KP joint(int j) {
    KP r;
    r.joints.push_back({j, 1.0});
    return r;
  }
  void build_keypoints() {
    kps.assign(M::kNumKeypoints, KP());
    // Body (BlazePose order). Eyes: corners from the face landmarks; eye centre = mean of the
    // two corners and the two lid midpoints.
    kps[M::kNose] = lmk(1);
    kps[M::kLeftEyeInner] = lmk(362);
    kps[M::kLeftEye] = avg({lmk(362), lmk(263), lmk(386), lmk(374)});
    kps[M::kLeftEyeOuter] = lmk(263);
    kps[M::kRightEyeInner] = lmk(133);
    kps[M::kRightEye] = avg({lmk(133), lmk(33), lmk(159), lmk(145)});
    kps[M::kRightEyeOuter] = lmk(33);
    for (int s = 0; s < 2; ++s) {  // ears: the three most lateral head vertices near tragus height
      const double sx = s == 0 ? 1 : -1;
      std::vector<std::pair<double, int>> c;
      const double y0 = lm_pos[s == 0 ? 454 : 234].y();
      for (int i = 0; i < V; ++i)
        if (std::fabs(m.v[i].y() - y0) < 0.015 && m.v[i].y() > J[M::kNeck].y() + 0.03 && std::fabs(m.v[i].z() - J[M::kHead].z()) < 0.05)
          c.push_back({-sx * m.v[i].x(), i});
      std::sort(c.begin(), c.end());
      KP k;
      for (int q = 0; q < 3 && q < int(c.size()); ++q) k.verts.push_back({c[q].second, 1.0 / 3});
      kps[s == 0 ? M::kLeftEar : M::kRightEar] = k;
    }
    kps[M::kMouthLeft] = lmk(291);
    kps[M::kMouthRight] = lmk(61);
    kps[M::kLeftShoulder] = joint(M::kShoulderL);
    kps[M::kRightShoulder] = joint(M::kShoulderR);
    kps[M::kLeftElbow] = joint(M::kElbowL);
    kps[M::kRightElbow] = joint(M::kElbowR);
    kps[M::kLeftWrist] = joint(M::kWristL);
    kps[M::kRightWrist] = joint(M::kWristR);
    kps[M::kLeftPinky] = joint(M::hand_joint(M::kLeft, M::kPinky, 0));
    kps[M::kRightPinky] = joint(M::hand_joint(M::kRight, M::kPinky, 0));
    kps[M::kLeftIndex] = joint(M::hand_joint(M::kLeft, M::kIndex, 0));
    kps[M::kRightIndex] = joint(M::hand_joint(M::kRight, M::kIndex, 0));
    kps[M::kLeftThumb] = joint(M::hand_joint(M::kLeft, M::kThumb, 1));
    kps[M::kRightThumb] = joint(M::hand_joint(M::kRight, M::kThumb, 1));
    kps[M::kLeftHip] = joint(M::kHipL);
    kps[M::kRightHip] = joint(M::kHipR);
    kps[M::kLeftKnee] = joint(M::kKneeL);
    kps[M::kRightKnee] = joint(M::kKneeR);
    kps[M::kLeftAnkle] = joint(M::kAnkleL);
    kps[M::kRightAnkle] = joint(M::kAnkleR);
    for (int s = 0; s < 2; ++s) {  // heel: midpoint of two back-of-heel vertices (App. C.2)
      KP h;
      h.verts = {{heel_v[s][0], 0.5}, {heel_v[s][1], 0.5}};
      kps[s == 0 ? M::kLeftHeel : M::kRightHeel] = h;
      KP t;
      t.verts = {{toe_tip_v[s], 1.0}};
      kps[s == 0 ? M::kLeftFootIndex : M::kRightFootIndex] = t;
    }
    for (int s = 0; s < 2; ++s) {
      const int base = M::hand_kp(M::Side(s));
      kps[base] = joint(M::wrist_joint(M::Side(s)));
      for (int k = 0; k < 20; ++k) kps[base + 1 + k] = joint((s == 0 ? M::kHandL : M::kHandR) + k);
    }
    for (int i = 0; i < 468; ++i) kps[M::kKpFace + i] = lmk(i);
  }

  // ------------------------------------------------------------------------------- priors
  std::vector<double> body_mu, body_A, hand_mu[2], hand_A[2], lim_lo, lim_hi;
  std::vector<float> holdout;  // held-out CMU frames [N][63]
  int n_holdout = 0;
  Status build_body_prior(const std::vector<wt::Bvh>& clips, const std::vector<std::string>& labels) {
    // CMU joint driving each of our body joints (global rotation), and the CMU child whose rest
    // offset gives the bone direction.
    struct Map { int ours; const char* cmu; const char* cmu_child; };
    static const Map maps[] = {
        {M::kPelvis, "Hips", nullptr},
        {M::kHipL, "LeftUpLeg", "LeftLeg"}, {M::kKneeL, "LeftLeg", "LeftFoot"},
        {M::kAnkleL, "LeftFoot", "LeftToeBase"}, {M::kToeL, "LeftToeBase", "End"},
        {M::kHipR, "RightUpLeg", "RightLeg"}, {M::kKneeR, "RightLeg", "RightFoot"},
        {M::kAnkleR, "RightFoot", "RightToeBase"}, {M::kToeR, "RightToeBase", "End"},
        {M::kSpine1, "LowerBack", "Spine"}, {M::kSpine2, "Spine", "Spine1"}, {M::kSpine3, "Spine1", "Neck1"},
        {M::kNeck, "Neck1", "Head"}, {M::kHead, "Head", "End"},
        {M::kCollarL, "LeftShoulder", "LeftArm"}, {M::kShoulderL, "LeftArm", "LeftForeArm"},
        {M::kElbowL, "LeftForeArm", "LeftHand"}, {M::kWristL, "LeftHand", "LFingers"},
        {M::kCollarR, "RightShoulder", "RightArm"}, {M::kShoulderR, "RightArm", "RightForeArm"},
        {M::kElbowR, "RightForeArm", "RightHand"}, {M::kWristR, "RightHand", "RFingers"},
    };
    std::vector<Eigen::VectorXd> train, test;
    for (size_t c = 0; c < clips.size(); ++c) {
      const wt::Bvh& b = clips[c];
      auto find = [&](const char* name, int after) {
        for (int i = std::max(0, after); i < int(b.joints.size()); ++i)
          if (b.joints[i].name == name && (after < 0 || b.joints[i].parent == after || std::string(name) != "End")) {
            if (std::string(name) == "End" && b.joints[i].parent != after) continue;
            return i;
          }
        return -1;
      };
      int cj[22], cc[22];
      Matrix3d D[22];
      std::vector<double> r0, p0;
      std::vector<double> zero(b.num_channels, 0.0);
      wt::Bvh rest = b;
      rest.values = zero;
      rest.num_frames = 1;
      wt::bvh_pose(rest, 0, &r0, &p0);
      for (const Map& mp : maps) {
        cj[mp.ours] = find(mp.cmu, -1);
        if (cj[mp.ours] < 0) return Status::Error(labels[c] + ": no joint " + mp.cmu);
        if (!mp.cmu_child) { D[mp.ours] = Matrix3d::Identity(); continue; }
        cc[mp.ours] = std::string(mp.cmu_child) == "End" ? find("End", cj[mp.ours]) : find(mp.cmu_child, -1);
        if (cc[mp.ours] < 0) return Status::Error(labels[c] + ": no joint " + mp.cmu_child);
        const Vector3d cmu_dir(p0[3 * cc[mp.ours]] - p0[3 * cj[mp.ours]], p0[3 * cc[mp.ours] + 1] - p0[3 * cj[mp.ours] + 1],
                               p0[3 * cc[mp.ours] + 2] - p0[3 * cj[mp.ours] + 2]);
        const Vector3d our_dir = bone_end(mp.ours) - J[mp.ours];
        D[mp.ours] = rot_between(our_dir, cmu_dir);
      }
      // Frames: every 4th (30 Hz); clip 0 and the first 70% of clip 1 train, the rest of clip 1
      // is held out.
      std::vector<double> rg, pg;
      for (int f = 0; f < b.num_frames; f += 4) {
        wt::bvh_pose(b, f, &rg, &pg);
        Matrix3d G[22];
        for (int j = 0; j < 22; ++j) {
          Matrix3d C;
          for (int q = 0; q < 9; ++q) C(q / 3, q % 3) = rg[9 * cj[j] + q];
          G[j] = C * D[j];
        }
        VectorXd th(63);
        for (int j = 1; j < 22; ++j) th.segment<3>(3 * (j - 1)) = log_so3(G[M::kJointParents[j]].transpose() * G[j]);
        const bool held = c + 1 == clips.size() && f >= int(0.7 * b.num_frames);
        (held ? test : train).push_back(th);
      }
    }
    const int N = int(train.size());
    VectorXd mu = VectorXd::Zero(63);
    for (auto& t : train) mu += t;
    mu /= N;
    MatrixXd C = MatrixXd::Zero(63, 63);
    for (auto& t : train) C += (t - mu) * (t - mu).transpose();
    C /= N;
    C += 0.05 * 0.05 * MatrixXd::Identity(63, 63);  // floor: 0.05 rad std on every axis
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(C);
    const MatrixXd A = es.eigenvectors() * es.eigenvalues().cwiseInverse().cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
    body_mu.assign(mu.data(), mu.data() + 63);
    body_A.resize(63 * 63);
    for (int r = 0; r < 63; ++r)
      for (int c = 0; c < 63; ++c) body_A[63 * r + c] = A(r, c);
    n_holdout = int(test.size());
    for (auto& t : test)
      for (int k = 0; k < 63; ++k) holdout.push_back(float(t[k]));
    double tr = 0, te = 0;
    for (auto& t : train) tr += (A * (t - mu)).squaredNorm();
    for (auto& t : test) te += (A * (t - mu)).squaredNorm();
    LOG("body prior: %d training frames, %d held out; mean ||A(θ-μ)||² train %.1f, held-out %.1f\n", N, n_holdout,
        tr / N, te / std::max(1, n_holdout));
    return Status::Ok();
  }
  void build_hand_prior_and_limits() {
    lim_lo.assign(M::kNumDof, 0);
    lim_hi.assign(M::kNumDof, 0);
    auto box = [&](int j, double a) {
      for (int k = 0; k < 3; ++k) { lim_lo[3 * j + k] = -a; lim_hi[3 * j + k] = a; }
    };
    box(M::kPelvis, M_PI);
    for (int j : {M::kSpine1, M::kSpine2, M::kSpine3}) box(j, 0.8);
    box(M::kNeck, 1.0);
    box(M::kHead, 1.0);
    for (int s = 0; s < 2; ++s) {
      box(s ? M::kCollarR : M::kCollarL, 0.6);
      box(s ? M::kShoulderR : M::kShoulderL, 2.8);
      box(s ? M::kElbowR : M::kElbowL, 2.8);
      box(s ? M::kWristR : M::kWristL, 1.6);
      box(s ? M::kHipR : M::kHipL, 2.4);
      const int kn = s ? M::kKneeR : M::kKneeL;
      box(kn, 0.4);
      lim_lo[3 * kn] = -0.1;
      lim_hi[3 * kn] = 2.7;  // knee flexion: +x rotation swings the shank backward (-z)
      box(s ? M::kAnkleR : M::kAnkleL, 1.0);
      box(s ? M::kToeR : M::kToeL, 0.8);
    }
    for (int s = 0; s < 2; ++s) {
      hand_mu[s].assign(60, 0);
      hand_A[s].assign(60 * 60, 0);
      const int base = s == 0 ? M::kHandL : M::kHandR;
      // Palm normal (toward the palm side): from the index->pinky direction and the finger
      // direction, mirrored per side.
      const Vector3d fdir = (J[M::hand_joint(M::Side(s), M::kMiddle, 3)] - J[M::hand_joint(M::Side(s), M::kMiddle, 0)]).normalized();
      const Vector3d across = (J[M::hand_joint(M::Side(s), M::kPinky, 0)] - J[M::hand_joint(M::Side(s), M::kIndex, 0)]).normalized();
      Vector3d palm = fdir.cross(across).normalized();
      if (s == 0) palm = -palm;
      LOG("hand %d palm normal %.2f %.2f %.2f\n", s, palm.x(), palm.y(), palm.z());
      for (int f = 0; f < 5; ++f) {
        for (int k = 0; k < 4; ++k) {
          const int j = base + 4 * f + k;
          const int q = 4 * f + k;
          Vector3d b = k < 3 ? (J[j + 1] - J[j]).normalized() : (J[j] - J[j - 1]).normalized();
          Vector3d flex = b.cross(palm).normalized();   // rotation +about flex moves b toward the palm
          Vector3d abd = b.cross(flex).normalized();
          // Anatomical std (rad) of flexion, abduction, twist and mean flexion.
          double sf = 0.5, sa = k == 0 ? 0.18 : 0.05, st = 0.05, mf = k == 0 ? 0.15 : 0.2;
          double rf = 1.7, ra = k == 0 ? 0.35 : 0.1, rt = 0.15;
          if (f == 0) { sf = 0.35; sa = k == 0 ? 0.3 : 0.1; st = k == 0 ? 0.2 : 0.05; mf = 0.1; rf = 1.2; ra = k == 0 ? 0.8 : 0.2; rt = k == 0 ? 0.5 : 0.15; }
          if (k == 3) { sf = sa = st = 0.02; mf = 0; rf = ra = rt = 0; }  // tips: no effect
          Matrix3d Fm;
          Fm.col(0) = flex;
          Fm.col(1) = abd;
          Fm.col(2) = b;
          const Matrix3d Ablk = Fm * Vector3d(1 / sf, 1 / sa, 1 / st).asDiagonal() * Fm.transpose();
          const Vector3d mean = mf * flex;
          for (int r = 0; r < 3; ++r) {
            hand_mu[s][3 * q + r] = mean[r];
            for (int c = 0; c < 3; ++c) hand_A[s][(3 * q + r) * 60 + 3 * q + c] = Ablk(r, c);
            // Box containing the anatomical range: flexion [-0.3 rf .. rf], |abd| <= ra, |twist| <= rt.
            const double ext = 0.5 * 1.3 * rf * std::fabs(flex[r]) + ra * std::fabs(abd[r]) + rt * std::fabs(b[r]);
            const double mid = 0.5 * 0.7 * rf * flex[r];
            lim_lo[3 * j + r] = mid - ext;
            lim_hi[3 * j + r] = mid + ext;
          }
        }
      }
    }
  }

  // ------------------------------------------------------------------------------- writing
  Status write(const std::string& out, const std::string& provenance) {
    mtc::ContainerWriter w("BODY");
    std::vector<float> rest(3 * V);
    for (int i = 0; i < V; ++i)
      for (int a = 0; a < 3; ++a) rest[3 * i + a] = float(m.v[i][a]);
    const int T = int(m.tri.size());
    std::vector<int32_t> tris(3 * T), tuv(3 * T);
    for (int t = 0; t < T; ++t)
      for (int a = 0; a < 3; ++a) { tris[3 * t + a] = m.tri[t][a]; tuv[3 * t + a] = m.tri_uv[t][a]; }
    std::vector<int32_t> sj(4 * V);
    std::vector<float> sw(4 * V);
    for (int i = 0; i < V; ++i)
      for (int k = 0; k < 4; ++k) { sj[4 * i + k] = skin_j[i][k]; sw[4 * i + k] = float(skin_w[i][k]); }
    // Renormalise in float so the stored weights sum to 1 within float rounding.
    for (int i = 0; i < V; ++i) {
      float s = sw[4 * i] + sw[4 * i + 1] + sw[4 * i + 2] + sw[4 * i + 3];
      for (int k = 0; k < 4; ++k) sw[4 * i + k] /= s;
    }
    const int S = int(shape.size()), E = int(expr.size()), F = int(expr_verts.size());
    std::vector<float> sb(size_t(S) * 3 * V), eb(size_t(E) * 3 * F);
    for (int k = 0; k < S; ++k)
      for (int i = 0; i < 3 * V; ++i) sb[size_t(k) * 3 * V + i] = float(shape[k][i]);
    for (int k = 0; k < E; ++k)
      for (int i = 0; i < 3 * F; ++i) eb[size_t(k) * 3 * F + i] = float(expr[k][i]);
    std::vector<int32_t> jptr{0}, jidx;
    std::vector<float> jw;
    for (int j = 0; j < M::kNumJoints; ++j) {
      for (auto& e : jset[j].w) { jidx.push_back(e.first); jw.push_back(float(e.second)); }
      jptr.push_back(int32_t(jidx.size()));
    }
    std::vector<int32_t> kjp{0}, kji, kvp{0}, kvi;
    std::vector<float> kjw, kvw;
    for (const KP& k : kps) {
      for (auto& e : k.joints) { kji.push_back(e.first); kjw.push_back(float(e.second)); }
      for (auto& e : k.verts) { kvi.push_back(e.first); kvw.push_back(float(e.second)); }
      kjp.push_back(int32_t(kji.size()));
      kvp.push_back(int32_t(kvi.size()));
    }
    std::vector<int32_t> parents(M::kJointParents, M::kJointParents + M::kNumJoints);
    // POF parts (Eq. 3.1): body over BlazePose keypoints, hand over hand keypoints.
    const int bp[][2] = {{M::kLeftShoulder, M::kLeftElbow}, {M::kLeftElbow, M::kLeftWrist},
                         {M::kRightShoulder, M::kRightElbow}, {M::kRightElbow, M::kRightWrist},
                         {M::kLeftHip, M::kLeftKnee}, {M::kLeftKnee, M::kLeftAnkle},
                         {M::kRightHip, M::kRightKnee}, {M::kRightKnee, M::kRightAnkle},
                         {M::kLeftAnkle, M::kLeftFootIndex}, {M::kRightAnkle, M::kRightFootIndex},
                         {M::kLeftHeel, M::kLeftFootIndex}, {M::kRightHeel, M::kRightFootIndex},
                         {M::kRightShoulder, M::kLeftShoulder}, {M::kRightHip, M::kLeftHip},
                         {M::kLeftHip, M::kLeftShoulder}, {M::kRightHip, M::kRightShoulder},
                         {M::kRightEar, M::kLeftEar}, {M::kLeftWrist, M::kLeftIndex},
                         {M::kRightWrist, M::kRightIndex}};
    std::vector<int32_t> bparts;
    for (auto& p : bp) { bparts.push_back(p[0]); bparts.push_back(p[1]); }
    std::vector<int32_t> hparts;  // in hand-local numbering 0..20
    for (int f = 0; f < 5; ++f)
      for (int k = 0; k < 4; ++k) { hparts.push_back(k == 0 ? 0 : 1 + 4 * f + k - 1); hparts.push_back(1 + 4 * f + k); }
    std::vector<float> lim(2 * M::kNumDof);
    for (int i = 0; i < M::kNumDof; ++i) { lim[2 * i] = float(lim_lo[i]); lim[2 * i + 1] = float(lim_hi[i]); }
    auto f32 = [](const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); };
    const std::vector<float> bmu = f32(body_mu), bA = f32(body_A);
    std::vector<float> hmu, hA;
    for (int s = 0; s < 2; ++s) {
      for (double x : hand_mu[s]) hmu.push_back(float(x));
      for (double x : hand_A[s]) hA.push_back(float(x));
    }
    using mtc::DType;
    auto I = [](const std::vector<int32_t>& v) { return v.size() * 4; };
    auto Fz = [](const std::vector<float>& v) { return v.size() * 4; };
    MTC_TRY(w.add("rest_vertices", DType::F32, {V, 3}, rest.data(), Fz(rest)));
    MTC_TRY(w.add("triangles", DType::I32, {T, 3}, tris.data(), I(tris)));
    MTC_TRY(w.add("uvs", DType::F32, {int64_t(m.uv.size() / 2), 2}, m.uv.data(), Fz(m.uv)));
    MTC_TRY(w.add("triangle_uvs", DType::I32, {T, 3}, tuv.data(), I(tuv)));
    MTC_TRY(w.add("joint_parents", DType::I32, {M::kNumJoints}, parents.data(), I(parents)));
    MTC_TRY(w.add("skin_joints", DType::I32, {V, 4}, sj.data(), I(sj)));
    MTC_TRY(w.add("skin_weights", DType::F32, {V, 4}, sw.data(), Fz(sw)));
    MTC_TRY(w.add("joint_regressor_ptr", DType::I32, {M::kNumJoints + 1}, jptr.data(), I(jptr)));
    MTC_TRY(w.add("joint_regressor_vertex", DType::I32, {int64_t(jidx.size())}, jidx.data(), I(jidx)));
    MTC_TRY(w.add("joint_regressor_weight", DType::F32, {int64_t(jw.size())}, jw.data(), Fz(jw)));
    MTC_TRY(w.add("shape_basis", DType::F32, {S, V, 3}, sb.data(), Fz(sb)));
    MTC_TRY(w.add("expr_vertices", DType::I32, {F}, expr_verts.data(), size_t(F) * 4));
    MTC_TRY(w.add("expr_basis", DType::F32, {E, F, 3}, eb.data(), Fz(eb)));
    MTC_TRY(w.add("keypoint_joint_ptr", DType::I32, {M::kNumKeypoints + 1}, kjp.data(), I(kjp)));
    MTC_TRY(w.add("keypoint_joint_index", DType::I32, {int64_t(kji.size())}, kji.data(), I(kji)));
    MTC_TRY(w.add("keypoint_joint_weight", DType::F32, {int64_t(kjw.size())}, kjw.data(), Fz(kjw)));
    MTC_TRY(w.add("keypoint_vertex_ptr", DType::I32, {M::kNumKeypoints + 1}, kvp.data(), I(kvp)));
    MTC_TRY(w.add("keypoint_vertex_index", DType::I32, {int64_t(kvi.size())}, kvi.data(), I(kvi)));
    MTC_TRY(w.add("keypoint_vertex_weight", DType::F32, {int64_t(kvw.size())}, kvw.data(), Fz(kvw)));
    MTC_TRY(w.add("body_parts", DType::I32, {int64_t(bparts.size() / 2), 2}, bparts.data(), I(bparts)));
    MTC_TRY(w.add("hand_parts", DType::I32, {20, 2}, hparts.data(), I(hparts)));
    MTC_TRY(w.add("body_prior_mean", DType::F32, {63}, bmu.data(), Fz(bmu)));
    MTC_TRY(w.add("body_prior_A", DType::F32, {63, 63}, bA.data(), Fz(bA)));
    MTC_TRY(w.add("hand_prior_mean", DType::F32, {2, 60}, hmu.data(), Fz(hmu)));
    MTC_TRY(w.add("hand_prior_A", DType::F32, {2, 60, 60}, hA.data(), Fz(hA)));
    MTC_TRY(w.add("joint_limits", DType::F32, {M::kNumJoints, 3, 2}, lim.data(), Fz(lim)));
    MTC_TRY(w.add("cmu_holdout_theta", DType::F32, {n_holdout, 63}, holdout.data(), Fz(holdout)));
    std::string meta = "format=mtc-body\nmodel_version=1\n" + provenance;
    meta += "shape_names=";
    for (int k = 0; k < S; ++k) meta += (k ? "," : "") + shape_names[k];
    meta += "\nexpr_names=";
    for (int k = 0; k < E; ++k) meta += (k ? "," : "") + expr_names[k];
    meta += "\n";
    w.set_metadata(meta);
    return w.write_file(out);
  }
};

int run(int argc, char** argv) {
  std::string mesh, face, face_js, out;
  std::vector<std::string> bvhs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = nullptr;
    if (a == "-v" || a == "--verbose") { g_verbose = true; continue; }
    if (a == "--mesh" || a == "--face" || a == "--face-js" || a == "--bvh" || a == "-o") {
      v = next();
      if (!v) { std::fprintf(stderr, "build-body: %s needs a value\n", a.c_str()); return 2; }
    }
    if (a == "--mesh") mesh = v;
    else if (a == "--face") face = v;
    else if (a == "--face-js") face_js = v;
    else if (a == "--bvh") bvhs.push_back(v);
    else if (a == "-o") out = v;
    else { std::fprintf(stderr, "build-body: unknown option '%s'\n", a.c_str()); return 2; }
  }
  if (mesh.empty() || face.empty() || face_js.empty() || bvhs.empty() || out.empty()) {
    std::fprintf(stderr, "usage: weights_tool build-body --mesh human.zae --face face_mesh_solution_packed_assets.data "
                         "--face-js face_mesh_solution_packed_assets_loader.js --bvh 01_01.bvh [--bvh 01_03.bvh] -o OUT.mtcmodel [-v]\n");
    return 2;
  }
  Builder b;
  auto fail = [](const Status& s) { std::fprintf(stderr, "build-body: %s\n", s.message().c_str()); return 1; };
  Status st = b.load_mesh(mesh);
  if (!st.ok()) return fail(st);
  if (!(st = b.place_joints()).ok()) return fail(st);
  std::vector<uint8_t> js, data;
  if (!(st = wt::read_file_bytes(face_js, &js)).ok()) return fail(st);
  uint64_t s0 = 0, s1 = 0;
  if (!(st = wt::loader_js_offsets(std::string(js.begin(), js.end()), "geometry_pipeline_metadata_landmarks.binarypb", &s0, &s1)).ok())
    return fail(st);
  if (!(st = wt::read_file_bytes(face, &data)).ok()) return fail(st);
  if (s1 > data.size()) return fail(Status::Error(face + ": shorter than the loader's offsets"));
  wt::FaceModel fm;
  if (!(st = wt::face_model_read(data.data() + s0, size_t(s1 - s0), face + ":geometry_pipeline_metadata_landmarks.binarypb", &fm)).ok())
    return fail(st);
  if (!(st = b.register_face(fm)).ok()) return fail(st);
  if (!(st = b.skin()).ok()) return fail(st);
  b.build_shape();
  b.build_expr();
  b.build_keypoints();
  std::vector<wt::Bvh> clips;
  for (const std::string& p : bvhs) {
    std::vector<uint8_t> t;
    if (!(st = wt::read_file_bytes(p, &t)).ok()) return fail(st);
    clips.emplace_back();
    if (!(st = wt::bvh_read(std::string(t.begin(), t.end()), p, &clips.back())).ok()) return fail(st);
  }
  if (!(st = b.build_body_prior(clips, bvhs)).ok()) return fail(st);
  b.build_hand_prior_and_limits();
  auto base = [](const std::string& p) { const size_t k = p.rfind('/'); return k == std::string::npos ? p : p.substr(k + 1); };
  std::string prov = "source_mesh=" + base(mesh) + ":human.dae (MakeHuman base mesh, assimp-testmodels 5.2.5~ds0-1)\n" +
                     "source_face=" + base(face) + ":geometry_pipeline_metadata_landmarks.binarypb (@mediapipe/face_mesh 0.4.1657299874)\n";
  for (auto& p : bvhs) prov += "source_mocap=" + base(p) + " (CMU Graphics Lab, cgspeed BVH)\n";
  if (!(st = b.write(out, prov)).ok()) return fail(st);
  std::printf("build-body: wrote %s (%d vertices, %zu triangles, %d joints, %zu shape, %zu expression bases)\n", out.c_str(),
              b.V, b.m.tri.size(), M::kNumJoints, b.shape.size(), b.expr.size());
  return 0;
}

wt::Registrar reg("build-body", "open assets -> models/body.mtcmodel (the open total-body model)", &run);

}  // namespace
