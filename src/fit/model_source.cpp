// fit/model_source.cpp — see model_source.h.
#include "fit/model_source.h"

#include <algorithm>
#include <cstring>

namespace mtc {
namespace fit {

// Face-mesh rows of the face term (person's right / left as MediaPipe numbers them).
const int ModelSource::kFaceRows[ModelSource::kNumFace] = {
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300,                // brows, upper line
    168, 6, 197, 195, 5, 98, 97, 2, 326, 327,                     // nose bridge, base
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380,    // eyes, 6 per eye
    61, 40, 37, 0, 267, 270, 291, 321, 314, 17, 84, 91,           // outer lip
    78, 81, 13, 311, 308, 402, 14, 178,                           // inner lip
};

Status ModelSource::init(const model::BodyModel* model) {
  m_ = model;
  MTC_TRY(ev_.init(model));
  Layout& L = layout_;
  L = Layout();
  L.num_joints = model::kNumJoints;
  L.num_shape = model->num_shape();
  L.num_expr = model->num_expr();
  L.num_expr_fit = std::min(kExprFit, L.num_expr);
  if (L.num_params() != model->num_params() || L.num_params() > kMaxParams)
    return Status::Errorf("%s: model has %d parameters, the fitter plans for at most %d",
                          model->label().c_str(), model->num_params(), kMaxParams);
  // Joint stages (Section 3.3.2): root + spine first, limbs and head next, hands and toes last;
  // fingertip joints (leaves) move nothing.
  for (int j = 0; j < model::kNumJoints; ++j) {
    int st = 1;
    if (j == model::kPelvis || j == model::kSpine1 || j == model::kSpine2 || j == model::kSpine3) st = 0;
    if (j == model::kToeL || j == model::kToeR) st = 2;
    if (j >= model::kHandL) st = ((j - model::kHandL) % 4 == 3) ? -1 : 2;
    L.joint_stage[j] = int8_t(st);
    L.joint_is_hand[j] = j < model::kHandL ? 0 : (j < model::kHandR ? 1 : 2);
  }
  L.num_keypoints = kNumKp;
  const Group T = Group::kTorso, Li = Group::kLimb;
  for (int k = 0; k < 33; ++k) {
    model_id_[k] = k;
    L.kp_group[k] = Li;
    L.meas_kind[k] = 0;
    L.meas_side[k] = 0;
    L.meas_row[k] = int16_t(k);
  }
  for (int k : {model::kLeftShoulder, model::kRightShoulder, model::kLeftHip, model::kRightHip})
    L.kp_group[k] = T;
  for (int k : {model::kLeftEyeInner, model::kLeftEye, model::kLeftEyeOuter, model::kRightEyeInner,
                model::kRightEye, model::kRightEyeOuter, model::kMouthLeft, model::kMouthRight})
    L.kp_face_duplicate[k] = true;
  for (int k : {model::kLeftHeel, model::kRightHeel, model::kLeftFootIndex, model::kRightFootIndex})
    L.kp_group[k] = Group::kFoot;
  mid_[0][0] = model::kLeftShoulder; mid_[0][1] = model::kRightShoulder;
  mid_[1][0] = model::kLeftHip; mid_[1][1] = model::kRightHip;
  for (int k : {33, 34}) {
    model_id_[k] = -1;
    L.kp_group[k] = T;
    L.meas_kind[k] = 0;
    L.meas_side[k] = 0;
    L.meas_row[k] = int16_t(k);  // measure::kMidShoulder = 33, kMidHip = 34
  }
  for (int s = 0; s < 2; ++s)
    for (int r = 0; r < 21; ++r) {
      const int k = (s == 0 ? kHandL : kHandR) + r;
      model_id_[k] = model::hand_kp(model::Side(s)) + r;
      L.kp_group[k] = s == 0 ? Group::kHandL : Group::kHandR;
      L.meas_kind[k] = 1;
      L.meas_side[k] = int8_t(s);
      L.meas_row[k] = int16_t(r);
    }
  // Eq. 3.9 / App. C.2: the face landmarks of the mouth, eyes, nose and brows, no contour
  // (MediaPipe face-mesh rows; the paper uses 41 of OpenPose's 70 in the same regions).
  for (int i = 0; i < kNumFace; ++i) {
    const int k = kFace + i;
    model_id_[k] = model::kKpFace + kFaceRows[i];
    L.kp_group[k] = Group::kFace;
    L.meas_kind[k] = 2;
    L.meas_side[k] = 0;
    L.meas_row[k] = int16_t(kFaceRows[i]);
  }
  auto part = [&](int a, int b, Group g) { L.parts[L.num_parts++] = PartDef{a, b, g}; };
  part(33, 34, T);  // part 0: torso (mid-shoulder -> mid-hip), "down" in upper-body mode
  part(model::kRightHip, model::kLeftHip, T);
  part(model::kRightShoulder, model::kLeftShoulder, T);
  part(model::kLeftHip, model::kLeftKnee, Li);  // parts 3..6: legs, "down" in upper-body mode
  part(model::kLeftKnee, model::kLeftAnkle, Li);
  part(model::kRightHip, model::kRightKnee, Li);
  part(model::kRightKnee, model::kRightAnkle, Li);
  part(model::kLeftShoulder, model::kLeftElbow, Li);
  part(model::kLeftElbow, model::kLeftWrist, Li);
  part(model::kRightShoulder, model::kRightElbow, Li);
  part(model::kRightElbow, model::kRightWrist, Li);
  part(33, model::kNose, Li);
  for (int s = 0; s < 2; ++s)
    for (const model::Part& hp : model->hand_parts(model::Side(s))) {
      const int base = model::hand_kp(model::Side(s)), local = s == 0 ? kHandL : kHandR;
      if (L.num_parts >= kMaxParts) break;
      part(local + hp.parent_kp - base, local + hp.child_kp - base, s == 0 ? Group::kHandL : Group::kHandR);
    }
  // Feet: ankle -> foot index orientations (measured by stage 1; the paper uses 2D only, Eq. 3.8,
  // which leaves each foot a depth flip).
  part(model::kLeftAnkle, model::kLeftFootIndex, Group::kFoot);
  part(model::kRightAnkle, model::kRightFootIndex, Group::kFoot);
  L.kp_shoulder[0] = model::kLeftShoulder;
  L.kp_shoulder[1] = model::kRightShoulder;
  L.kp_hip[0] = model::kLeftHip;
  L.kp_hip[1] = model::kRightHip;
  for (int s = 0; s < 2; ++s) {
    L.hand_wrist_joint[s] = model::wrist_joint(model::Side(s));
    L.hand_wrist_kp[s] = s == 0 ? kHandL : kHandR;
  }
  L.num_down_parts = 5;
  for (int i = 0; i < 5; ++i) L.down_parts[i] = i == 0 ? 0 : 2 + i;
  const model::GaussianPrior bp = model->body_prior();
  body_ = PriorDef{bp.first_dof, bp.dim, bp.mean, bp.A};
  for (int s = 0; s < 2; ++s) {
    const model::GaussianPrior hp = model->hand_prior(model::Side(s));
    hand_[s] = PriorDef{hp.first_dof, hp.dim, hp.mean, hp.A};
  }
  const int P = L.num_params();
  ids_.assign(2 * kMaxKeypoints, 0);
  out_.assign(3 * 2 * kMaxKeypoints, 0.0);
  jac_ = decltype(jac_)();  // resize() of a fresh vector: zeros, no page written
  jac_.resize(size_t(3 * 2 * kMaxKeypoints) * size_t(P));
  joints_.assign(3 * model::kNumJoints, 0.0);
  return Status::Ok();
}

void ModelSource::to_params(const double* psi) {
  const Layout& L = layout_;
  std::memcpy(&p_.theta[0][0], psi, sizeof(double) * 3 * model::kNumJoints);
  for (int k = 0; k < L.num_shape; ++k) p_.phi[k] = psi[L.col_phi(k)];
  for (int k = 0; k < L.num_expr; ++k) p_.sigma[k] = psi[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) p_.t[a] = psi[L.col_t() + a];
}

void ModelSource::keypoints(const double* psi, const int* ids, int n, double* out, double* jac) {
  to_params(psi);
  const int P = layout_.num_params();
  // Model keypoints to evaluate: one per local keypoint, two for the averages.
  int nm = 0;
  for (int q = 0; q < n; ++q) {
    const int k = ids[q];
    if (k == 33 || k == 34) {
      ids_[nm++] = mid_[k - 33][0];
      ids_[nm++] = mid_[k - 33][1];
    } else {
      ids_[nm++] = (k >= 0 && k < kNumKp) ? model_id_[k] : 0;
    }
  }
  ev_.keypoints(p_, ids_.data(), nm, out_.data(), jac ? jac_.data() : nullptr);
  int src = 0;
  for (int q = 0; q < n; ++q) {
    const int k = ids[q];
    const bool avg = k == 33 || k == 34;
    for (int a = 0; a < 3; ++a) {
      out[3 * q + a] = avg ? 0.5 * (out_[3 * src + a] + out_[3 * (src + 1) + a]) : out_[3 * src + a];
      if (!jac) continue;
      double* dst = jac + int64_t(3 * q + a) * P;
      const double* s0 = jac_.data() + int64_t(3 * src + a) * P;
      if (avg) {
        const double* s1 = jac_.data() + int64_t(3 * (src + 1) + a) * P;
        for (int c = 0; c < P; ++c) dst[c] = 0.5 * (s0[c] + s1[c]);
      } else {
        std::memcpy(dst, s0, sizeof(double) * P);
      }
    }
    src += avg ? 2 : 1;
  }
}

void ModelSource::joints(const double* psi, double* out) {
  to_params(psi);
  ev_.joints(p_, out, nullptr);
}

void ModelSource::joint_rotation(const double* psi, int j, double R[9]) {
  to_params(psi);
  ev_.joints(p_, joints_.data(), nullptr);
  std::memcpy(R, ev_.global_rotations() + 9 * j, sizeof(double) * 9);
}

}  // namespace fit
}  // namespace mtc
