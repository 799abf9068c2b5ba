// fit/skeleton.cpp — see skeleton.h. Bone offsets are round numbers for an adult of about
// 1.7 m (they are a fixture, not anthropometry); hands follow a 19 cm hand.
#include "fit/skeleton.h"

#include <cmath>
#include <cstring>

#include "core/rotation.h"

namespace mtc {
namespace fit {

namespace {
// Shape modes: 0 overall, 1 legs, 2 arms, 3 torso, 4 shoulder width, 5 hip width, 6 palm,
// 7 head/neck, 8 fingers, 9 feet. Per-unit relative change of the bones in that group.
enum Grp { gTorso, gHipW, gLeg, gFoot, gNeck, gShoulderW, gArm, gPalm, gFinger };
constexpr double kModeSize[kSkNumShape] = {0.05, 0.04, 0.04, 0.04, 0.06, 0.06, 0.05, 0.05, 0.05, 0.05};
int mode_of(Grp g) {
  switch (g) {
    case gLeg: return 1;
    case gArm: return 2;
    case gTorso: return 3;
    case gShoulderW: return 4;
    case gHipW: return 5;
    case gPalm: return 6;
    case gNeck: return 7;
    case gFinger: return 8;
    case gFoot: return 9;
  }
  return 0;
}
void norm3(double v[3]) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int i = 0; i < 3; ++i) v[i] /= n;
}
}  // namespace

SkeletonSource::SkeletonSource() {
  std::memset(off_, 0, sizeof off_);
  std::memset(scale_, 0, sizeof scale_);
  Grp grp[kSkNumJoints];
  int8_t stage[kSkNumJoints];
  auto body = [&](int j, int p, double x, double y, double z, Grp g, int st) {
    parent_[j] = p;
    off_[j][0] = x; off_[j][1] = y; off_[j][2] = z;
    grp[j] = g;
    stage[j] = int8_t(st);
  };
  auto pair = [&](int jl, int pl, double x, double y, double z, Grp g, int st) {
    body(jl, pl, x, y, z, g, st);
    body(jl + 1, pl < 0 ? -1 : (pl == 0 ? 0 : pl + 1), -x, y, z, g, st);
  };
  body(0, -1, 0, 0.95, 0, gTorso, 0);
  pair(1, 0, 0.09, -0.07, 0, gHipW, 1);
  body(3, 0, 0, 0.10, -0.01, gTorso, 0);
  pair(4, 1, 0, -0.42, 0.01, gLeg, 1);
  body(6, 3, 0, 0.12, 0, gTorso, 0);
  pair(7, 4, 0, -0.41, -0.03, gLeg, 1);
  body(9, 6, 0, 0.12, 0.01, gTorso, 0);
  pair(10, 7, 0, -0.06, 0.13, gFoot, -1);  // toes: leaves, θ moves nothing
  body(12, 9, 0, 0.16, -0.01, gNeck, 1);
  // collars: parent spine3 for both sides (pair() would give the right one parent 10)
  body(13, 9, 0.03, 0.11, 0, gShoulderW, 1);
  body(14, 9, -0.03, 0.11, 0, gShoulderW, 1);
  body(15, 12, 0, 0.10, 0.02, gNeck, 1);
  pair(16, 13, 0.14, 0.02, -0.01, gShoulderW, 1);
  pair(18, 16, 0.19, -0.19, 0, gArm, 1);
  pair(20, 18, 0.18, -0.17, 0.02, gArm, 1);
  // Hands: fingers in the wrist's rest frame spanned by u (forearm direction), w (forward).
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1 : -1;
    double u[3] = {sx * 0.18, -0.17, 0.02};
    norm3(u);
    double w[3] = {0, 0, 1};
    const double uw = u[2];
    for (int i = 0; i < 3; ++i) w[i] -= uw * u[i];
    norm3(w);
    double nrm[3];
    cross(u, w, nrm);
    if (side == 1) for (double& v : nrm) v = -v;
    // base offsets (along u, w, n) and segment lengths per finger
    const double base[5][3] = {{0.025, 0.025, 0.006}, {0.090, 0.025, 0}, {0.095, 0.003, 0},
                               {0.088, -0.017, 0}, {0.078, -0.035, 0}};
    const double len[5][3] = {{0.035, 0.032, 0.028}, {0.043, 0.025, 0.022}, {0.047, 0.030, 0.024},
                              {0.044, 0.028, 0.023}, {0.034, 0.021, 0.020}};
    const int wrist = 20 + side, first = 22 + 20 * side;
    for (int f = 0; f < 5; ++f) {
      double dir[3];
      for (int i = 0; i < 3; ++i) dir[i] = u[i] + (f == 0 ? 0.9 * w[i] : 0.0);
      norm3(dir);
      const int j0 = first + 4 * f;
      double o[3];
      for (int i = 0; i < 3; ++i) o[i] = base[f][0] * u[i] + base[f][1] * w[i] + base[f][2] * nrm[i];
      body(j0, wrist, o[0], o[1], o[2], gPalm, 2);
      for (int k = 1; k < 4; ++k)
        body(j0 + k, j0 + k - 1, len[f][k - 1] * dir[0], len[f][k - 1] * dir[1],
             len[f][k - 1] * dir[2], gFinger, k < 3 ? 2 : -1);
    }
  }
  for (int j = 0; j < kSkNumJoints; ++j) {
    scale_[j][0] = kModeSize[0];
    if (j > 0) scale_[j][mode_of(grp[j])] += kModeSize[mode_of(grp[j])];
  }
  for (int j = 0; j < kSkNumJoints; ++j) {  // ancestors incl. self, root last
    int n = 0;
    for (int a = j; a >= 0; a = parent_[a]) anc_[j][n++] = a;
    nanc_[j] = n;
  }

  // Layout.
  Layout& L = layout_;
  L.num_joints = kSkNumJoints;
  L.num_shape = kSkNumShape;
  L.num_expr = 0;
  for (int j = 0; j < kSkNumJoints; ++j) {
    L.joint_stage[j] = stage[j];
    L.joint_is_hand[j] = j < 22 ? 0 : (j < 42 ? 1 : 2);
  }
  L.num_keypoints = kSkNumKp;
  auto kp = [&](int id, int joint, double x, double y, double z, Group g) {
    kp_[id].n = 1;
    kp_[id].t[0] = KpTerm{joint, {x, y, z}, 1.0};
    L.kp_group[id] = g;
  };
  const Group T = Group::kTorso, Li = Group::kLimb;
  kp(kSkNose, 15, 0, 0.02, 0.10, Li);
  kp(kSkEyeL, 15, 0.035, 0.05, 0.085, Li);
  kp(kSkEyeR, 15, -0.035, 0.05, 0.085, Li);
  kp(kSkEarL, 15, 0.075, 0.02, 0, Li);
  kp(kSkEarR, 15, -0.075, 0.02, 0, Li);
  kp(kSkMouthL, 15, 0.025, -0.035, 0.09, Li);
  kp(kSkMouthR, 15, -0.025, -0.035, 0.09, Li);
  kp(kSkShoulderL, 16, 0, 0, 0, T);
  kp(kSkShoulderR, 17, 0, 0, 0, T);
  kp(kSkElbowL, 18, 0, 0, 0, Li);
  kp(kSkElbowR, 19, 0, 0, 0, Li);
  kp(kSkWristL, 20, 0, 0, 0, Li);
  kp(kSkWristR, 21, 0, 0, 0, Li);
  kp(kSkHipL, 1, 0, 0, 0, T);
  kp(kSkHipR, 2, 0, 0, 0, T);
  kp(kSkKneeL, 4, 0, 0, 0, Li);
  kp(kSkKneeR, 5, 0, 0, 0, Li);
  kp(kSkAnkleL, 7, 0, 0, 0, Li);
  kp(kSkAnkleR, 8, 0, 0, 0, Li);
  kp(kSkHeelL, 7, 0, -0.05, -0.05, Group::kFoot);
  kp(kSkHeelR, 8, 0, -0.05, -0.05, Group::kFoot);
  kp(kSkToeL, 10, 0, 0, 0, Group::kFoot);
  kp(kSkToeR, 11, 0, 0, 0, Group::kFoot);
  kp_[kSkMidHip] = KpDef{2, {KpTerm{1, {0, 0, 0}, 0.5}, KpTerm{2, {0, 0, 0}, 0.5}}};
  L.kp_group[kSkMidHip] = T;
  kp_[kSkMidShoulder] = KpDef{2, {KpTerm{16, {0, 0, 0}, 0.5}, KpTerm{17, {0, 0, 0}, 0.5}}};
  L.kp_group[kSkMidShoulder] = T;
  for (int side = 0; side < 2; ++side) {
    const int k0 = side == 0 ? kSkHandL : kSkHandR;
    const Group g = side == 0 ? Group::kHandL : Group::kHandR;
    kp(k0, 20 + side, 0, 0, 0, g);
    for (int i = 0; i < 20; ++i) kp(k0 + 1 + i, 22 + 20 * side + i, 0, 0, 0, g);
  }
  const double face[6][3] = {{0.02, 0.075, 0.095}, {0.055, 0.07, 0.08}, {0.018, 0.05, 0.09},
                             {0.05, 0.05, 0.08}, {0.0, 0.015, 0.115}, {0.0, -0.025, 0.10}};
  for (int i = 0; i < 4; ++i) {
    kp(kSkFace + 2 * i, 15, face[i][0], face[i][1], face[i][2], Group::kFace);
    kp(kSkFace + 2 * i + 1, 15, -face[i][0], face[i][1], face[i][2], Group::kFace);
  }
  kp(kSkFace + 8, 15, 0, 0.015, 0.115, Group::kFace);
  kp(kSkFace + 9, 15, 0, -0.005, 0.105, Group::kFace);
  kp(kSkFace + 10, 15, 0, -0.025, 0.10, Group::kFace);
  kp(kSkFace + 11, 15, 0, -0.045, 0.095, Group::kFace);

  auto part = [&](int a, int b, Group g) { L.parts[L.num_parts++] = PartDef{a, b, g}; };
  part(kSkMidShoulder, kSkMidHip, T);  // part 0: torso, "down" in upper-body mode
  part(kSkHipR, kSkHipL, T);
  part(kSkShoulderR, kSkShoulderL, T);
  part(kSkHipL, kSkKneeL, Li);         // parts 3..6: legs, "down" in upper-body mode
  part(kSkKneeL, kSkAnkleL, Li);
  part(kSkHipR, kSkKneeR, Li);
  part(kSkKneeR, kSkAnkleR, Li);
  part(kSkShoulderL, kSkElbowL, Li);
  part(kSkElbowL, kSkWristL, Li);
  part(kSkShoulderR, kSkElbowR, Li);
  part(kSkElbowR, kSkWristR, Li);
  part(kSkMidShoulder, kSkNose, Li);
  for (int side = 0; side < 2; ++side) {
    const int k0 = side == 0 ? kSkHandL : kSkHandR;
    const Group g = side == 0 ? Group::kHandL : Group::kHandR;
    for (int f = 0; f < 5; ++f) {
      part(k0, k0 + 1 + 4 * f, g);
      for (int k = 0; k < 3; ++k) part(k0 + 1 + 4 * f + k, k0 + 2 + 4 * f + k, g);
    }
  }
  // Feet: ankle -> toe orientations (stage 1 measures them, measure's "left_foot"/"right_foot");
  // the paper fits the feet from 2D only (Eq. 3.8), which leaves each foot a depth flip.
  part(kSkAnkleL, kSkToeL, Group::kFoot);
  part(kSkAnkleR, kSkToeR, Group::kFoot);
  L.kp_shoulder[0] = kSkShoulderL;
  L.kp_shoulder[1] = kSkShoulderR;
  L.kp_hip[0] = kSkHipL;
  L.kp_hip[1] = kSkHipR;
  {
    const int body_of[25] = {0, 2, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28,
                             29, 30, 31, 32, 34 /* mid-hip */, 33 /* mid-shoulder */};
    // Face points (skeleton order, the subject's left first): brow inner/outer, eye inner/outer,
    // nose tip, nose base, upper lip top, lower lip bottom (MediaPipe face-mesh rows).
    const int face_of[12] = {336, 107, 300, 70, 362, 133, 263, 33, 1, 2, 0, 17};
    for (int k = 0; k < kSkNumKp; ++k) {
      if (k < 25) { L.meas_kind[k] = 0; L.meas_side[k] = 0; L.meas_row[k] = int16_t(body_of[k]); }
      else if (k < kSkFace) {
        L.meas_kind[k] = 1;
        L.meas_side[k] = k < kSkHandR ? 0 : 1;
        L.meas_row[k] = int16_t(k - (k < kSkHandR ? kSkHandL : kSkHandR));
      } else { L.meas_kind[k] = 2; L.meas_side[k] = 0; L.meas_row[k] = int16_t(face_of[k - kSkFace]); }
    }
  }
  for (int side = 0; side < 2; ++side) {
    L.hand_wrist_joint[side] = 20 + side;
    L.hand_wrist_kp[side] = side == 0 ? kSkHandL : kSkHandR;
  }
  L.num_down_parts = 5;
  for (int i = 0; i < 5; ++i) L.down_parts[i] = i == 0 ? 0 : 2 + i;

  // Priors: independent Gaussians, mean 0 (the rest A-pose), sd per dof. Knees and elbows
  // bend more than they twist; fingers flex about their first rest axis more than they spread.
  for (int d = 0; d < 3 * kSkNumJoints; ++d) {
    const int j = d / 3;
    sd_[d] = j < 22 ? 0.35 : 0.25;
    mean_[d] = 0;
  }
  for (int j : {4, 5}) sd_[3 * j] = 0.7;    // knee flexion about x
  for (int j : {18, 19}) sd_[3 * j + 1] = 0.7;  // elbow
  std::memset(A_body_, 0, sizeof A_body_);
  for (int i = 0; i < 63; ++i) A_body_[64 * i] = 1.0 / sd_[3 + i];
  for (int s = 0; s < 2; ++s) {
    std::memset(A_hand_[s], 0, sizeof A_hand_[s]);
    for (int i = 0; i < 60; ++i) A_hand_[s][61 * i] = 1.0 / sd_[66 + 60 * s + i];
  }
}

PriorDef SkeletonSource::body_prior() const { return PriorDef{3, 63, mean_ + 3, A_body_}; }
PriorDef SkeletonSource::hand_prior(int side) const {
  return PriorDef{66 + 60 * side, 60, mean_ + 66 + 60 * side, A_hand_[side]};
}

void SkeletonSource::forward(const double* psi, bool jac) {
  const Layout& L = layout_;
  const double* phi = psi + L.col_phi(0);
  const double* t = psi + L.col_t();
  static const double C[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  for (int j = 0; j < kSkNumJoints; ++j) {
    double R[9], Jl[9];
    rodrigues(psi + 3 * j, R, jac ? Jl : nullptr);
    double gj = 1;
    for (int k = 0; k < kSkNumShape; ++k) gj += scale_[j][k] * phi[k];
    g_[j] = gj;
    const int p = parent_[j];
    const double* Rp = p < 0 ? C : Rg_[p];
    mat_mul(Rp, R, Rg_[j]);
    if (p < 0) {
      for (int i = 0; i < 3; ++i) T_[j][i] = t[i];
    } else {
      double o[3] = {off_[j][0] * gj, off_[j][1] * gj, off_[j][2] * gj}, ro[3];
      mat_vec(Rp, o, ro);
      for (int i = 0; i < 3; ++i) T_[j][i] = T_[p][i] + ro[i];
    }
    if (!jac) continue;
    for (int c = 0; c < 3; ++c) {  // ω_{j,c} = Rg_p Jl e_c
      const double e[3] = {Jl[c], Jl[3 + c], Jl[6 + c]};
      mat_vec(Rp, e, om_[j][c]);
    }
    if (p < 0) {
      std::memset(dT_[j], 0, sizeof dT_[j]);
    } else {
      double ro[3];
      mat_vec(Rp, off_[j], ro);
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < kSkNumShape; ++k) dT_[j][i][k] = dT_[p][i][k] + ro[i] * scale_[j][k];
    }
  }
}

void SkeletonSource::keypoints(const double* psi, const int* ids, int n, double* out, double* jac) {
  forward(psi, jac != nullptr);
  const int P = layout_.num_params();
  if (jac) std::memset(jac, 0, sizeof(double) * size_t(3 * n) * size_t(P));
  for (int q = 0; q < n; ++q) {
    double* o = out + 3 * q;
    o[0] = o[1] = o[2] = 0;
    const int id = ids[q];
    if (id < 0 || id >= kSkNumKp) continue;
    const KpDef& kd = kp_[id];
    for (int ti = 0; ti < kd.n; ++ti) {
      const KpTerm& tm = kd.t[ti];
      const int j = tm.joint;
      double y[3] = {tm.y[0] * g_[j], tm.y[1] * g_[j], tm.y[2] * g_[j]}, ry[3], X[3];
      mat_vec(Rg_[j], y, ry);
      for (int i = 0; i < 3; ++i) {
        X[i] = T_[j][i] + ry[i];
        o[i] += tm.w * X[i];
      }
      if (!jac) continue;
      double* J0 = jac + int64_t(3 * q) * P;
      for (int ai = 0; ai < nanc_[j]; ++ai) {
        const int a = anc_[j][ai];
        const double d[3] = {X[0] - T_[a][0], X[1] - T_[a][1], X[2] - T_[a][2]};
        for (int c = 0; c < 3; ++c) {
          double v[3];
          cross(om_[a][c], d, v);
          for (int i = 0; i < 3; ++i) J0[int64_t(i) * P + 3 * a + c] += tm.w * v[i];
        }
      }
      double ryk[3];
      mat_vec(Rg_[j], tm.y, ryk);
      for (int i = 0; i < 3; ++i) {
        for (int k = 0; k < kSkNumShape; ++k)
          J0[int64_t(i) * P + layout_.col_phi(k)] += tm.w * (dT_[j][i][k] + ryk[i] * scale_[j][k]);
        J0[int64_t(i) * P + layout_.col_t() + i] += tm.w;
      }
    }
  }
}

void SkeletonSource::joint_rotation(const double* psi, int j, double R[9]) {
  forward(psi, false);
  std::memcpy(R, Rg_[j], sizeof(double) * 9);
}

void SkeletonSource::joints(const double* psi, double* out) {
  forward(psi, false);
  for (int j = 0; j < kSkNumJoints; ++j)
    for (int i = 0; i < 3; ++i) out[3 * j + i] = T_[j][i];
}

}  // namespace fit
}  // namespace mtc
