// tools/e2e/metrics.h — the field's metrics on the rendered benchmark (tools/e2e, tests/test_e2e.cpp).
// Definitions (docs/e2e.md): camera frame, metres in, millimetres / px out.
//   body joints: the 12 joints every system defines — shoulders, elbows, wrists, hips, knees,
//     ankles (our joints 16..21, 1, 2, 4, 5, 7, 8 = BlazePose landmarks 11..16, 23..28); the root is
//     the midpoint of the two hips in both prediction and truth.
//   MPJPE-RA: mean |(P_j − P_root) − (G_j − G_root)| (root-aligned).
//   MPJPE-DA: the paper's Section 4.3 depth alignment first — the prediction scaled along the camera
//     rays by z_root(G) / z_root(P) — then root-aligned. Systems without a camera-frame position
//     (world landmarks, hip-centred) are reported root-aligned.
//   PA-MPJPE: after the similarity (Procrustes, Umeyama) alignment of P onto G.
//   PVE: mean vertex error of the mesh, depth-aligned then root-aligned (same topology: mtc only).
//   accel: mean |a_P − a_G|, a_t = x_{t+1} − 2 x_t + x_{t−1}, root-aligned, mm/frame² (HMMR, VIBE),
//     over consecutive frame triples where the system found the person in all three.
//   hand PA-MPJPE: per hand the 21 points (wrist, 20 finger joints in MediaPipe's order), after
//     Procrustes (translation, rotation, scale).
//   2D: mean px distance of the projected joints to the truth over the joints inside the image and
//     not occluded; PCK@0.05: their fraction within 0.05 x the height of the truth's box.
//   expression: mean |E(σ_P) − E(σ_G)| over the face-region vertices (the expression displacement in
//     the model frame, independent of the pose), mm.
//   detection: frames with a person found / frames.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace mtc {
namespace e2e {

constexpr int kCommon = 12;
// (our joint, BlazePose landmark)
constexpr int kCommonJoints[kCommon][2] = {{16, 11}, {17, 12}, {18, 13}, {19, 14}, {20, 15}, {21, 16},
                                           {1, 23},  {2, 24},  {4, 25},  {5, 26},  {7, 27},  {8, 28}};
constexpr int kRootA = 6, kRootB = 7;  // rows of the two hips in kCommonJoints
constexpr double kPckFraction = 0.05;

// One system's output on one frame, over the common joints.
struct Pred {
  bool found = false;
  bool camera_frame = false;  // body is absolute in the camera frame (depth alignment possible)
  double body[kCommon][3] = {};
  bool has_uv = false;
  double uv[kCommon][2] = {};
  bool has_hand[2] = {false, false};
  double hand[2][21][3] = {};
  double expr_mm = -1;  // expression error, computed by the caller (-1: none)
  double pve_mm = -1;   // vertex error, computed by the caller (-1: none)
};

struct Truth {
  double body[kCommon][3];
  double uv[kCommon][2];
  int vis[kCommon];
  double hand[2][21][3];
  double box_h;
};

inline void root_of(const double (*X)[3], double r[3]) {
  for (int k = 0; k < 3; ++k) r[k] = 0.5 * (X[kRootA][k] + X[kRootB][k]);
}

// Mean distance after similarity alignment of P (n x 3) onto G (n x 3), same units as the input.
inline double procrustes_error(const double* P, const double* G, int n) {
  Eigen::Matrix<double, 3, Eigen::Dynamic> A(3, n), B(3, n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) A(k, i) = P[3 * i + k], B(k, i) = G[3 * i + k];
  const Eigen::Matrix4d T = Eigen::umeyama(A, B, true);
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * A.col(i) + T.topRightCorner<3, 1>();
    s += (q - B.col(i)).norm();
  }
  return s / n;
}

// Depth-alignment scale of the paper (Section 4.3): the prediction's root moved along its ray to
// the truth's depth.
inline double depth_scale(const Pred& p, const Truth& g) {
  if (!p.camera_frame) return 1.0;
  double rp[3], rg[3];
  root_of(p.body, rp);
  root_of(g.body, rg);
  return rp[2] > 1e-6 ? rg[2] / rp[2] : 1.0;
}

struct FrameScores {
  double mpjpe_ra = NAN, mpjpe_da = NAN, pa = NAN, pve = NAN, e2d = NAN, pck = NAN, hand_pa = NAN, expr = NAN;
  int n2d = 0, nhand = 0;
};

inline FrameScores score_frame(const Pred& p, const Truth& g) {
  FrameScores s;
  if (!p.found) return s;
  double rp[3], rg[3];
  root_of(p.body, rp);
  root_of(g.body, rg);
  const double sc = depth_scale(p, g);
  double ra = 0, da = 0;
  for (int j = 0; j < kCommon; ++j) {
    double d2 = 0, e2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double gg = g.body[j][k] - rg[k];
      d2 += std::pow(p.body[j][k] - rp[k] - gg, 2);
      e2 += std::pow(sc * (p.body[j][k] - rp[k]) - gg, 2);
    }
    ra += std::sqrt(d2), da += std::sqrt(e2);
  }
  s.mpjpe_ra = 1000 * ra / kCommon, s.mpjpe_da = 1000 * da / kCommon;
  s.pa = 1000 * procrustes_error(&p.body[0][0], &g.body[0][0], kCommon);
  if (p.pve_mm >= 0) s.pve = p.pve_mm;
  if (p.expr_mm >= 0) s.expr = p.expr_mm;
  if (p.has_uv) {
    double e = 0;
    int hit = 0;
    for (int j = 0; j < kCommon; ++j) {
      if (!g.vis[j]) continue;
      const double d = std::hypot(p.uv[j][0] - g.uv[j][0], p.uv[j][1] - g.uv[j][1]);
      e += d, hit += d < kPckFraction * g.box_h, ++s.n2d;
    }
    if (s.n2d) s.e2d = e / s.n2d, s.pck = double(hit) / s.n2d;
  }
  double hs = 0;
  for (int h = 0; h < 2; ++h)
    if (p.has_hand[h]) hs += 1000 * procrustes_error(&p.hand[h][0][0], &g.hand[h][0][0], 21), ++s.nhand;
  if (s.nhand) s.hand_pa = hs / s.nhand;
  return s;
}

// Acceleration error of one joint set over frames f-1, f, f+1 (all found), root-aligned, mm/frame².
inline double accel_error(const Pred* p3[3], const Truth* g3[3]) {
  double ap[kCommon][3] = {}, ag[kCommon][3] = {};
  const double w[3] = {1, -2, 1};
  for (int t = 0; t < 3; ++t) {
    double rp[3], rg[3];
    root_of(p3[t]->body, rp);
    root_of(g3[t]->body, rg);
    for (int j = 0; j < kCommon; ++j)
      for (int k = 0; k < 3; ++k) ap[j][k] += w[t] * (p3[t]->body[j][k] - rp[k]), ag[j][k] += w[t] * (g3[t]->body[j][k] - rg[k]);
  }
  double s = 0;
  for (int j = 0; j < kCommon; ++j) s += std::sqrt(std::pow(ap[j][0] - ag[j][0], 2) + std::pow(ap[j][1] - ag[j][1], 2) + std::pow(ap[j][2] - ag[j][2], 2));
  return 1000 * s / kCommon;
}

// Sums of the metrics over a group of frames.
struct Acc {
  static constexpr int kN = 9;  // mpjpe_da, mpjpe_ra, pa, pve, accel, hand_pa, e2d, pck, expr
  double sum[kN] = {};
  long n[kN] = {};
  long frames = 0, found = 0;
  void add(int m, double v) {
    if (std::isfinite(v)) sum[m] += v, ++n[m];
  }
  void add_frame(bool f, const FrameScores& s) {
    ++frames, found += f;
    if (!f) return;
    add(0, s.mpjpe_da), add(1, s.mpjpe_ra), add(2, s.pa), add(3, s.pve), add(5, s.hand_pa), add(6, s.e2d), add(7, s.pck),
        add(8, s.expr);
  }
  double mean(int m) const { return n[m] ? sum[m] / n[m] : NAN; }
  double det() const { return frames ? double(found) / frames : NAN; }
};
inline const char* const kMetricNames[Acc::kN] = {"mpjpe_da_mm", "mpjpe_ra_mm", "pa_mpjpe_mm", "pve_mm",  "accel_mm_f2",
                                                   "hand_pa_mm",  "err2d_px",    "pck05",       "expr_mm"};

}  // namespace e2e
}  // namespace mtc
