// weights_tool/body_keypoints.cpp — build-body step 6: the 543 measurement keypoints (App. C.2)
// as fixed combinations of posed joints and vertices: BlazePose 33 from joints, face landmarks and
// foot vertices, the hands from their joints, the 468 face landmarks from their barycentric points.
#include <algorithm>

#include "body_builder.h"

namespace wt {
namespace body {

BodyBuilder::KP BodyBuilder::lmk(int k) const {
  KP r;
  for (int a = 0; a < 3; ++a) r.verts.push_back({lm_tri[k][a], lm_bary[k][a]});
  return r;
}

BodyBuilder::KP BodyBuilder::avg(std::initializer_list<KP> list) const {
  KP r;
  const double n = double(list.size());
  for (const KP& k : list) {
    for (auto e : k.joints) r.joints.push_back({e.first, e.second / n});
    for (auto e : k.verts) r.verts.push_back({e.first, e.second / n});
  }
  return r;
}

BodyBuilder::KP BodyBuilder::joint(int j) {
  KP r;
  r.joints.push_back({j, 1.0});
  return r;
}

void BodyBuilder::build_keypoints() {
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

}  // namespace body
}  // namespace wt
