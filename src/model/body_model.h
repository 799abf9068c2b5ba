// model/body_model.h — mtc's open total-body model (the counterpart of Adam, paper App. C.1) and
// its allocation-free evaluator M(Ψ), Ψ = (θ, φ, σ, t).
//
// Frames and units
//   model frame : metres, Y up, the rest body stands on y = 0 facing +Z, its LEFT side is +X
//                 (MakeHuman's export frame). Rest pose = the source A-pose, θ = 0.
//   camera frame: metres, x right, y down, z forward (core/camera.h).
//   Posing      : a rest point x (after shape/expression blending) skinned by joint j becomes
//                   X_cam = Σ_j w_j · (Rg_j · (x − J_j) + T_j)                       (LBS)
//                 with the global joint transforms of forward kinematics
//                   Rg_0 = C · R(θ_0),          T_0 = t
//                   Rg_j = Rg_p · R(θ_j),       T_j = T_p + Rg_p · (J_j − J_p),   p = parent(j)
//                 R(·) = exp of the axis-angle vector (Rodrigues), θ_j parent-relative and
//                 expressed in the rest (model) axes; C = diag(1, −1, −1) turns the model frame
//                 into the camera frame, so θ = 0 stands upright facing the camera and t is the
//                 camera-frame position of the pelvis joint (joint 0).
//   Shape/expr  : x = x̄ + Σ_k φ_k S_k + Σ_k σ_k E_k (E only on the face region);
//                 rest joints J(φ) = R_J · (x̄ + Σ φ_k S_k), R_J a sparse vertex regressor, so shape
//                 changes move joints (expression does not).
//
// Jacobian layout (every dense Jacobian below): row-major, num_params() columns:
//   column 3*j + a            θ_j component a (j in [0,62), a in {0,1,2})      [0, 186)
//   column 186 + k            φ_k, k < num_shape()
//   column 186 + S + k        σ_k, k < num_expr()
//   column 186 + S + E + a    t_a
//   rows: 3 per point (x, y, z of the camera-frame position), in the order the points are given.
// Helpers col_theta/col_phi/col_sigma/col_t below give these offsets.
//
// ===================================== .mtcmodel (model_version 1) ================================
// A container (core/container.h) of kind "BODY", written by `weights_tool build-body`
// (weights_tool/body_write.cpp) and read by BodyModel::load_file, which refuses any tensor whose
// name, dtype or shape differs from this table.
//
//   metadata: "key=value" lines
//     format=mtc-body           what the file holds
//     model_version=1           this table's version (kModelVersion)
//     shape_names=a,b,...       the S shape bases in order (stature, leg_length, ...)
//     expr_names=a,b,...        the E expression bases in order (jaw_open, smile_l, ...)
//     source_mesh=, source_face=, source_mocap=   provenance of the open assets
//
//   tensors, in file order. V vertices, T triangles, NUV uv points, S <= kMaxShape shape bases,
//   E <= kMaxExpr expression bases, F face-region vertices, K = kNumKeypoints (543), N held-out
//   mocap frames. Positions and displacements are in the model frame (metres, Y up, facing +Z,
//   the person's left = +X); angles are radians.
//     rest_vertices          f32 [V,3]      rest mesh x̄ (A-pose, θ = 0), metres
//     triangles              i32 [T,3]      vertex indices, counter-clockwise seen from outside
//     uvs                    f32 [NUV,2]    texture coordinates, v up (OBJ style)
//     triangle_uvs           i32 [T,3]      uv index of each triangle corner
//     joint_parents          i32 [62]       the skeleton; must equal kJointParents
//     skin_joints            i32 [V,4]      LBS joints of each vertex (kMaxInfluences)
//     skin_weights           f32 [V,4]      their weights, >= 0, summing to 1
//     joint_regressor_ptr    i32 [63]       CSR rows of R_J: joint j's terms are [ptr[j], ptr[j+1])
//     joint_regressor_vertex i32 [nnz]      vertex of each term
//     joint_regressor_weight f32 [nnz]      its weight; each row sums to 1 (a weighted mean)
//     shape_basis            f32 [S,V,3]    S_k, metres of displacement per unit φ_k
//     expr_vertices          i32 [F]        the face-region vertices E_k moves (strictly increasing)
//     expr_basis             f32 [E,F,3]    E_k over those vertices, metres per unit σ_k
//     keypoint_joint_ptr     i32 [K+1]      CSR: joint terms of each keypoint (global numbering)
//     keypoint_joint_index   i32 [nj]       posed joint of each term
//     keypoint_joint_weight  f32 [nj]
//     keypoint_vertex_ptr    i32 [K+1]      CSR: vertex terms of each keypoint
//     keypoint_vertex_index  i32 [nv]       posed vertex of each term
//     keypoint_vertex_weight f32 [nv]
//     body_parts             i32 [Pb,2]     POF parts (parent, child) over BlazePose keypoints 0..32
//     hand_parts             i32 [20,2]     POF parts (parent, child) over hand keypoints 0..20
//     body_prior_mean        f32 [63]       μ of θ_1..θ_21 (Eq. 3.6), radians
//     body_prior_A           f32 [63,63]    A = Σ^(-1/2), row-major
//     hand_prior_mean        f32 [2,60]     per side (left, right): μ of the 20 hand joints' θ
//     hand_prior_A           f32 [2,60,60]  per side: A
//     joint_limits           f32 [62,3,2]   (lo, hi) per θ component, radians
//     cmu_holdout_theta      f32 [N,63]     CMU frames not used to learn the body prior (θ_1..θ_21)
// ====================================================================================================
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/container.h"
#include "core/status.h"

namespace mtc {
namespace model {

// ---------------------------------------------------------------- skeleton (Adam layout)
constexpr int kNumJoints = 62;
constexpr int kNumBodyJoints = 22;
constexpr int kJointsPerHand = 20;  // 5 fingers x 4 (the 4th is the fingertip, a leaf)
constexpr int kNumDof = 3 * kNumJoints;
// Capacities of Params::phi / Params::sigma, and so the most bases a .mtcmodel may hold (the
// paper's K_phi = 30, K_sigma = 200); every fixed array of φ or σ coefficients is sized by these.
constexpr int kMaxShape = 30;
constexpr int kMaxExpr = 200;
constexpr int kModelVersion = 1;  // the .mtcmodel table above
constexpr int kMaxInfluences = 4;  // skinning joints per vertex

enum Joint : int {
  kPelvis = 0, kHipL = 1, kHipR = 2, kSpine1 = 3, kKneeL = 4, kKneeR = 5, kSpine2 = 6,
  kAnkleL = 7, kAnkleR = 8, kSpine3 = 9, kToeL = 10, kToeR = 11, kNeck = 12, kCollarL = 13,
  kCollarR = 14, kHead = 15, kShoulderL = 16, kShoulderR = 17, kElbowL = 18, kElbowR = 19,
  kWristL = 20, kWristR = 21,
  kHandL = 22,  // first joint of the left hand block (22..41)
  kHandR = 42,  // first joint of the right hand block (42..61)
};
enum Side : int { kLeft = 0, kRight = 1 };  // the person's own left / right
enum Finger : int { kThumb = 0, kIndex = 1, kMiddle = 2, kRing = 3, kPinky = 4 };
// Finger joint k (0..3) of FINGER: thumb CMC, MCP, IP, tip; other fingers MCP, PIP, DIP, tip.
constexpr int hand_joint(Side s, Finger f, int k) { return (s == kLeft ? kHandL : kHandR) + 4 * f + k; }
constexpr int wrist_joint(Side s) { return s == kLeft ? kWristL : kWristR; }

extern const char* const kJointNames[kNumJoints];  // "pelvis", "hip_l", ..., "r_pinky4"
extern const int kJointParents[kNumJoints];        // -1 for the pelvis; parent < child

// ---------------------------------------------------------------- keypoints (App. C.2)
// Every measurement keypoint of stage 1 is a fixed linear combination of posed joints and posed
// vertices. Global keypoint numbering:
//   [0, 33)     BlazePose's 33 landmarks in BlazePose order (BodyKp below)
//   [33, 54)    left hand, MediaPipe hand order (0 wrist, 1-4 thumb CMC..tip, 5-8 index MCP..tip,
//               9-12 middle, 13-16 ring, 17-20 pinky)
//   [54, 75)    right hand, same order
//   [75, 543)   the face net's 468 landmarks (each a fixed barycentric point on the head mesh)
constexpr int kNumBodyKp = 33;
constexpr int kNumHandKp = 21;
constexpr int kNumFaceKp = 468;
constexpr int kKpBody = 0;
constexpr int kKpHandL = 33;
constexpr int kKpHandR = 54;
constexpr int kKpFace = 75;
constexpr int kNumKeypoints = 543;
constexpr int hand_kp(Side s) { return s == kLeft ? kKpHandL : kKpHandR; }

enum BodyKp : int {
  kNose = 0, kLeftEyeInner, kLeftEye, kLeftEyeOuter, kRightEyeInner, kRightEye, kRightEyeOuter,
  kLeftEar, kRightEar, kMouthLeft, kMouthRight, kLeftShoulder, kRightShoulder, kLeftElbow,
  kRightElbow, kLeftWrist, kRightWrist, kLeftPinky, kRightPinky, kLeftIndex, kRightIndex,
  kLeftThumb, kRightThumb, kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle,
  kLeftHeel, kRightHeel, kLeftFootIndex, kRightFootIndex,
};
const char* keypoint_name(int k);  // "body/left_heel", "hand_l/3", "face/152"; "?" out of range

struct Term {  // one summand of a keypoint: weight * (posed joint or posed vertex `index`)
  int32_t index;
  double weight;
};

// A body part (m, n) for the POF term (Eq. 3.1/3.5): unit vector from keypoint m to keypoint n,
// both in the global keypoint numbering above.
struct Part {
  int32_t parent_kp;
  int32_t child_kp;
};

// Gaussian pose prior, Eq. 3.6: residual r = A · (θ_flat[first_dof, first_dof + dim) − μ),
// F_p = w_p · ||r||². A is dim x dim, row-major; θ_flat index = 3*joint + axis.
struct GaussianPrior {
  int first_dof = 0;
  int dim = 0;
  const double* mean = nullptr;
  const double* A = nullptr;
};

// ---------------------------------------------------------------- parameters Ψ
struct Params {
  double theta[kNumJoints][3] = {};  // axis-angle, parent-relative; joint 0 = global rotation
  double phi[kMaxShape] = {};        // shape, ~N(0, I) for plausible adults (first num_shape used)
  double sigma[kMaxExpr] = {};       // expression, 0 = neutral, 1 = full (first num_expr used)
  double t[3] = {};                  // camera-frame metres: where the pelvis joint lands
};

// ---------------------------------------------------------------- the model
class BodyModel {
 public:
  // Reads a .mtcmodel (the table at the top of this file). Refuses other kinds, other model
  // versions, and any tensor whose name, dtype or shape differs from the table, naming the file
  // and the tensor.
  static Status load_file(const std::string& path, BodyModel* out);
  static Status load_memory(const void* data, size_t size, const std::string& label, BodyModel* out);

  int num_vertices() const { return num_vertices_; }
  int num_triangles() const { return num_triangles_; }
  int num_shape() const { return num_shape_; }
  int num_expr() const { return num_expr_; }
  int num_params() const { return kNumDof + num_shape_ + num_expr_ + 3; }
  int col_theta(int joint, int axis) const { return 3 * joint + axis; }
  int col_phi(int k) const { return kNumDof + k; }
  int col_sigma(int k) const { return kNumDof + num_shape_ + k; }
  int col_t(int axis) const { return kNumDof + num_shape_ + num_expr_ + axis; }

  // Mesh topology and rest geometry (model frame).
  const float* rest_vertices() const { return rest_.data(); }      // [V][3]
  const int32_t* triangles() const { return tris_.data(); }        // [T][3] vertex indices
  int num_uvs() const { return int(uvs_.size() / 2); }
  const float* uvs() const { return uvs_.data(); }                 // [NUV][2], v up (OBJ style)
  const int32_t* triangle_uvs() const { return tri_uv_.data(); }   // [T][3] uv indices
  // Skinning: per vertex kMaxInfluences (joint, weight) pairs, weights >= 0 summing to 1.
  const int32_t* skin_joints() const { return skin_j_.data(); }    // [V][4]
  const float* skin_weights() const { return skin_w_.data(); }     // [V][4]
  const float* shape_basis() const { return shape_.data(); }       // [S][V][3] metres per unit
  const int32_t* expr_vertices() const { return expr_v_.data(); }  // [F] face-region vertices
  int num_expr_vertices() const { return int(expr_v_.size()); }
  const float* expr_basis() const { return expr_.data(); }         // [E][F][3] metres per unit
  const std::string& shape_name(int k) const { return shape_names_[k]; }
  const std::string& expr_name(int k) const { return expr_names_[k]; }
  // Rest joints J(0) [62][3] (model frame) and dJ/dφ [62*3][S] row-major.
  const double* rest_joints() const { return joints0_.data(); }
  const double* joint_shape_jacobian() const { return joints_dphi_.data(); }
  // The sparse regressor R_J: terms of joint j are [jreg_ptr[j], jreg_ptr[j+1]).
  const int32_t* joint_regressor_ptr() const { return jreg_ptr_.data(); }
  const Term* joint_regressor_terms() const { return jreg_.data(); }

  // Keypoint map k: posed = Σ joint_terms + Σ vertex_terms.
  int keypoint_joint_terms(int k, const Term** terms) const;   // returns the count
  int keypoint_vertex_terms(int k, const Term** terms) const;
  // POF parts: body parts over BlazePose keypoints, hand parts (20 per hand) over the hand block.
  const std::vector<Part>& body_parts() const { return body_parts_; }
  const std::vector<Part>& hand_parts(Side s) const { return hand_parts_[s]; }

  // Priors. body_prior covers joints 1..21 (dofs [3, 66)), learned from CMU mocap;
  // hand_prior(s) covers that hand's 20 joints (60 dofs), built from hand anatomy.
  GaussianPrior body_prior() const;
  GaussianPrior hand_prior(Side s) const;
  // Box limits on each θ component (radians), [186] each; the root and fingertips are free/zero.
  const double* limit_lo() const { return lim_lo_.data(); }
  const double* limit_hi() const { return lim_hi_.data(); }

  // CMU frames held out of the prior's training set [N][63] (θ_1..θ_21), for validation.
  int num_holdout() const { return int(holdout_.size() / 63); }
  const double* holdout_theta() const { return holdout_.data(); }

  const std::string& label() const { return label_; }
  const std::string& metadata() const { return metadata_; }

 private:
  friend class Evaluator;
  Status parse_(const Container& c);
  std::string label_, metadata_;
  int num_vertices_ = 0, num_triangles_ = 0, num_shape_ = 0, num_expr_ = 0;
  std::vector<float> rest_, uvs_, skin_w_, shape_, expr_;
  std::vector<int32_t> tris_, tri_uv_, skin_j_, expr_v_, jreg_ptr_;
  std::vector<Term> jreg_;
  std::vector<std::string> shape_names_, expr_names_;
  std::vector<double> joints0_, joints_dphi_;
  std::vector<int32_t> kpj_ptr_, kpv_ptr_;
  std::vector<Term> kpj_, kpv_;
  std::vector<Part> body_parts_, hand_parts_[2];
  std::vector<double> body_mu_, body_A_, hand_mu_[2], hand_A_[2], lim_lo_, lim_hi_;
  std::vector<int32_t> expr_slot_;  // vertex -> index in expr_vertices or -1
  std::vector<double> holdout_;
  std::vector<double> skin_wd_;  // skin weights renormalised in double (Σ = 1 to rounding)
  // The vertices grouped by their count n of non-zero skin weights (n = 0..kMaxInfluences; group
  // n is skin_order_[skin_group_[n] .. skin_group_[n+1])), and per vertex the positions q of those
  // weights, 2 bits each in increasing q: Evaluator::vertices skins each group with a loop of fixed
  // length (no per-influence branch; the same operations in the same order as skipping w == 0).
  std::vector<int32_t> skin_order_;
  std::vector<uint8_t> skin_q_;
  int skin_group_[kMaxInfluences + 2] = {};
};

// ||A (θ_flat[first_dof..] − μ)||² of a prior (Eq. 3.6 without w_p); THETA_FLAT has kNumDof entries.
double prior_score(const GaussianPrior& prior, const double* theta_flat);

// ---------------------------------------------------------------- the evaluator
// Holds every buffer the forward pass needs, sized in init(); the query calls allocate nothing
// (tests/test_model.cpp counts). One Evaluator per thread; the model is shared read-only.
class Evaluator {
 public:
  // MODEL must outlive the evaluator. Allocates (once).
  Status init(const BodyModel* model);
  const BodyModel* model() const { return m_; }

  // Posed joints [62][3] (camera frame) and, when JAC != nullptr, d joints / dΨ as a
  // (62*3) x num_params() row-major matrix (fully written, zeros included).
  void joints(const Params& p, double* out, double* jac);
  // Keypoints IDS[0..n) (global numbering) [n][3] camera frame, with the optional (3n) x
  // num_params() Jacobian. n <= kNumKeypoints; ids outside [0, kNumKeypoints) are a caller bug
  // (checked by assert-like clamping to a zero point).
  void keypoints(const Params& p, const int* ids, int n, double* out, double* jac);
  // The full skinned mesh [V][3] camera frame (OUT may be nullptr when only rows are wanted), and
  // for the vertices JAC_IDS[0..n_jac) the (3 n_jac) x num_params() Jacobian rows.
  void vertices(const Params& p, double* out, const int* jac_ids, int n_jac, double* jac);

  // Forward kinematics of the last call (camera frame): global rotations [62][9] row-major and
  // joint positions [62][3]; rest joints J(φ) [62][3] model frame.
  const double* global_rotations() const { return rg_.data(); }
  const double* joint_positions() const { return tj_.data(); }
  const double* rest_joints() const { return jr_.data(); }
  // The blended rest mesh rest + Σ φ_k S_k + Σ σ_k E_k [V][3] (model frame; zero coefficients
  // skipped, bases in index order) of the last vertices() call with an OUT; unset before one.
  const double* blended_rest() const { return shaped_.data(); }

 private:
  void forward_(const Params& p, bool want_jac);
  void add_joint_(int j, double weight, double* out3, double* jac3rows) const;
  void add_vertex_(const Params& p, int v, double weight, double* out3, double* jac3rows);
  const BodyModel* m_ = nullptr;
  int P_ = 0;
  std::vector<double> jr_;        // rest joints J(φ) [62][3], model frame
  std::vector<double> djr_;       // dJ/dφ [62*3][S] (copy of the model's)
  std::vector<double> rl_, rg_;   // local / global rotations [62][9]
  std::vector<double> tj_;        // posed joint positions T_j [62][3], camera frame
  std::vector<double> bj_;        // T_j − Rg_j J_j [62][3]
  std::vector<double> omega_;     // world rotation axes ω_{j,a} = Rg_parent · Jl(θ_j) e_a [62][3][3]
  std::vector<double> dtj_dphi_;  // dT_j/dφ [62][3][S]
  std::vector<double> gphi_;      // dT_j/dφ − Rg_j dJ_j/dφ [62][3][S]
  std::vector<double> shaped_;    // blended rest mesh [V][3]
  // The φ and σ that shaped_ was last blended with (shaped_ok_): vertices() with the same ones
  // (bit for bit) reuses it instead of blending again (stage 3 poses one shape several times).
  double shaped_phi_[kMaxShape] = {}, shaped_sigma_[kMaxExpr] = {};
  bool shaped_ok_ = false;
  std::vector<double> acc_w_, acc_y_;  // per-joint accumulators of one vertex's Jacobian
  std::vector<char> touched_;
  int touch_list_[kNumJoints] = {};
  std::vector<int32_t> anc_;      // ancestors (self first, root last) [62][16]
  std::vector<int32_t> nanc_;
};

}  // namespace model
}  // namespace mtc
