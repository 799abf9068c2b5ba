// capture/capture.cpp — stage 1 → adapter → stage 2 → stage 3 (see capture.h for frames and units).
#include "capture/capture.h"

#include <time.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <utility>

#include "core/timing.h"
#include "fit/from_measurements.h"

namespace mtc {
namespace capture {

namespace {

using Clock = std::chrono::steady_clock;

float clamp01(float v) { return v < 0 ? 0 : (v > 1 ? 1 : v); }

}  // namespace

Status Capture::init(const CaptureOptions& opt, int width, int height, ThreadPool* pool) {
  return init(opt, width, height, pool, pool);
}

Status Capture::init(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23) {
  return init_(opt, width, height, pool1, pool23, nullptr);
}

Status Capture::init_shared(const Capture& src, ThreadPool* pool1, ThreadPool* pool23, bool detector) {
  if (src.cam_.width <= 0) return Status::Error("capture: init_shared() from a capture that was not initialised");
  share_detector_ = detector;
  MTC_TRY(init_(src.opt_, src.cam_.width, src.cam_.height, pool1, pool23, &src));
  if (!detector) set_person_search(false);
  return Status::Ok();
}

Status Capture::init_(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23,
                      const Capture* share) {
  opt_ = opt;
  pool1_ = pool1, pool23_ = pool23;
  if (width <= 0 || height <= 0) return Status::Errorf("capture: frame size %dx%d", width, height);
  if (opt.model != "body" && opt.model != "skeleton")
    return Status::Errorf("model '%s': expected body or skeleton", opt.model.c_str());
  cam_ = PinholeCamera::default_for(width, height, opt.focal_px);
  measure::FrontendOptions fo;
  fo.models_dir = opt.models_dir;
  fo.body_net = opt.body_net;
  fo.hands = opt.hands;
  fo.face = opt.face;
  fo.tracking = opt.video;
  if (opt.fps > 0) fo.fps = opt.fps;
  if (share) {
    MTC_TRY(fe_.init_shared(share->fe_, pool1, share_detector_));
  } else {
    MTC_TRY(fe_.init(fo, pool1));
  }
  use_body_ = opt.model == "body";
  if (use_body_ && share) {
    model_ = share->model_;  // read-only after loading: one copy for every person
    MTC_TRY(model_src_.init(model_));
    MTC_TRY(ev_.init(model_));
    MTC_TRY(fin_ev_.init(model_));
    src_ = &model_src_;
  } else if (use_body_) {
    const std::string path = opt.model_file.empty() ? opt.models_dir + "/body.mtcmodel" : opt.model_file;
    if (nn::is_embedded_path(path)) {  // linked in (make EMBED=1): no file access
      const mtc_embedded_net* e = nn::find_embedded_file(path);
      if (!e) return Status::Error(path + ": not linked into this build (embedded: " + nn::embedded_names() + ")");
      MTC_TRY(model::BodyModel::load_memory(e->data, size_t(*e->size), path, &body_));
    } else {
      MTC_TRY(model::BodyModel::load_file(path, &body_));
    }
    MTC_TRY(model_src_.init(&body_));
    MTC_TRY(ev_.init(&body_));
    MTC_TRY(fin_ev_.init(&body_));
    src_ = &model_src_;
  } else {
    src_ = &skel_src_;
  }
  const fit::Layout& L = src_->layout();
  if (L.num_joints != kJoints) return Status::Errorf("capture: model has %d joints, expected %d", L.num_joints, kJoints);
  if (L.num_shape > 30 || L.num_expr > 200)
    return Status::Errorf("capture: model has %d shape / %d expression coefficients, at most 30 / 200", L.num_shape,
                          L.num_expr);
  MTC_TRY(fitter_.init(src_, cam_));
  // rest joints (θ = 0, t = 0: camera axes, pelvis at 0) and the parent table check: a joint's
  // distance to its parent is the same in any pose (rigid bones).
  double psi[fit::kMaxParams] = {};
  rest_joints_.assign(kJoints * 3, 0.0);
  double posed[kJoints * 3];
  for (int pass = 0; pass < 2; ++pass) {
    for (int d = 0; d < 186; ++d) psi[d] = pass == 0 ? 0 : 0.3 * std::sin(1.7 * d + 0.4);
    psi[L.col_t() + 2] = pass == 0 ? 0 : 3;
    if (use_body_) {
      to_params(psi, &params_);
      ev_.joints(params_, pass == 0 ? rest_joints_.data() : posed, nullptr);
    } else {
      skel_src_.joints(psi, pass == 0 ? rest_joints_.data() : posed);
    }
  }
  for (int j = 1; j < kJoints; ++j) {
    const int p = kJointParents[j];
    double a = 0, b = 0;
    for (int c = 0; c < 3; ++c) {
      a += std::pow(posed[3 * j + c] - posed[3 * p + c], 2);
      b += std::pow(rest_joints_[3 * j + c] - rest_joints_[3 * p + c], 2);
    }
    if (std::fabs(std::sqrt(a) - std::sqrt(b)) > 1e-6)
      return Status::Errorf("capture: joint %s is not a child of %s in the fitted model", kJointNames[j],
                            kJointNames[p]);
  }
  if (!use_body_) build_proxy_mesh();
  // Stage 3 (Sec. 3.4): on video with the body model; it plans its buffers for this frame size.
  track_on_ = opt.track && opt.video && use_body_;
  if (track_on_ && share && share->track_on_) {
    // Stage 3 keeps no state between refine() calls (I_i and Ψ_i^+ are this Capture's): one
    // tracker's buffers serve every person whose back() runs in turn (capture/people.h).
    trk_ = share->trk_;
    prev_frame_.reserve(width, height, 3);
  } else if (track_on_) {
    MTC_TRY(tracker_.init(&body_, L, cam_, width, height, opt.track_options, pool23).prepend("capture: stage 3: "));
    prev_frame_.reserve(width, height, 3);
  }
  reset();
  return Status::Ok();
}

void Capture::to_params(const double* psi, model::Params* p) const {
  const fit::Layout& L = src_->layout();
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) p->theta[j][a] = psi[3 * j + a];
  for (int k = 0; k < L.num_shape; ++k) p->phi[k] = psi[L.col_phi(k)];
  for (int k = 0; k < L.num_expr; ++k) p->sigma[k] = psi[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) p->t[a] = psi[L.col_t() + a];
}

void Capture::reset() {
  fe_.reset();
  std::memset(psi_, 0, sizeof psi_);
  std::memset(phi_sum_, 0, sizeof phi_sum_);
  shape_count_ = 0;
  have_prev_ = false;
  have_track_prev_ = false;
}

void Capture::build_proxy_mesh() {
  // Skeleton model only. Per bone (parent p -> joint j) an octahedron, tips at both joints, a
  // square ring at 20 % of the bone of radius 12 % of its length (4 mm .. 4 cm), skinned to p;
  // the head one more above the neck->head bone. UV u = bone / bones, v along the bone.
  proxy_rest_.clear();
  proxy_joint_.clear();
  proxy_tris_.clear();
  proxy_uv_.clear();
  const int bones = kJoints;
  int b = 0;
  auto add_bone = [&](const double* a, const double* c, int joint) {
    double d[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (len < 1e-6) return;
    for (double& v : d) v /= len;
    double h[3] = {1, 0, 0};
    if (std::fabs(d[0]) > 0.8) h[0] = 0, h[1] = 1;
    double u[3] = {d[1] * h[2] - d[2] * h[1], d[2] * h[0] - d[0] * h[2], d[0] * h[1] - d[1] * h[0]};
    const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (double& v : u) v /= un;
    const double w[3] = {d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]};
    double r = 0.12 * len;
    r = r < 0.004 ? 0.004 : (r > 0.04 ? 0.04 : r);
    const int32_t v0 = int32_t(proxy_rest_.size() / 3);
    const float tu = (b + 0.5f) / float(bones);
    auto vert = [&](double x, double y, double z, float tv) {
      proxy_rest_.push_back(x);
      proxy_rest_.push_back(y);
      proxy_rest_.push_back(z);
      proxy_uv_.push_back(tu);
      proxy_uv_.push_back(tv);
      proxy_joint_.push_back(joint);
    };
    vert(a[0], a[1], a[2], 0.f);
    const double s = 0.2 * len;
    for (int k = 0; k < 4; ++k) {
      const double cs = k == 0 ? 1 : (k == 2 ? -1 : 0), sn = k == 1 ? 1 : (k == 3 ? -1 : 0);
      vert(a[0] + s * d[0] + r * (cs * u[0] + sn * w[0]), a[1] + s * d[1] + r * (cs * u[1] + sn * w[1]),
           a[2] + s * d[2] + r * (cs * u[2] + sn * w[2]), 0.2f);
    }
    vert(c[0], c[1], c[2], 1.f);
    for (int k = 0; k < 4; ++k) {
      const int32_t r0 = v0 + 1 + k, r1 = v0 + 1 + (k + 1) % 4;
      const int32_t t[6] = {v0, r1, r0, v0 + 5, r0, r1};
      proxy_tris_.insert(proxy_tris_.end(), t, t + 6);
    }
    ++b;
  };
  for (int j = 1; j < kJoints; ++j) add_bone(&rest_joints_[3 * kJointParents[j]], &rest_joints_[3 * j], kJointParents[j]);
  const double* n = &rest_joints_[3 * 12];
  const double* h = &rest_joints_[3 * 15];
  const double d[3] = {h[0] - n[0], h[1] - n[1], h[2] - n[2]};
  const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  const double top[3] = {h[0] + 0.2 * d[0] / len, h[1] + 0.2 * d[1] / len, h[2] + 0.2 * d[2] / len};
  add_bone(h, top, 15);
}

int Capture::render_vertex_count() const {
  return use_body_ ? model_->num_vertices() : int(proxy_rest_.size() / 3);
}
const int32_t* Capture::render_triangles() const { return use_body_ ? model_->triangles() : proxy_tris_.data(); }
int Capture::render_triangle_count() const {
  return use_body_ ? model_->num_triangles() : int(proxy_tris_.size() / 3);
}

void Capture::pose_mesh(const FrameResult& r, double* out) {
  if (use_body_) {  // LBS of the body model (model/body_model.h)
    for (int j = 0; j < kJoints; ++j)
      for (int a = 0; a < 3; ++a) params_.theta[j][a] = r.theta[j][a];
    for (int k = 0; k < r.num_shape; ++k) params_.phi[k] = r.phi[k];
    for (int k = 0; k < r.num_expr; ++k) params_.sigma[k] = r.sigma[k];
    for (int a = 0; a < 3; ++a) params_.t[a] = r.t[a];
    ev_.vertices(params_, out, nullptr, 0, nullptr);
    return;
  }
  // proxy: one influence, X = Rg_j C (x − J_j) + T_j with x − J_j the rest offset in camera
  // axes and C = diag(1, −1, −1) taking it to model axes (model/body_model.h).
  const int V = int(proxy_rest_.size() / 3);
  for (int v = 0; v < V; ++v) {
    const int j = proxy_joint_[v];
    const double* J = &rest_joints_[3 * j];
    const double o[3] = {proxy_rest_[3 * v] - J[0], -(proxy_rest_[3 * v + 1] - J[1]), -(proxy_rest_[3 * v + 2] - J[2])};
    const double* R = r.rot_global[j];
    for (int c = 0; c < 3; ++c)
      out[3 * v + c] = R[3 * c] * o[0] + R[3 * c + 1] * o[1] + R[3 * c + 2] * o[2] + r.joints3d[j][c];
  }
}

Status Capture::export_rest(const double* phi, io::SkeletonDesc* skel, io::SkinnedMeshDesc* mesh) {
  const fit::Layout& L = src_->layout();
  FrameResult* r = new FrameResult;  // rest pose: θ = 0, t = 0, shape PHI
  r->num_shape = L.num_shape;
  for (int k = 0; k < L.num_shape; ++k) r->phi[k] = phi ? phi[k] : 0;
  r->num_expr = L.num_expr;
  std::vector<double> joints(kJoints * 3);
  if (use_body_) {
    model::Params p;
    for (int k = 0; k < L.num_shape; ++k) p.phi[k] = r->phi[k];
    ev_.joints(p, joints.data(), nullptr);
  } else {
    double psi[fit::kMaxParams] = {};
    for (int k = 0; k < L.num_shape; ++k) psi[L.col_phi(k)] = r->phi[k];
    skel_src_.joints(psi, joints.data());
  }
  skel->names.assign(kJointNames, kJointNames + kJoints);
  skel->parents.assign(kJointParents, kJointParents + kJoints);
  skel->offsets.assign(kJoints * 3, 0.f);
  for (int j = 1; j < kJoints; ++j)
    for (int c = 0; c < 3; ++c)
      skel->offsets[3 * j + c] = float(joints[3 * j + c] - joints[3 * kJointParents[j] + c]);
  for (int j = 0; j < kJoints; ++j) {
    for (int c = 0; c < 3; ++c) r->joints3d[j][c] = joints[3 * j + c];
    r->rot_global[j][0] = 1, r->rot_global[j][4] = -1, r->rot_global[j][8] = -1;  // Rg = C
  }
  std::vector<double> rest(size_t(render_vertex_count()) * 3);
  pose_mesh(*r, rest.data());
  delete r;
  *mesh = io::SkinnedMeshDesc();
  exp_src_.clear();
  if (!use_body_) {
    const int V = int(proxy_rest_.size() / 3);
    for (int v = 0; v < V; ++v) {
      for (int c = 0; c < 3; ++c) mesh->positions.push_back(float(rest[3 * v + c]));
      mesh->uvs.push_back(proxy_uv_[2 * v]);
      mesh->uvs.push_back(proxy_uv_[2 * v + 1]);
      for (int k = 0; k < 4; ++k) mesh->joints.push_back(uint16_t(k == 0 ? proxy_joint_[v] : 0));
      for (int k = 0; k < 4; ++k) mesh->weights.push_back(k == 0 ? 1.f : 0.f);
      exp_src_.push_back(v);
    }
    mesh->triangles.assign(proxy_tris_.begin(), proxy_tris_.end());
    return Status::Ok();
  }
  // body model: split vertices so each (vertex, uv) pair is one glTF/OBJ vertex
  const int T = model_->num_triangles();
  const int32_t* tri = model_->triangles();
  const int32_t* tuv = model_->triangle_uvs();
  const float* uv = model_->uvs();
  std::map<std::pair<int, int>, uint32_t> id;
  for (int t = 0; t < T; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = tri[3 * t + k], u = tuv[3 * t + k];
      auto it = id.find({v, u});
      if (it == id.end()) {
        it = id.emplace(std::make_pair(v, u), uint32_t(exp_src_.size())).first;
        exp_src_.push_back(v);
        for (int c = 0; c < 3; ++c) mesh->positions.push_back(float(rest[3 * v + c]));
        mesh->uvs.push_back(uv[2 * u]);
        mesh->uvs.push_back(1.f - uv[2 * u + 1]);  // model: v up (OBJ); io: v down
        for (int i = 0; i < 4; ++i) {
          mesh->joints.push_back(uint16_t(model_->skin_joints()[4 * v + i]));
          mesh->weights.push_back(model_->skin_weights()[4 * v + i]);
        }
      }
      mesh->triangles.push_back(it->second);
    }
  }
  // expression bases as morph targets (camera axes: (x, y, z) -> (x, −y, −z))
  const int E = std::min(opt_.morph_targets, model_->num_expr());
  const int F = model_->num_expr_vertices();
  std::vector<int> slot(size_t(model_->num_vertices()), -1);
  for (int i = 0; i < F; ++i) slot[size_t(model_->expr_vertices()[i])] = i;
  for (int e = 0; e < E; ++e) {
    mesh->morph_names.push_back(model_->expr_name(e));
    std::vector<float> d(exp_src_.size() * 3, 0.f);
    for (size_t i = 0; i < exp_src_.size(); ++i) {
      const int s = slot[size_t(exp_src_[i])];
      if (s < 0) continue;
      const float* b = model_->expr_basis() + (size_t(e) * F + size_t(s)) * 3;
      d[3 * i] = b[0], d[3 * i + 1] = -b[1], d[3 * i + 2] = -b[2];
    }
    mesh->morph_deltas.push_back(std::move(d));
  }
  return Status::Ok();
}

Status Capture::process(const ImageU8& frame, int frame_index, FrameResult* out) {
  Status st = front(frame, frame_index, &front_);
  if (st.ok()) return back(frame, front_, out);
  std::memset(static_cast<void*>(out), 0, sizeof *out);
  out->frame = frame_index;
  return st;
}

Status Capture::check_frame_(const ImageU8& frame, int frame_index) const {
  if (frame.width() != cam_.width || frame.height() != cam_.height || frame.channels() != 3)
    return Status::Errorf("frame %d: %dx%dx%d, expected %dx%dx3 (the size the capture was set up for)", frame_index,
                          frame.width(), frame.height(), frame.channels(), cam_.width, cam_.height);
  return Status::Ok();
}

Status Capture::front(const ImageU8& frame, int frame_index, FrontResult* fr) {
  MTC_TRY(measure(frame, frame_index, fr));
  return fit(frame_index, fr);
}

void Capture::restart_fit() {
  std::memset(psi_, 0, sizeof psi_);
  std::memset(phi_sum_, 0, sizeof phi_sum_);
  shape_count_ = 0;
  have_prev_ = false;
  have_track_prev_ = false;
}

void Capture::seed_body_roi(const measure::RotatedRect& roi) {
  reset();
  fe_.seed_body_roi(roi);
}

Status Capture::measure(const ImageU8& frame, int frame_index, FrontResult* fr) {
  FrameResult* out = &fr->r;
  std::memset(static_cast<void*>(out), 0, sizeof *out);
  out->frame = frame_index;
  MTC_TRY(check_frame_(frame, frame_index));
  // Stage 1
  const auto t0 = Clock::now();
  const double c0 = thread_cpu_ms();
  Status st = fe_.process(frame, frame_index, &fr->meas);
  if (!st.ok()) return Status::Errorf("frame %d: stage 1: %s", frame_index, st.message().c_str());
  if (!opt_.video) fe_.reset();
  out->stage1_times = fe_.times();
  out->ms_stage1 = ms_since(t0);
  out->cpu_stage1 = thread_cpu_ms() - c0;
  const measure::Measurements& m = fr->meas;
  // confidences and seen flags (io::Part order: body, left hand, right hand, face, feet)
  out->seen[0] = m.body_found;
  out->confidence[0] = m.body_found ? clamp01(m.body_flag) : 0.f;
  for (int s = 0; s < 2; ++s) {
    out->seen[1 + s] = m.hand[s].found;
    out->confidence[1 + s] = m.hand[s].found ? clamp01(m.hand[s].flag) : 0.f;
  }
  out->seen[3] = m.face_found;
  out->confidence[3] = m.face_found ? clamp01(m.face_flag) : 0.f;
  return Status::Ok();
}

Status Capture::fit(int frame_index, FrontResult* fr) {
  FrameResult* out = &fr->r;
  const measure::Measurements& m = fr->meas;
  for (int s = 0; s < 2; ++s) {  // stage 1's hands as they are now (a caller may have dropped one)
    out->seen[1 + s] = m.hand[s].found;
    out->confidence[1 + s] = m.hand[s].found ? clamp01(m.hand[s].flag) : 0.f;
  }
  if (!m.body_found) {
    have_prev_ = false;  // the next person starts cold (shape φ stays shared); back() restarts stage 3
    return Status::Ok();
  }
  // Measurements -> stage 2's observations
  const auto t1 = Clock::now();
  fit::frame_from_measurements(m, src_->layout(), &fr->ff);
  if (opt_.upper_body) fr->ff.upper_body = true;
  float feet = 0;
  if (!fr->ff.upper_body)
    for (int s = 0; s < 2; ++s) feet = std::fmax(feet, std::fmin(m.foot[s].heel.conf, m.foot[s].toe.conf));
  out->confidence[4] = clamp01(feet);
  out->seen[4] = !fr->ff.upper_body && feet >= 0.5f;
  return fit_stage2_(frame_index, t1, fr);
}

Status Capture::process_measured(const ImageU8& frame, int frame_index, const fit::FitFrame& ff, FrameResult* out) {
  FrontResult* fr = &front_;
  std::memset(static_cast<void*>(&fr->r), 0, sizeof fr->r);
  fr->r.frame = frame_index;
  MTC_TRY(check_frame_(frame, frame_index));
  fr->r.seen[0] = true;
  fr->r.confidence[0] = 1;
  fr->ff = ff;
  if (opt_.upper_body) fr->ff.upper_body = true;
  MTC_TRY(fit_stage2_(frame_index, Clock::now(), fr));
  return back(frame, *fr, out);
}

Status Capture::fit_stage2_(int frame_index, std::chrono::steady_clock::time_point t1, FrontResult* fr) {
  // Stage 2: cold after a gap, warm from the previous frame otherwise; φ averaged over the
  // first shape_frames fitted frames, then held (Section 3.3.2, "shared over the sequence").
  FrameResult* out = &fr->r;
  Status st;
  const double c1 = thread_cpu_ms();
  const fit::Layout& L = src_->layout();
  const int S = L.num_shape, cphi = L.col_phi(0);
  fit::FitOptions o = fit_opt_;
  o.estimate_shape = shape_count_ < opt_.shape_frames;
  fit::FitReport rep;
  if (!have_prev_) {
    for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
    for (int k = 0; k < L.num_expr; ++k) psi_[L.col_sigma(k)] = 0;
    st = fitter_.fit_cold(fr->ff, o, psi_, &rep);
  } else {
    st = fitter_.fit_warm(fr->ff, o, psi_, &rep);
    if (st.ok() && !rep.converged && rep.rms_reproj_px > 20) {  // lost: restart from scratch
      for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
      st = fitter_.fit_cold(fr->ff, o, psi_, &rep);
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
  std::memcpy(fr->psi, psi_, sizeof fr->psi);
  out->person = true;
  out->rms_reproj_px = rep.rms_reproj_px;
  if (!track_on_) finish_(fr->psi, out);  // the skeleton source is stage 2's: its joints are taken here
  out->ms_stage2 = ms_since(t1);
  out->cpu_stage2 = thread_cpu_ms() - c1;
  return Status::Ok();
}

Status Capture::back(const ImageU8& frame, const FrontResult& fr, FrameResult* out) {
  std::memcpy(static_cast<void*>(out), &fr.r, sizeof *out);
  const int frame_index = fr.r.frame;
  MTC_TRY(check_frame_(frame, frame_index));
  if (!fr.r.person) {
    have_track_prev_ = false;  // stage 3 restarts (Ψ^+ = Ψ) at the next person
    return Status::Ok();
  }
  if (!track_on_) return Status::Ok();  // front() finished the frame
  // Stage 3: Ψ_{i+1}^+ from Ψ_i^+, I_i, I_{i+1} and stage 2's Ψ_{i+1} (Eqs. 3.12–3.16). The first
  // tracked frame of a clip takes Ψ^+ = Ψ.
  const fit::Layout& L = src_->layout();
  const auto t2 = Clock::now();
  const double c2 = thread_cpu_ms();
  to_params(fr.psi, &stage2_);
  plus_ = stage2_;
  if (have_track_prev_) {
    track::TrackReport trep;
    Status st = trk_->refine(prev_frame_, prev_plus_, frame, stage2_, &fr.ff, &plus_, &trep);
    if (!st.ok()) return Status::Errorf("frame %d: stage 3: %s", frame_index, st.message().c_str());
    out->tracked = trep.refined;
    out->track_vertices = trep.tex_vertices;
    out->track_half_res_flows = trep.half_res_flows;
  }
  prev_plus_ = plus_;
  prev_frame_.reset(frame.width(), frame.height(), 3);
  std::memcpy(prev_frame_.data(), frame.data(), sizeof(uint8_t) * frame.stride() * size_t(frame.height()));
  have_track_prev_ = true;
  double psi_plus[fit::kMaxParams];
  std::memcpy(psi_plus, fr.psi, sizeof psi_plus);
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) psi_plus[3 * j + a] = plus_.theta[j][a];
  for (int a = 0; a < 3; ++a) psi_plus[L.col_t() + a] = plus_.t[a];
  finish_(psi_plus, out);
  out->ms_stage3 = ms_since(t2);
  out->cpu_stage3 = thread_cpu_ms() - c2;
  return Status::Ok();
}

void Capture::finish_(const double* psi_out, FrameResult* out) {
  const fit::Layout& L = src_->layout();
  const int S = L.num_shape, cphi = L.col_phi(0);
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) out->theta[j][a] = psi_out[3 * j + a];
  out->num_shape = S;
  for (int k = 0; k < S; ++k) out->phi[k] = psi_out[cphi + k];
  out->num_expr = L.num_expr;
  for (int k = 0; k < L.num_expr; ++k) out->sigma[k] = psi_out[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) out->t[a] = psi_out[L.col_t() + a];
  if (use_body_) {
    to_params(psi_out, &final_);
    fin_ev_.joints(final_, &out->joints3d[0][0], nullptr);
    std::memcpy(out->rot_global, fin_ev_.global_rotations(), sizeof out->rot_global);
  } else {
    skel_src_.joints(psi_out, &out->joints3d[0][0]);
    for (int j = 0; j < kJoints; ++j) skel_src_.joint_rotation(psi_out, j, out->rot_global[j]);
  }
  for (int j = 0; j < kJoints; ++j) {
    if (out->joints3d[j][2] > 1e-6) {
      cam_.project(out->joints3d[j], out->joints2d[j]);
    } else {
      out->joints2d[j][0] = out->joints2d[j][1] = NAN;
    }
  }
}

}  // namespace capture
}  // namespace mtc
