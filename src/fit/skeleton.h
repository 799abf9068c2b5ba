// fit/skeleton.h — a synthetic articulated total-body skeleton implementing KeypointSource: a
// fixture independent of the body model (model/body_model.h) for the fitting tests, `make eval`
// and the Ceres comparison, and the --model skeleton of `mtc capture`.
//
// Frames and units: model frame metres, Y up, facing +Z, the person's LEFT is +X, rest pose an
// A-pose standing with the pelvis 0.95 m high. Camera frame as core/camera.h. Posing follows
// model/body_model.h exactly: Rg_0 = C R(θ_0) with C = diag(1, -1, -1), T_0 = t (camera-frame
// pelvis), Rg_j = Rg_p R(θ_j), T_j = T_p + Rg_p o_j(φ); a keypoint is a weighted sum of
// joint-anchored points T_j + Rg_j y g_j(φ).
// Joints: Adam's 62 (22 body, 20 per hand: 5 fingers x {base, 2 inner, tip}), same numbering as
// model::Joint. Shape: 10 linear bone-length modes, o_j(φ) = o_j (1 + Σ_k s_jk φ_k), φ ~ N(0, I)
// for plausible adults (mode 0 = overall size, 5 % per unit). No expression (num_expr = 0).
// Keypoints (79): 25 body/feet (BlazePose-like names in kSkelKpNames), 21 per hand (MediaPipe
// order), 12 face points (brows, eyes, nose, lips; no contour, as App. C.2).
#pragma once
#include <vector>

#include "fit/source.h"

namespace mtc {
namespace fit {

enum SkelKp : int {
  kSkNose = 0, kSkEyeL, kSkEyeR, kSkEarL, kSkEarR, kSkMouthL, kSkMouthR,
  kSkShoulderL, kSkShoulderR, kSkElbowL, kSkElbowR, kSkWristL, kSkWristR,
  kSkHipL, kSkHipR, kSkKneeL, kSkKneeR, kSkAnkleL, kSkAnkleR,
  kSkHeelL, kSkHeelR, kSkToeL, kSkToeR, kSkMidHip, kSkMidShoulder,
  kSkHandL = 25, kSkHandR = 46, kSkFace = 67, kSkNumKp = 79,
};
constexpr int kSkNumJoints = 62;
constexpr int kSkNumShape = 10;

class SkeletonSource : public KeypointSource {
 public:
  SkeletonSource();
  const Layout& layout() const override { return layout_; }
  void keypoints(const double* psi, const int* ids, int n, double* out, double* jac) override;
  void joint_rotation(const double* psi, int j, double R[9]) override;
  PriorDef body_prior() const override;
  PriorDef hand_prior(int side) const override;

  // All 62 posed joints [62][3] camera frame (for MPJPE).
  void joints(const double* psi, double* out) override;
  // Prior standard deviation of dof d (radians), the same numbers as the prior's A = 1/sd.
  double prior_sd(int dof) const { return sd_[dof]; }

 private:
  void forward(const double* psi, bool jac);
  struct KpTerm { int joint; double y[3]; double w; };
  struct KpDef { int n; KpTerm t[2]; };
  Layout layout_;
  KpDef kp_[kSkNumKp];
  int parent_[kSkNumJoints];
  double off_[kSkNumJoints][3];            // rest offset from the parent (model frame)
  double scale_[kSkNumJoints][kSkNumShape];  // s_jk
  double sd_[3 * kSkNumJoints], mean_[3 * kSkNumJoints], A_body_[63 * 63], A_hand_[2][60 * 60];
  // forward-kinematics state of the last call
  double Rg_[kSkNumJoints][9], T_[kSkNumJoints][3], om_[kSkNumJoints][3][3];
  double dT_[kSkNumJoints][3][kSkNumShape], g_[kSkNumJoints];
  int anc_[kSkNumJoints][12], nanc_[kSkNumJoints];
};

}  // namespace fit
}  // namespace mtc
