// tools/track_eval/cmu_retarget.h — CMU-named BVH clips onto the body model's 22 body joints, shared
// by tools/track_eval and tools/e2e (header-only; tools, not part of mtc).
//
// retarget(): every STEP-th frame of the clip, up to MAX_FRAMES, as ground-truth Ψ (θ for joints
// 0..21, t; φ = σ = 0 and fingers at rest). Global bone rotations go through the rest-pose bone
// alignment, as weights_tool/body_priors.cpp does for the pose prior. The subject's hip line of
// the clip's first frame is put on +x (facing a camera at the origin), then turned by YAW_DEG;
// the pelvis starts 3.4 m in front of that camera (camera frame: x right, y down, z forward,
// metres), and the linear drift of x and z over the clip is removed (a camera that pans with the
// subject).
#pragma once
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "body_assets.h"  // weights_tool: BVH reader
#include "core/rotation.h"
#include "core/status.h"
#include "model/body_model.h"

namespace mtc {
namespace cmu {

namespace M = mtc::model;

// ------------------------------------------------------------------ small 3x3 helpers
inline void transpose3(const double* A, double* T) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) T[3 * i + j] = A[3 * j + i];
}
// Minimal rotation taking unit direction a to unit direction b (Rodrigues of a × b).
inline void rot_between(const double* a0, const double* b0, double* R) {
  double a[3], b[3], na = 0, nb = 0;
  for (int k = 0; k < 3; ++k) na += a0[k] * a0[k], nb += b0[k] * b0[k];
  for (int k = 0; k < 3; ++k) a[k] = a0[k] / std::sqrt(na), b[k] = b0[k] / std::sqrt(nb);
  double c[3];
  cross(a, b, c);
  const double s = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  double w[3] = {0, 0, 0};
  if (s > 1e-12) {
    const double ang = std::atan2(s, d);
    for (int k = 0; k < 3; ++k) w[k] = c[k] / s * ang;
  }
  rodrigues(w, R, nullptr);
}


// ------------------------------------------------------------------ CMU -> model retarget
struct Motion {
  std::vector<M::Params> frames;  // ground truth Ψ per output frame
};

inline Status retarget(const wt::Bvh& b, const M::BodyModel& model, int step, int max_frames, double yaw_deg, Motion* out) {
  struct Map { int ours; const char* cmu; int our_child; const char* cmu_child; };
  // Same correspondences as weights_tool/body_priors.cpp's prior (head and toes: no child bone
  // here, they take the parent's alignment).
  const Map maps[] = {
      {M::kPelvis, "Hips", -1, nullptr},
      {M::kHipL, "LeftUpLeg", M::kKneeL, "LeftLeg"}, {M::kKneeL, "LeftLeg", M::kAnkleL, "LeftFoot"},
      {M::kAnkleL, "LeftFoot", M::kToeL, "LeftToeBase"}, {M::kToeL, "LeftToeBase", -2, nullptr},
      {M::kHipR, "RightUpLeg", M::kKneeR, "RightLeg"}, {M::kKneeR, "RightLeg", M::kAnkleR, "RightFoot"},
      {M::kAnkleR, "RightFoot", M::kToeR, "RightToeBase"}, {M::kToeR, "RightToeBase", -2, nullptr},
      {M::kSpine1, "LowerBack", M::kSpine2, "Spine"}, {M::kSpine2, "Spine", M::kSpine3, "Spine1"},
      {M::kSpine3, "Spine1", M::kNeck, "Neck1"}, {M::kNeck, "Neck1", M::kHead, "Head"}, {M::kHead, "Head", -2, nullptr},
      {M::kCollarL, "LeftShoulder", M::kShoulderL, "LeftArm"}, {M::kShoulderL, "LeftArm", M::kElbowL, "LeftForeArm"},
      {M::kElbowL, "LeftForeArm", M::kWristL, "LeftHand"}, {M::kWristL, "LeftHand", -2, nullptr},
      {M::kCollarR, "RightShoulder", M::kShoulderR, "RightArm"}, {M::kShoulderR, "RightArm", M::kElbowR, "RightForeArm"},
      {M::kElbowR, "RightForeArm", M::kWristR, "RightHand"}, {M::kWristR, "RightHand", -2, nullptr},
  };
  auto find = [&](const char* name) {
    for (size_t i = 0; i < b.joints.size(); ++i)
      if (b.joints[i].name == name) return int(i);
    return -1;
  };
  int cj[22];
  double D[22][9];
  wt::Bvh rest = b;
  rest.values.assign(b.num_channels, 0.0);
  rest.num_frames = 1;
  std::vector<double> r0, p0, rg, pg;
  wt::bvh_pose(rest, 0, &r0, &p0);
  const double* J = model.rest_joints();
  for (const Map& mp : maps) {
    cj[mp.ours] = find(mp.cmu);
    if (cj[mp.ours] < 0) return Status::Error(std::string("bvh: no joint ") + mp.cmu);
    const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    std::memcpy(D[mp.ours], I, sizeof I);
    if (mp.our_child == -2) {
      std::memcpy(D[mp.ours], D[M::kJointParents[mp.ours]], sizeof I);
    } else if (mp.cmu_child) {
      const int cc = find(mp.cmu_child);
      if (cc < 0) return Status::Error(std::string("bvh: no joint ") + mp.cmu_child);
      double cd[3], od[3];
      for (int k = 0; k < 3; ++k) cd[k] = p0[3 * cc + k] - p0[3 * cj[mp.ours] + k];
      for (int k = 0; k < 3; ++k) od[k] = J[3 * mp.our_child + k] - J[3 * mp.ours + k];
      rot_between(od, cd, D[mp.ours]);
    }
  }
  // Scale BVH units to metres by the thigh length; heading of frame 0 removed (faces the camera).
  const int lu = find("LeftUpLeg"), ll = find("LeftLeg");
  double cmu_thigh = 0, our_thigh = 0;
  for (int k = 0; k < 3; ++k) {
    cmu_thigh += std::pow(p0[3 * ll + k] - p0[3 * lu + k], 2);
    our_thigh += std::pow(J[3 * M::kKneeL + k] - J[3 * M::kHipL + k], 2);
  }
  const double scale = std::sqrt(our_thigh / cmu_thigh);
  wt::bvh_pose(b, 0, &rg, &pg);
  const double* H0 = &rg[9 * cj[0]];
  (void)H0;
  // heading: the hip line (left minus right hip) of frame 0 onto +x, so the subject faces the
  // camera (model +z), then turned by YAW_DEG for a three-quarter view
  const int lh = find("LeftUpLeg"), rh = find("RightUpLeg");
  const double hx = pg[3 * lh] - pg[3 * rh], hz = pg[3 * lh + 2] - pg[3 * rh + 2];
  const double wy[3] = {0, std::atan2(hz, hx) + yaw_deg * M_PI / 180, 0};
  double Y[9];
  rodrigues(wy, Y, nullptr);
  double p_first[3] = {pg[3 * cj[0]], pg[3 * cj[0] + 1], pg[3 * cj[0] + 2]};
  out->frames.clear();
  for (int f = 0; f < b.num_frames && int(out->frames.size()) < max_frames; f += step) {
    wt::bvh_pose(b, f, &rg, &pg);
    double G[22][9];
    for (int j = 0; j < 22; ++j) mat_mul(&rg[9 * cj[j]], D[j], G[j]);
    M::Params p;
    double R0[9], Gt[9], Rl[9];
    mat_mul(Y, G[0], R0);
    log_rotation(R0, p.theta[0]);
    for (int j = 1; j < 22; ++j) {
      transpose3(G[M::kJointParents[j]], Gt);
      mat_mul(Gt, G[j], Rl);
      log_rotation(Rl, p.theta[j]);
    }
    // root path (model frame y up, then camera axes x, −y, −z), 3.4 m in front of the camera
    double d[3], dm[3];
    for (int k = 0; k < 3; ++k) d[k] = scale * (pg[3 * cj[0] + k] - p_first[k]);
    mat_vec(Y, d, dm);
    p.t[0] = dm[0];
    p.t[1] = 0.1 - dm[1];
    p.t[2] = 3.4 - dm[2];
    out->frames.push_back(p);
  }
  if (out->frames.size() < 3) return Status::Error("bvh: fewer than 3 frames");
  // A camera that pans with the subject: remove the linear drift of x and z so the body stays framed.
  const size_t N = out->frames.size();
  for (int k : {0, 2}) {
    const double a = out->frames[0].t[k], e = out->frames[N - 1].t[k];
    const double base = k == 2 ? 3.4 : 0.0;
    for (size_t i = 0; i < N; ++i) out->frames[i].t[k] -= (a + (e - a) * double(i) / double(N - 1)) - base;
  }
  return Status::Ok();
}


}  // namespace cmu
}  // namespace mtc
