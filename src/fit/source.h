// fit/source.h — what the residual terms consume: posed keypoints and their Jacobians.
//
// A KeypointSource maps a flat parameter vector Ψ (psi, num_params() values) to camera-frame
// keypoint positions (metres, x right, y down, z forward; core/camera.h) and the dense
// row-major Jacobian d keypoint / dΨ (3 rows per keypoint, num_params() columns). The column
// layout follows model/body_model.h: θ (3 per joint, joint-major), then φ (shape), then σ
// (expression), then t. Two implementations: fit/model_source.h (the body model through
// model::Evaluator) and fit/skeleton.h (a synthetic articulated skeleton for the tests and
// `make eval`).
//
// The layout() tells the fitter what each keypoint and each joint is for (body / hand / foot /
// face, torso or limb) so it can stage the solve (Section 3.3.2) and pick weights (App. D).
#pragma once
#include <cstdint>

#include "model/body_model.h"

namespace mtc {
namespace fit {

constexpr int kMaxKeypoints = 160;
constexpr int kMaxParts = 80;
constexpr int kMaxJoints = 62;
constexpr int kMaxParams = 3 * kMaxJoints + model::kMaxShape + model::kMaxExpr + 3;  // θ, φ, σ, t

// Which term a keypoint / part belongs to. Torso items are fitted in stage 1, limbs added in
// stage 2, hands/feet/face and the fingers in stage 3 (Section 3.3.2).
enum class Group : uint8_t { kTorso, kLimb, kHandL, kHandR, kFoot, kFace };
constexpr int kNumGroups = 6;

struct PartDef {  // the POF part (m, n): unit vector from keypoint m to keypoint n (Eq. 3.1)
  int parent_kp, child_kp;
  Group group;
};

struct Layout {
  int num_keypoints = 0;
  Group kp_group[kMaxKeypoints];
  int num_parts = 0;
  PartDef parts[kMaxParts];
  int num_joints = 0;
  // Stage in which a joint's 3 θ columns become free: 0 torso (root, spine), 1 limbs,
  // 2 hands / feet / head; -1 never (joints that move no keypoint, e.g. fingertips).
  int8_t joint_stage[kMaxJoints];
  int8_t joint_is_hand[kMaxJoints];  // 0 body, 1 left hand, 2 right hand (prior weights)
  int num_shape = 0, num_expr = 0;
  // Keypoints used for the closed-form global initialisation (shoulders and hips): L, R
  // shoulder, L, R hip; and the parts giving the torso's up and across directions.
  int kp_shoulder[2], kp_hip[2];
  // Per hand (0 left, 1 right): the wrist joint and the wrist keypoint; the hand parts leaving
  // the wrist keypoint give the closed-form wrist initialisation.
  int hand_wrist_joint[2] = {-1, -1}, hand_wrist_kp[2] = {-1, -1};
  // Upper-body mode (Section 4.5): parts that are assumed to point straight down (camera +y
  // rotated by nothing: the image's down direction) when the legs are not seen.
  int num_down_parts = 0;
  int down_parts[8];
  // Where stage 1 measures each keypoint (fit/from_measurements.h): kind 0 body landmark
  // (BlazePose 33 + measure::kMidShoulder, kMidHip), 1 hand landmark (side, MediaPipe row),
  // 2 face-mesh landmark, -1 not measured.
  int8_t meas_kind[kMaxKeypoints];
  int8_t meas_side[kMaxKeypoints];
  int16_t meas_row[kMaxKeypoints];
  // Body keypoints that the face term measures better (BlazePose's eyes and mouth corners, also
  // located by the face landmarks): dropped from F_2D when the face is seen, so the same
  // feature is not counted twice under two detectors' definitions.
  bool kp_face_duplicate[kMaxKeypoints] = {};
  // Expression coefficients the fitter may free (the first ones; at most num_expr).
  int num_expr_fit = 0;
  int col_theta(int j) const { return 3 * j; }
  int col_phi(int k) const { return 3 * num_joints + k; }
  int col_sigma(int k) const { return 3 * num_joints + num_shape + k; }
  int col_t() const { return 3 * num_joints + num_shape + num_expr; }
  int num_params() const { return 3 * num_joints + num_shape + num_expr + 3; }
};

// Gaussian prior on θ (Eq. 3.6): r = A (θ[first, first+dim) - mu), A dim x dim row-major.
struct PriorDef {
  int first_dof = 0, dim = 0;
  const double* mean = nullptr;
  const double* A = nullptr;
};

// Box limits on θ (radians, the source's axis-angle components): lo[i] <= θ[first_dof + i] <=
// hi[i] for i in [0, dim). dim 0: the source has none.
struct LimitDef {
  int first_dof = 0, dim = 0;
  const double* lo = nullptr;
  const double* hi = nullptr;
};

class KeypointSource {
 public:
  virtual ~KeypointSource() = default;
  virtual const Layout& layout() const = 0;
  // Keypoints ids[0..n) -> out [n][3]; jac (3n x num_params(), row-major, fully written) when
  // non-null. Allocation-free.
  virtual void keypoints(const double* psi, const int* ids, int n, double* out, double* jac) = 0;
  // All layout.num_joints posed joints [J][3], camera frame (for scoring fits).
  virtual void joints(const double* psi, double* out) = 0;
  // Global rotation (camera frame, row-major 3x3) of joint j at psi.
  virtual void joint_rotation(const double* psi, int j, double R[9]) = 0;
  // Body prior (dofs of body joints) and hand priors (side 0 left, 1 right).
  virtual PriorDef body_prior() const = 0;
  virtual PriorDef hand_prior(int side) const = 0;
  // Joint limits of the body's joints (the joint-limit term of fit/fitter.h); none by default.
  virtual LimitDef body_limits() const { return LimitDef(); }
};

}  // namespace fit
}  // namespace mtc
