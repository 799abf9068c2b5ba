// capture/capture.cpp — stage 1 → adapter → stage 2 (see capture.h for frames and units).
#include "capture/capture.h"

#include <chrono>
#include <cmath>
#include <cstring>

namespace mtc {
namespace capture {

const char* const kJointNames[kJoints] = {
    "pelvis", "hip_l", "hip_r", "spine1", "knee_l", "knee_r", "spine2", "ankle_l", "ankle_r", "spine3",
    "toe_l", "toe_r", "neck", "collar_l", "collar_r", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
    "wrist_l", "wrist_r",
    "l_thumb1", "l_thumb2", "l_thumb3", "l_thumb4", "l_index1", "l_index2", "l_index3", "l_index4",
    "l_middle1", "l_middle2", "l_middle3", "l_middle4", "l_ring1", "l_ring2", "l_ring3", "l_ring4",
    "l_pinky1", "l_pinky2", "l_pinky3", "l_pinky4",
    "r_thumb1", "r_thumb2", "r_thumb3", "r_thumb4", "r_index1", "r_index2", "r_index3", "r_index4",
    "r_middle1", "r_middle2", "r_middle3", "r_middle4", "r_ring1", "r_ring2", "r_ring3", "r_ring4",
    "r_pinky1", "r_pinky2", "r_pinky3", "r_pinky4"};

// Adam's tree (model/body_model.h Joint enum): body joints, then per hand 5 chains of 4 from
// the wrist. init() checks it against the fitted skeleton's bone lengths.
const int kJointParents[kJoints] = {
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
    20, 22, 23, 24, 20, 26, 27, 28, 20, 30, 31, 32, 20, 34, 35, 36, 20, 38, 39, 40,
    21, 42, 43, 44, 21, 46, 47, 48, 21, 50, 51, 52, 21, 54, 55, 56, 21, 58, 59, 60};

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Skeleton keypoint -> measurement keypoint (measure/measurements.h BodyKp numbering: BlazePose's
// 33, then kMidShoulder 33, kMidHip 34). Both sides are the subject's own.
const int kBodyMap[25] = {
    0,       // nose
    2, 5,    // eye L, R
    7, 8,    // ear L, R
    9, 10,   // mouth L, R
    11, 12,  // shoulder L, R
    13, 14,  // elbow
    15, 16,  // wrist
    23, 24,  // hip
    25, 26,  // knee
    27, 28,  // ankle
    29, 30,  // heel
    31, 32,  // toe (foot index)
    measure::kMidHip, measure::kMidShoulder};

// The skeleton's 12 face points (fit/skeleton.cpp order: brow inner L/R, brow outer L/R, eye
// inner L/R, eye outer L/R, nose tip, subnasale, upper lip, lower lip) as face-mesh landmark
// indices of MediaPipe's canonical 468-point mesh (subject's left = the image right of a
// frontal face).
const int kFaceMap[12] = {336, 107, 300, 70, 362, 133, 263, 33, 1, 2, 0, 17};

float clamp01(float v) { return v < 0 ? 0 : (v > 1 ? 1 : v); }

}  // namespace

Status Capture::init(const CaptureOptions& opt, int width, int height, ThreadPool* pool) {
  opt_ = opt;
  if (width <= 0 || height <= 0) return Status::Errorf("capture: frame size %dx%d", width, height);
  cam_ = PinholeCamera::default_for(width, height, opt.focal_px);
  measure::FrontendOptions fo;
  fo.models_dir = opt.models_dir;
  fo.body_net = opt.body_net;
  fo.hands = opt.hands;
  fo.face = opt.face;
  fo.tracking = opt.video;
  MTC_TRY(fe_.init(fo, pool));
  MTC_TRY(seq_fitter_init());
  build_skeleton_and_mesh();
  // The parent table must be the fitted skeleton's: a joint's distance to its parent is the same
  // in any pose (rigid bones). Checked on a bent pose.
  {
    double psi[fit::kMaxParams] = {};
    const int P = src_.layout().num_params();
    for (int d = 0; d < 186; ++d) psi[d] = 0.3 * std::sin(1.7 * d + 0.4);
    psi[src_.layout().col_t() + 2] = 3;
    double posed[kJoints * 3];
    src_.joints(psi, posed);
    for (int j = 1; j < kJoints; ++j) {
      const int p = kJointParents[j];
      double a = 0, b = 0;
      for (int c = 0; c < 3; ++c) {
        a += std::pow(posed[3 * j + c] - posed[3 * p + c], 2);
        b += std::pow(rest_joints_[3 * j + c] - rest_joints_[3 * p + c], 2);
      }
      if (std::fabs(std::sqrt(a) - std::sqrt(b)) > 1e-6)
        return Status::Errorf("capture: joint %s is not a child of %s in the fitted skeleton", kJointNames[j],
                              kJointNames[p]);
    }
    (void)P;
  }
  reset();
  return Status::Ok();
}

Status Capture::seq_fitter_init() {
  MTC_TRY(fitter_.init(&src_, cam_));
  return Status::Ok();
}

void Capture::reset() {
  fe_.reset();
  std::memset(psi_, 0, sizeof psi_);
  std::memset(phi_sum_, 0, sizeof phi_sum_);
  shape_count_ = 0;
  have_prev_ = false;
}

void Capture::build_skeleton_and_mesh() {
  const fit::Layout& L = src_.layout();
  double psi[fit::kMaxParams] = {};
  rest_joints_.assign(kJoints * 3, 0.0);
  src_.joints(psi, rest_joints_.data());  // θ = 0, t = 0: rest pose, camera axes, pelvis at 0
  (void)L;
  skel_.names.assign(kJointNames, kJointNames + kJoints);
  skel_.parents.assign(kJointParents, kJointParents + kJoints);
  skel_.offsets.assign(kJoints * 3, 0.f);
  for (int j = 1; j < kJoints; ++j)
    for (int c = 0; c < 3; ++c)
      skel_.offsets[3 * j + c] = float(rest_joints_[3 * j + c] - rest_joints_[3 * kJointParents[j] + c]);

  // Proxy mesh: per bone (parent p -> joint j) an octahedron, tips at both joints, a square ring
  // at 20 % of the bone of radius 12 % of its length (4 mm .. 4 cm), skinned to p. The head gets
  // one more octahedron above the neck->head bone. UV u = bone / bones, v along the bone.
  mesh_ = io::SkinnedMeshDesc();
  mesh_joint_.clear();
  int bones = 0;
  for (int j = 1; j < kJoints; ++j) bones += 1;
  int b = 0;
  auto add_bone = [&](const double* a, const double* c, int joint) {
    double d[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (len < 1e-6) return;
    for (double& v : d) v /= len;
    // two unit vectors perpendicular to d
    double h[3] = {1, 0, 0};
    if (std::fabs(d[0]) > 0.8) h[0] = 0, h[1] = 1;
    double u[3] = {d[1] * h[2] - d[2] * h[1], d[2] * h[0] - d[0] * h[2], d[0] * h[1] - d[1] * h[0]};
    const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (double& v : u) v /= un;
    const double w[3] = {d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]};
    double r = 0.12 * len;
    r = r < 0.004 ? 0.004 : (r > 0.04 ? 0.04 : r);
    const uint32_t v0 = uint32_t(mesh_.positions.size() / 3);
    auto vert = [&](double x, double y, double z, float tu, float tv) {
      mesh_.positions.push_back(float(x));
      mesh_.positions.push_back(float(y));
      mesh_.positions.push_back(float(z));
      mesh_.uvs.push_back(tu);
      mesh_.uvs.push_back(tv);
      for (int k = 0; k < 4; ++k) mesh_.joints.push_back(uint16_t(k == 0 ? joint : 0));
      for (int k = 0; k < 4; ++k) mesh_.weights.push_back(k == 0 ? 1.f : 0.f);
      mesh_joint_.push_back(joint);
    };
    const float tu = (b + 0.5f) / float(bones + 1);
    vert(a[0], a[1], a[2], tu, 0.f);
    const double s = 0.2 * len;
    for (int k = 0; k < 4; ++k) {
      const double cs = k == 0 ? 1 : (k == 2 ? -1 : 0), sn = k == 1 ? 1 : (k == 3 ? -1 : 0);
      vert(a[0] + s * d[0] + r * (cs * u[0] + sn * w[0]), a[1] + s * d[1] + r * (cs * u[1] + sn * w[1]),
           a[2] + s * d[2] + r * (cs * u[2] + sn * w[2]), tu, 0.2f);
    }
    vert(c[0], c[1], c[2], tu, 1.f);
    for (int k = 0; k < 4; ++k) {
      const uint32_t r0 = v0 + 1 + uint32_t(k), r1 = v0 + 1 + uint32_t((k + 1) % 4);
      // counter-clockwise seen from outside: ring order runs u -> w (right-handed about d)
      mesh_.triangles.push_back(v0);
      mesh_.triangles.push_back(r1);
      mesh_.triangles.push_back(r0);
      mesh_.triangles.push_back(v0 + 5);
      mesh_.triangles.push_back(r0);
      mesh_.triangles.push_back(r1);
    }
    ++b;
  };
  for (int j = 1; j < kJoints; ++j) {
    const int p = kJointParents[j];
    add_bone(&rest_joints_[3 * p], &rest_joints_[3 * j], p);
  }
  {  // head: from the head joint 20 cm along the neck->head direction, skinned to the head
    const double* n = &rest_joints_[3 * 12];
    const double* h = &rest_joints_[3 * 15];
    double d[3] = {h[0] - n[0], h[1] - n[1], h[2] - n[2]};
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double top[3] = {h[0] + 0.2 * d[0] / len, h[1] + 0.2 * d[1] / len, h[2] + 0.2 * d[2] / len};
    add_bone(h, top, 15);
  }
  const int V = mesh_.vertex_count();
  mesh_rest_.assign(mesh_.positions.begin(), mesh_.positions.end());
  (void)V;
}

void Capture::pose_mesh(const FrameResult& r, double* out) const {
  // LBS with one influence (capture.h): X = Rg_j C (x − J_j) + T_j, where x − J_j is the rest
  // offset in camera axes and C = diag(1, −1, −1) takes it to model axes (model/body_model.h).
  const int V = mesh_.vertex_count();
  for (int v = 0; v < V; ++v) {
    const int j = mesh_joint_[v];
    const double* J = &rest_joints_[3 * j];
    const double o[3] = {mesh_rest_[3 * v] - J[0], -(mesh_rest_[3 * v + 1] - J[1]), -(mesh_rest_[3 * v + 2] - J[2])};
    const double* R = r.rot_global[j];
    for (int c = 0; c < 3; ++c)
      out[3 * v + c] = R[3 * c] * o[0] + R[3 * c + 1] * o[1] + R[3 * c + 2] * o[2] + r.joints3d[j][c];
  }
}

void Capture::to_fit_frame(const measure::Measurements& m) {
  // Measurements -> the skeleton's FitFrame (fit/fitter.h): 2D keypoints with confidences, and
  // part orientations P̂ (Eq. 3.1) from the nets' metric world landmarks (camera axes).
  std::memset(static_cast<void*>(&ff_), 0, sizeof ff_);
  ff_.upper_body = opt_.upper_body;
  auto set_kp = [&](int k, const measure::Keypoint& p) {
    ff_.kp[k][0] = p.x;
    ff_.kp[k][1] = p.y;
    ff_.kp_conf[k] = clamp01(p.conf);
  };
  // world position of skeleton keypoint k, or false when it has none
  auto world = [&](int k, double w[3]) -> bool {
    if (k < 25) {
      const measure::Point3& q = m.body_world[kBodyMap[k]];
      w[0] = q.x, w[1] = q.y, w[2] = q.z;
      return m.body_found;
    }
    for (int s = 0; s < 2; ++s) {
      const int k0 = s == 0 ? fit::kSkHandL : fit::kSkHandR;
      if (k >= k0 && k < k0 + 21) {
        const measure::Point3& q = m.hand[s].world[k - k0];
        w[0] = q.x, w[1] = q.y, w[2] = q.z;
        return m.hand[s].found;
      }
    }
    return false;
  };
  if (m.body_found)
    for (int k = 0; k < 25; ++k) set_kp(k, m.body[kBodyMap[k]]);
  for (int s = 0; s < 2; ++s) {
    if (!m.hand[s].found) continue;
    const int k0 = s == 0 ? fit::kSkHandL : fit::kSkHandR;
    for (int i = 0; i < 21; ++i) set_kp(k0 + i, m.hand[s].kp[i]);
  }
  if (m.face_found)
    for (int i = 0; i < 12; ++i) set_kp(fit::kSkFace + i, m.face[kFaceMap[i]]);
  const fit::Layout& L = src_.layout();
  for (int p = 0; p < L.num_parts; ++p) {
    const int a = L.parts[p].parent_kp, c = L.parts[p].child_kp;
    double wa[3], wc[3];
    // A hand part's parent may be the wrist of the hand block: same hand world frame.
    if (!world(a, wa) || !world(c, wc)) continue;
    double d[3] = {wc[0] - wa[0], wc[1] - wa[1], wc[2] - wa[2]};
    const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (n < 1e-3) continue;  // shorter than 1 mm: no direction (as measure::finish_body)
    for (int i = 0; i < 3; ++i) ff_.dir[p][i] = d[i] / n;
    ff_.dir_conf[p] = std::fmin(ff_.kp_conf[a], ff_.kp_conf[c]);  // Eq. 3.1's confidence = min
  }
}

Status Capture::process(const ImageU8& frame, int frame_index, FrameResult* out) {
  std::memset(static_cast<void*>(out), 0, sizeof *out);
  out->frame = frame_index;
  if (frame.width() != cam_.width || frame.height() != cam_.height || frame.channels() != 3)
    return Status::Errorf("frame %d: %dx%dx%d, expected %dx%dx3 (the size the capture was set up for)", frame_index,
                          frame.width(), frame.height(), frame.channels(), cam_.width, cam_.height);
  const auto t0 = Clock::now();
  Status st = fe_.process(frame, frame_index, &meas_);
  if (!st.ok()) return Status::Errorf("frame %d: stage 1: %s", frame_index, st.message().c_str());
  if (!opt_.video) fe_.reset();
  out->ms_stage1 = ms_since(t0);
  const measure::Measurements& m = meas_;
  // confidences and seen flags (io::Part order: body, left hand, right hand, face, feet)
  out->seen[0] = m.body_found;
  out->confidence[0] = m.body_found ? clamp01(m.body_flag) : 0.f;
  for (int s = 0; s < 2; ++s) {
    out->seen[1 + s] = m.hand[s].found;
    out->confidence[1 + s] = m.hand[s].found ? clamp01(m.hand[s].flag) : 0.f;
  }
  out->seen[3] = m.face_found;
  out->confidence[3] = m.face_found ? clamp01(m.face_flag) : 0.f;
  float feet = 0;
  if (m.body_found && !opt_.upper_body)
    for (int s = 0; s < 2; ++s) feet = std::fmax(feet, std::fmin(m.foot[s].heel.conf, m.foot[s].toe.conf));
  out->confidence[4] = clamp01(feet);
  out->seen[4] = feet >= float(fit_opt_.weights.min_confidence);
  if (!m.body_found) {
    have_prev_ = false;  // the next person starts cold (shape φ stays shared)
    return Status::Ok();
  }

  // Stage 2: cold after a gap, warm from the previous frame otherwise; φ averaged over the
  // first shape_frames fitted frames, then held (Section 3.3.2, "shared over the sequence").
  const auto t1 = Clock::now();
  to_fit_frame(m);
  const fit::Layout& L = src_.layout();
  const int S = L.num_shape, cphi = L.col_phi(0);
  fit::FitOptions o = fit_opt_;
  o.estimate_shape = shape_count_ < opt_.shape_frames;
  fit::FitReport rep;
  if (!have_prev_) {
    for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
    st = fitter_.fit_cold(ff_, o, psi_, &rep);
  } else {
    st = fitter_.fit_warm(ff_, o, psi_, &rep);
    if (st.ok() && !rep.converged && rep.rms_reproj_px > 20) {  // lost: restart from scratch
      for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
      st = fitter_.fit_cold(ff_, o, psi_, &rep);
    }
  }
  if (!st.ok()) return Status::Errorf("frame %d: stage 2: %s", frame_index, st.message().c_str());
  if (shape_count_ < opt_.shape_frames) {
    for (int k = 0; k < S; ++k) phi_sum_[k] += psi_[cphi + k];
    ++shape_count_;
    if (shape_count_ == opt_.shape_frames)
      for (int k = 0; k < S; ++k) psi_[cphi + k] = phi_sum_[k] / opt_.shape_frames;
  }
  have_prev_ = true;

  out->person = true;
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) out->theta[j][a] = psi_[3 * j + a];
  out->num_shape = S;
  for (int k = 0; k < S; ++k) out->phi[k] = psi_[cphi + k];
  out->num_expr = L.num_expr;
  for (int k = 0; k < L.num_expr; ++k) out->sigma[k] = psi_[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) out->t[a] = psi_[L.col_t() + a];
  src_.joints(psi_, &out->joints3d[0][0]);
  for (int j = 0; j < kJoints; ++j) {
    src_.joint_rotation(psi_, j, out->rot_global[j]);
    if (out->joints3d[j][2] > 1e-6) {
      cam_.project(out->joints3d[j], out->joints2d[j]);
    } else {
      out->joints2d[j][0] = out->joints2d[j][1] = NAN;
    }
  }
  out->rms_reproj_px = rep.rms_reproj_px;
  out->ms_stage2 = ms_since(t1);
  return Status::Ok();
}

}  // namespace capture
}  // namespace mtc
