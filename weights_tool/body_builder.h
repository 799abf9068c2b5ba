// weights_tool/body_builder.h — the state of `weights_tool build-body` and its steps, one file
// each (the method itself is described in build_body.cpp, the file it writes in
// src/model/body_model.h):
//   body_mesh.cpp       1. the MakeHuman mesh, and the vertex-set geometry the later steps use
//   body_skeleton.cpp   2. the 62 joints and their regressor R_J from the A-pose geometry
//   body_skinning.cpp   3. bone-heat skinning weights
//   body_shape.cpp      4. the shape bases S_k
//   body_face.cpp       5. the canonical face registered onto the head; expression bases E_k
//   body_keypoints.cpp  6. the 543 measurement keypoints
//   body_priors.cpp     7. the body pose prior (CMU), the hand prior and the joint limits
//   body_write.cpp      8. the .mtcmodel container
// Model frame everywhere: metres, Y up, the rest body stands on y = 0 facing +Z, the person's
// left = +X (MakeHuman's export frame). Every step is deterministic (fixed iteration orders).
#pragma once
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // false positives inside Eigen's products
#endif
#include <Eigen/Dense>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include <array>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include "body_assets.h"
#include "skin_heat.h"
#include "core/status.h"
#include "model/body_model.h"

namespace wt {
namespace body {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using mtc::Status;
namespace M = mtc::model;

// -v: each step logs what it found to stderr.
extern bool g_verbose;
#define LOG(...) \
  do {           \
    if (g_verbose) std::fprintf(stderr, __VA_ARGS__); \
  } while (0)

// ------------------------------------------------------------------ mesh and vertex sets
struct Mesh {
  std::vector<Vector3d> v;                               // [V] rest positions, model frame
  std::vector<std::array<int, 3>> tri, tri_uv;           // vertex / uv indices per corner
  std::vector<float> uv;                                 // [NUV][2], v up
  std::vector<std::vector<std::pair<int, double>>> adj;  // neighbours with edge lengths (m)
};

using VSet = std::vector<int>;
Vector3d centroid(const Mesh& m, const VSet& s);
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
// A joint as a fixed weighted mean of vertices (one row of the regressor R_J).
struct WSet {
  std::vector<std::pair<int, double>> w;
  Vector3d pos(const Mesh& m) const {
    Vector3d c = Vector3d::Zero();
    for (auto& e : w) c += e.second * m.v[e.first];
    return c;
  }
};
WSet uniform(const VSet& s);
// Torso joint: slab at height y (half-height h), xlo < x < xhi, pulled toward the back.
WSet torso_slab(const Mesh& m, double y, double h, double xlo, double xhi, double back_blend);
Vector3d principal_axis(const Mesh& m, const VSet& s, Vector3d* mean);
Matrix3d rot_between(const Vector3d& a, const Vector3d& b);  // minimal rotation taking a to b
Vector3d log_so3(const Matrix3d& R);
Eigen::VectorXd mirror_pose(const Eigen::VectorXd& th);  // θ of joints 1..21 [63], mirrored through x = 0
inline double smoothstep(double e0, double e1, double x) {
  double t = std::min(1.0, std::max(0.0, (x - e0) / (e1 - e0)));
  return t * t * (3 - 2 * t);
}

// ------------------------------------------------------------------------- the builder
// The steps run in the order of build_body.cpp's driver; each reads what earlier ones wrote.
struct BodyBuilder {
  // 1. mesh (body_mesh.cpp)
  Mesh m;
  int V = 0;
  double H = 0;  // stature: the highest vertex above the floor (m)
  Status load_mesh(const std::string& zae);

  // 2. skeleton (body_skeleton.cpp)
  double crotch_y = 0;
  WSet jset[M::kNumJoints];    // regressor row of each joint
  Vector3d J[M::kNumJoints];   // rest joints
  Vector3d arm_dir[2], hand_end[2];
  std::vector<int> hand_of;    // vertex -> side (0/1) if in a hand, else -1
  std::vector<int> finger_of;  // vertex -> finger 0..4 if beyond that finger's web, else -1
  std::vector<double> geo[2];  // geodesic distance from the wrist ring (hand vertices)
  Vector3d head_top, toe_tip[2];
  int toe_tip_v[2] = {0, 0}, heel_v[2][2] = {{0, 0}, {0, 0}}, head_top_v = 0;
  std::vector<int> girth_set;  // torso vertices of a horizontal slab at spine1 height
  Status place_joints();
  Status place_hand(int s, const VSet& wrist_ring);
  int child_of(int j) const;       // the child that ends joint j's bone (-1 for leaves)
  Vector3d bone_end(int j) const;  // that child; head top / toe tip for those leaves; J[j] for fingertips
  static int side_of_joint(int j);  // 0 left, 1 right, -1 midline
  static bool in_subtree(int k, int j);  // is k in the subtree of j (inclusive)?

  // 3. skinning (body_skinning.cpp)
  std::vector<std::array<int, 4>> skin_j;
  std::vector<std::array<double, 4>> skin_w;
  std::vector<std::vector<double>> wfull;  // [V][62]: all weights, then the kept 4
  wt::HeatStats heat_stats;
  Status skin();
  std::vector<wt::HeatBone> heat_bones() const;
  bool allowed_heat(int i, int j) const;
  void face_on_head();
  void fade_arm_weights_on_torso();

  // 4. shape (body_shape.cpp)
  std::vector<VectorXd> shape;  // [S] each [3V], metres per unit φ_k
  std::vector<std::string> shape_names;
  std::vector<std::pair<int, int>> tri_edges;  // unique triangle edges (shape_dot)
  void build_shape();
  VectorXd stretch(const std::vector<std::pair<int, Vector3d>>& bones) const;
  VectorXd radial(const std::vector<int>& joints, double frac, bool horizontal) const;
  VectorXd scale_about(const std::vector<int>& joints, int center, double frac) const;
  std::vector<int> hand_joints(int s) const;
  double shape_dot(const VectorXd& d1, const VectorXd& d2);
  Vector3d joint_at(const VectorXd& x, int j) const;
  double measure_shape(int k, const VectorXd& x) const;
  // Share of the chest field taken off the rest mesh: 0.5 a sex-neutral rest (the default), 1 a
  // male rest (build-body --rest-chest). The sex basis adds kSexChestPerUnit of it per unit.
  double rest_chest_share = 0.5;
  static constexpr double kSexChestPerUnit = 0.5;
  VectorXd chest_bulge();           // the rest mesh's breasts ahead of a flat chest wall [3V]
  int chest_peak_v[2] = {0, 0}, sternum_v = 0;  // the sex basis's measurement points

  // 5. face and expressions (body_face.cpp)
  std::vector<std::array<int, 3>> lm_tri;  // [468] head triangle of each face landmark
  std::vector<Vector3d> lm_bary, lm_pos;   // its barycentric coordinates, its rest position
  std::vector<int> expr_verts;             // [F] face-region vertices
  std::vector<VectorXd> expr;              // [E] each [3F], metres per unit σ_k
  std::vector<std::string> expr_names;
  Status register_face(const wt::FaceModel& fm);
  static Vector3d closest_bary(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c);
  std::vector<double> jaw_share(const std::vector<int>& slot, const Vector3d& hinge) const;
  void build_expr();

  // 6. keypoints (body_keypoints.cpp)
  struct KP {  // a keypoint = Σ weight · posed joint + Σ weight · posed vertex
    std::vector<std::pair<int, double>> joints, verts;
  };
  std::vector<KP> kps;  // [kNumKeypoints]
  void build_keypoints();
  KP lmk(int k) const;
  KP avg(std::initializer_list<KP> list) const;
  static KP joint(int j);

  // 7. priors and limits (body_priors.cpp)
  std::vector<double> body_mu, body_A, hand_mu[2], hand_A[2], lim_lo, lim_hi;
  std::vector<float> holdout;  // held-out CMU frames [N][63]
  int n_holdout = 0;
  bool mirror_prior = true;    // train on each frame and its mirror image too (mirror_pose)
  // CLIPS train (the last one's final 30% held out); SCORE_CLIPS are only scored (-v log).
  Status build_body_prior(const std::vector<wt::Bvh>& clips, const std::vector<std::string>& labels,
                          const std::vector<wt::Bvh>& score_clips = {});
  void build_hand_prior_and_limits();

  // 8. the file (body_write.cpp): the tensor table of src/model/body_model.h
  Status write(const std::string& out, const std::string& provenance);
};

}  // namespace body
}  // namespace wt
