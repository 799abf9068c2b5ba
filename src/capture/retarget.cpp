// capture/retarget.cpp — see retarget.h.
#include "capture/retarget.h"

#include <cmath>
#include <cstdio>

#include "model/body_model.h"

namespace mtc {
namespace capture {
namespace {

constexpr int kJ = model::kNumJoints;

const char* const kMixamoBody[model::kNumBodyJoints] = {
    "Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1", "LeftFoot",
    "RightFoot", "Spine2", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder", "RightShoulder", "Head",
    "LeftArm", "RightArm", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand"};
const char* const kUnityBody[model::kNumBodyJoints] = {
    "Hips", "LeftUpperLeg", "RightUpperLeg", "Spine", "LeftLowerLeg", "RightLowerLeg", "Chest", "LeftFoot",
    "RightFoot", "UpperChest", "LeftToes", "RightToes", "Neck", "LeftShoulder", "RightShoulder", "Head",
    "LeftUpperArm", "RightUpperArm", "LeftLowerArm", "RightLowerArm", "LeftHand", "RightHand"};
const char* const kMixamoFinger[5] = {"Thumb", "Index", "Middle", "Ring", "Pinky"};
const char* const kUnityFinger[5] = {"Thumb", "Index", "Middle", "Ring", "Little"};
const char* const kUnityPhalanx[4] = {"Proximal", "Intermediate", "Distal", "Tip"};

struct NameTable {
  char mixamo[kJ][32], unity[kJ][32];
  NameTable() {
    for (int j = 0; j < kJ; ++j) {
      if (j < model::kNumBodyJoints) {
        std::snprintf(mixamo[j], sizeof mixamo[j], "%s", kMixamoBody[j]);
        std::snprintf(unity[j], sizeof unity[j], "%s", kUnityBody[j]);
        continue;
      }
      const bool left = j < model::kHandR;
      const int k = (j - (left ? model::kHandL : model::kHandR));
      const int finger = k / 4, phalanx = k % 4;
      const char* side = left ? "Left" : "Right";
      std::snprintf(mixamo[j], sizeof mixamo[j], "%sHand%s%d", side, kMixamoFinger[finger], phalanx + 1);
      std::snprintf(unity[j], sizeof unity[j], "%s%s%s", side, kUnityFinger[finger], kUnityPhalanx[phalanx]);
    }
  }
};
const NameTable& names() {
  static const NameTable t;
  return t;
}

// Rotation (row-major) taking unit A to unit B by the shortest arc.
void shortest_arc(const double a[3], const double b[3], double R[9]) {
  const double v[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  if (c < -0.999999) {  // opposite: half a turn about any axis perpendicular to a
    double p[3] = {0, 0, 0};
    p[std::fabs(a[0]) < 0.6 ? 0 : 1] = 1;
    const double d = p[0] * a[0] + p[1] * a[1] + p[2] * a[2];
    double n = 0;
    for (int k = 0; k < 3; ++k) p[k] -= d * a[k], n += p[k] * p[k];
    n = std::sqrt(n);
    for (int k = 0; k < 3; ++k) p[k] /= n;
    for (int r = 0; r < 3; ++r)
      for (int s = 0; s < 3; ++s) R[3 * r + s] = 2 * p[r] * p[s] - (r == s ? 1 : 0);
    return;
  }
  const double K[9] = {0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0};
  const double f = 1 / (1 + c);
  for (int r = 0; r < 3; ++r)
    for (int s = 0; s < 3; ++s) {
      double k2 = 0;
      for (int q = 0; q < 3; ++q) k2 += K[3 * r + q] * K[3 * q + s];
      R[3 * r + s] = (r == s ? 1 : 0) + K[3 * r + s] + f * k2;
    }
}

void mul(const double* A, const double* B, double* C) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

}  // namespace

bool parse_skeleton_names(const std::string& name, SkeletonNames* out) {
  if (name == "mtc") *out = SkeletonNames::kMtc;
  else if (name == "mixamo") *out = SkeletonNames::kMixamo;
  else if (name == "unity") *out = SkeletonNames::kUnity;
  else return false;
  return true;
}

const char* joint_name(SkeletonNames scheme, int j) {
  if (j < 0 || j >= kJ) return "?";
  switch (scheme) {
    case SkeletonNames::kMixamo: return names().mixamo[j];
    case SkeletonNames::kUnity: return names().unity[j];
    default: return model::kJointNames[j];
  }
}

bool is_fingertip(int j) { return j >= model::kHandL && j < kJ && (j - model::kHandL) % 4 == 3; }

void tpose_rest(const io::SkeletonDesc& skel, const double down[3], std::vector<double>* B) {
  B->assign(size_t(kJ) * 9, 0.0);
  for (int j = 0; j < kJ; ++j) (*B)[9 * size_t(j)] = (*B)[9 * size_t(j) + 4] = (*B)[9 * size_t(j) + 8] = 1;
  // side: the person's left is +x in both camera and model axes
  auto aim = [&](int j, int child, const double target[3]) {
    double a[3];
    double n = 0;
    for (int k = 0; k < 3; ++k) a[k] = skel.offsets[3 * size_t(child) + size_t(k)], n += a[k] * a[k];
    n = std::sqrt(n);
    if (!(n > 1e-9)) return;
    for (int k = 0; k < 3; ++k) a[k] /= n;
    shortest_arc(a, target, &(*B)[9 * size_t(j)]);
  };
  auto copy = [&](int dst, int src) {
    for (int k = 0; k < 9; ++k) (*B)[9 * size_t(dst) + size_t(k)] = (*B)[9 * size_t(src) + size_t(k)];
  };
  for (int side = 0; side < 2; ++side) {
    const double out[3] = {side == 0 ? 1.0 : -1.0, 0, 0};
    const int sh = side == 0 ? model::kShoulderL : model::kShoulderR;
    const int el = side == 0 ? model::kElbowL : model::kElbowR;
    const int wr = side == 0 ? model::kWristL : model::kWristR;
    const int hand = side == 0 ? model::kHandL : model::kHandR;
    aim(sh, el, out);
    aim(el, wr, out);
    aim(wr, hand + 4 * model::kMiddle, out);  // wrist -> middle finger base
    for (int k = 0; k < model::kJointsPerHand; ++k) copy(hand + k, wr);
    const int hip = side == 0 ? model::kHipL : model::kHipR;
    const int knee = side == 0 ? model::kKneeL : model::kKneeR;
    const int ankle = side == 0 ? model::kAnkleL : model::kAnkleR;
    const int toe = side == 0 ? model::kToeL : model::kToeR;
    aim(hip, knee, down);
    aim(knee, ankle, down);
    copy(ankle, knee);
    copy(toe, knee);
  }
}

void tpose_offsets(const io::SkeletonDesc& skel, const std::vector<double>& B, io::SkeletonDesc* out) {
  *out = skel;
  for (int j = 1; j < skel.joint_count(); ++j) {
    const double* Bp = &B[9 * size_t(skel.parents[size_t(j)])];
    const float* o = &skel.offsets[3 * size_t(j)];
    for (int r = 0; r < 3; ++r)
      out->offsets[3 * size_t(j) + size_t(r)] = float(Bp[3 * r] * o[0] + Bp[3 * r + 1] * o[1] + Bp[3 * r + 2] * o[2]);
  }
}

void tpose_motion(const io::SkeletonDesc& skel, const std::vector<double>& B, io::MotionFrames* motion) {
  const int J = skel.joint_count();
  for (int f = 0; f < motion->frame_count; ++f)
    for (int j = 0; j < J; ++j) {
      float* Rf = &motion->rotations[(size_t(f) * size_t(J) + size_t(j)) * 9];
      double R[9], BT[9], T[9], O[9];
      for (int k = 0; k < 9; ++k) R[k] = Rf[k];
      const double* Bj = &B[9 * size_t(j)];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) BT[3 * r + c] = Bj[3 * c + r];
      mul(R, BT, T);
      if (j > 0) {
        mul(&B[9 * size_t(skel.parents[size_t(j)])], T, O);
      } else {
        for (int k = 0; k < 9; ++k) O[k] = T[k];
      }
      for (int k = 0; k < 9; ++k) Rf[k] = float(O[k]);
    }
}

}  // namespace capture
}  // namespace mtc
