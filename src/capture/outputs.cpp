// capture/outputs.cpp — the export mesh and the writers of `mtc capture` (see outputs.h).
#include "capture/outputs.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <utility>

#include "io/bvh_writer.h"
#include "io/gltf_writer.h"
#include "io/image_codec.h"
#include "io/obj_writer.h"
#include "render/overlay.h"

namespace mtc {
namespace capture {

namespace {

Status make_dirs(const std::string& dir) {
  if (dir.empty()) return Status::Error("output folder: empty path");
  std::string cur;
  for (size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!cur.empty() && cur != "/" && ::mkdir(cur.c_str(), 0777) != 0 && errno != EEXIST)
        return Status::Errorf("%s: cannot create folder: %s", cur.c_str(), std::strerror(errno));
    }
    if (i < dir.size()) cur.push_back(dir[i]);
  }
  struct stat sb;
  if (::stat(dir.c_str(), &sb) != 0 || !S_ISDIR(sb.st_mode)) return Status::Errorf("%s: not a folder", dir.c_str());
  return Status::Ok();
}

// Q = C R C with C = diag(1, −1, −1): the local rotation R(θ_j) (model axes) acting on the
// camera-axis rest offsets of io::SkeletonDesc (capture.h); (C R C)_ab = c_a c_b R_ab.
void local_rotation_camera_axes(const double aa[3], float Q[9]) {
  const float v[3] = {float(aa[0]), float(aa[1]), float(aa[2])};
  float R[9];
  io::axis_angle_to_matrix(v, R);
  const float c[3] = {1, -1, -1};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) Q[3 * a + b] = c[a] * c[b] * R[3 * a + b];
}

}  // namespace

// ------------------------------------------------------------------------- the export mesh
Status ExportMesh::init(const Capture& cap) {
  cap_ = &cap;
  body_ = cap.body_model();
  if (body_) return ev_.init(body_);
  // the skeleton's rest joints (θ = 0, t = 0: camera axes, pelvis at 0) carry the proxy mesh
  double psi[fit::kMaxParams] = {};
  rest_joints_.assign(kJoints * 3, 0.0);
  skel_src_.joints(psi, rest_joints_.data());
  build_proxy_();
  return Status::Ok();
}

void ExportMesh::build_proxy_() {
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

int ExportMesh::vertex_count() const { return body_ ? body_->num_vertices() : int(proxy_rest_.size() / 3); }
const int32_t* ExportMesh::triangles() const { return body_ ? body_->triangles() : proxy_tris_.data(); }
int ExportMesh::triangle_count() const { return body_ ? body_->num_triangles() : int(proxy_tris_.size() / 3); }

void ExportMesh::pose(const FrameResult& r, double* out) {
  if (body_) {  // LBS of the body model (model/body_model.h)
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

Status ExportMesh::export_rest(const double* phi, io::SkeletonDesc* skel, io::SkinnedMeshDesc* mesh) {
  const fit::Layout& L = cap_->layout();
  FrameResult* r = new FrameResult;  // rest pose: θ = 0, t = 0, shape PHI
  r->num_shape = L.num_shape;
  for (int k = 0; k < L.num_shape; ++k) r->phi[k] = phi ? phi[k] : 0;
  r->num_expr = L.num_expr;
  std::vector<double> joints(kJoints * 3);
  if (body_) {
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
  std::vector<double> rest(size_t(vertex_count()) * 3);
  pose(*r, rest.data());
  delete r;
  *mesh = io::SkinnedMeshDesc();
  exp_src_.clear();
  if (!body_) {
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
  const model::BodyModel& body = *body_;
  const int T = body.num_triangles();
  const int32_t* tri = body.triangles();
  const int32_t* tuv = body.triangle_uvs();
  const float* uv = body.uvs();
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
          mesh->joints.push_back(uint16_t(body.skin_joints()[4 * v + i]));
          mesh->weights.push_back(body.skin_weights()[4 * v + i]);
        }
      }
      mesh->triangles.push_back(it->second);
    }
  }
  // expression bases as morph targets (camera axes: (x, y, z) -> (x, −y, −z))
  const int E = std::min(cap_->options().morph_targets, body.num_expr());
  const int F = body.num_expr_vertices();
  std::vector<int> slot(size_t(body.num_vertices()), -1);
  for (int i = 0; i < F; ++i) slot[size_t(body.expr_vertices()[i])] = i;
  for (int e = 0; e < E; ++e) {
    mesh->morph_names.push_back(body.expr_name(e));
    std::vector<float> d(exp_src_.size() * 3, 0.f);
    for (size_t i = 0; i < exp_src_.size(); ++i) {
      const int s = slot[size_t(exp_src_[i])];
      if (s < 0) continue;
      const float* b = body.expr_basis() + (size_t(e) * F + size_t(s)) * 3;
      d[3 * i] = b[0], d[3 * i + 1] = -b[1], d[3 * i + 2] = -b[2];
    }
    mesh->morph_deltas.push_back(std::move(d));
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------- the outputs
Status Outputs::open(const OutputOptions& opt, Capture* cap) {
  opt_ = opt;
  cap_ = cap;
  frames_ = 0;
  MTC_TRY(make_dirs(opt.dir));
  if (opt.obj) MTC_TRY(make_dirs(opt.dir + "/obj"));
  if (opt.overlay) MTC_TRY(make_dirs(opt.dir + "/overlay"));
  MTC_TRY(params_.open(opt.dir + "/params.jsonl"));
  std::vector<std::string> names(kJointNames, kJointNames + kJoints);
  MTC_TRY(csv_.open(opt.dir + "/joints.csv", names));
  const PinholeCamera& cam = cap->camera();
  MTC_TRY(export_.init(*cap));
  MTC_TRY(export_.export_rest(nullptr, &skel_, &mesh_));
  const int V = export_.vertex_count();
  posed_.assign(size_t(V) * 3, 0.0);
  obj_pos_.assign(size_t(mesh_.vertex_count()) * 3, 0.f);
  num_phi_ = 0;
  last_morph_.assign(mesh_.morph_names.size(), 0.f);
  if (opt.overlay) {
    MTC_TRY(raster_.init(cam.width, cam.height, V));
    canvas_.reserve(cam.width, cam.height, 3);
    MTC_TRY(avi_.open(opt.dir + "/overlay.avi", cam.width, cam.height, opt.fps > 0 ? opt.fps : kDefaultFps, 90,
                      opt.expected_frames));
    avi_open_ = true;
  }
  motion_ = io::MotionFrames();
  motion_.joint_count = kJoints;
  motion_.fps = opt.fps > 0 ? opt.fps : kDefaultFps;
  motion_.kind = io::RotationKind::Matrix;
  // Motion for BVH/glTF is kept for close(): reserved for the known frame count, or for
  // kMotionReserveFrames when the length is unknown (Y4M on stdin). Reserved, untouched pages
  // cost address space, not RSS (~2.3 KB per frame is touched as frames arrive); a longer
  // stream grows the vectors geometrically (an allocation every time the count doubles).
  const size_t reserve = size_t(opt.expected_frames > 0 ? opt.expected_frames : kMotionReserveFrames);
  motion_.rotations.reserve(reserve * kJoints * 9);
  motion_.morph_count = int(mesh_.morph_names.size());
  motion_.morph_weights.reserve(reserve * mesh_.morph_names.size());
  motion_.root_translation.reserve(reserve * 3);
  last_rot_.assign(kJoints * 9, 0.f);
  for (int j = 0; j < kJoints; ++j) last_rot_[9 * j] = last_rot_[9 * j + 4] = last_rot_[9 * j + 8] = 1;
  last_root_[0] = last_root_[1] = last_root_[2] = 0;
  path_buf_.reserve(opt.dir.size() + 64);
  open_ = true;
  return Status::Ok();
}

Status Outputs::write(const FrameResult& r, const ImageU8& frame) {
  if (!open_) return Status::Error("capture outputs: not open");
  const PinholeCamera& cam = cap_->camera();
  io::FrameParams p;
  p.frame = r.frame;
  p.time_known = opt_.fps > 0;
  p.time = opt_.fps > 0 ? r.frame / opt_.fps : 0;
  p.person = r.person;
  p.width = cam.width;
  p.height = cam.height;
  p.fx = cam.fx, p.fy = cam.fy, p.cx = cam.cx, p.cy = cam.cy;
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) theta_f_[3 * j + a] = float(r.theta[j][a]);
  for (int k = 0; k < r.num_shape; ++k) phi_f_[k] = float(r.phi[k]);
  for (int k = 0; k < r.num_expr; ++k) sigma_f_[k] = float(r.sigma[k]);
  p.theta = theta_f_;
  p.joint_count = kJoints;
  p.phi = phi_f_;
  p.phi_count = r.num_shape;
  p.sigma = sigma_f_;
  p.sigma_count = r.num_expr;
  for (int a = 0; a < 3; ++a) p.t[a] = float(r.t[a]);
  for (int k = 0; k < kParts; ++k) {
    p.confidence[k] = r.confidence[k];
    p.seen[k] = r.seen[k];
  }
  char name[32];
  Status st = params_.write(p);
  if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
  if (r.person) {
    for (int j = 0; j < kJoints; ++j) {
      for (int a = 0; a < 3; ++a) xyz_f_[3 * j + a] = float(r.joints3d[j][a]);
      uv_f_[2 * j] = float(r.joints2d[j][0]);
      uv_f_[2 * j + 1] = float(r.joints2d[j][1]);
    }
    st = csv_.write(r.frame, p.time_known ? p.time : r.frame, xyz_f_, uv_f_);
    if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
    for (int j = 0; j < kJoints; ++j) local_rotation_camera_axes(r.theta[j], &last_rot_[9 * j]);
    for (int a = 0; a < 3; ++a) last_root_[a] = float(r.t[a]);
    num_phi_ = r.num_shape;
    for (int k = 0; k < r.num_shape; ++k) last_phi_[k] = r.phi[k];
    for (size_t k = 0; k < last_morph_.size(); ++k) last_morph_[k] = int(k) < r.num_expr ? float(r.sigma[k]) : 0.f;
  }
  // motion: one entry per frame (a frame without a person holds the last pose)
  motion_.rotations.insert(motion_.rotations.end(), last_rot_.begin(), last_rot_.end());
  motion_.root_translation.insert(motion_.root_translation.end(), last_root_, last_root_ + 3);
  motion_.morph_weights.insert(motion_.morph_weights.end(), last_morph_.begin(), last_morph_.end());
  ++motion_.frame_count;
  if (r.person && (opt_.obj || opt_.overlay)) export_.pose(r, posed_.data());
  if (r.person && opt_.obj) {
    const std::vector<int>& src = export_.export_vertex_source();
    for (size_t i = 0; i < src.size(); ++i)
      for (int c = 0; c < 3; ++c) obj_pos_[3 * i + c] = float(posed_[3 * size_t(src[i]) + c]);
    std::snprintf(name, sizeof name, "/obj/frame_%06d.obj", r.frame);
    path_buf_.assign(opt_.dir);
    path_buf_.append(name);
    io::ObjOptions oo;
    st = io::write_obj(path_buf_, mesh_, obj_pos_.data(), oo);
    if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
  }
  if (opt_.overlay) {
    st = write_overlay(r, frame);
    if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
  }
  ++frames_;
  return Status::Ok();
}

Status Outputs::write_overlay(const FrameResult& r, const ImageU8& frame) {
  canvas_.reset(frame.width(), frame.height(), 3);
  std::memcpy(canvas_.data(), frame.data(), size_t(frame.width()) * frame.height() * 3);
  if (r.person) {
    render::MeshView mv;
    mv.vertices = posed_.data();
    mv.num_vertices = export_.vertex_count();
    mv.triangles = export_.triangles();
    mv.num_triangles = export_.triangle_count();
    MTC_TRY(raster_.rasterize(cap_->camera(), mv));
    render::Rgb body{90, 170, 255};
    MTC_TRY(render::draw_shaded_mesh(&canvas_, raster_, mv, body, 0.6f));
    double pts[kJoints * 2];
    int pairs[(kJoints - 1) * 2];
    for (int j = 0; j < kJoints; ++j) {
      pts[2 * j] = r.joints2d[j][0];
      pts[2 * j + 1] = r.joints2d[j][1];
      if (j > 0) {
        pairs[2 * (j - 1)] = kJointParents[j];
        pairs[2 * (j - 1) + 1] = j;
      }
    }
    render::draw_skeleton(&canvas_, pts, kJoints, pairs, kJoints - 1, render::Rgb{255, 220, 60},
                          render::Rgb{255, 60, 60}, 1.5);
  }
  char name[40];
  std::snprintf(name, sizeof name, "/overlay/frame_%06d.png", r.frame);
  path_buf_.assign(opt_.dir);
  path_buf_.append(name);
  {
    io::StbArenaScope scope(&enc_arena_);
    MTC_TRY(io::write_png(path_buf_, canvas_, &png_file_));
    MTC_TRY(avi_.add(canvas_));
    const size_t need = enc_arena_.last_demand();
    if (need > enc_arena_.capacity()) enc_arena_.reserve(need + need / 4);  // first frame (rare later)
  }
  return Status::Ok();
}

Status Outputs::close() {
  if (!open_) return Status::Ok();
  open_ = false;
  Status first;
  auto keep = [&](Status s) {
    if (!s.ok() && first.ok()) first = s;
  };
  keep(params_.close());
  keep(csv_.close());
  if (avi_open_) keep(avi_.close());
  avi_open_ = false;
  if (motion_.frame_count > 0) {
    // the rest pose with the sequence's shared shape φ (the last fitted frame's)
    keep(export_.export_rest(num_phi_ > 0 ? last_phi_ : nullptr, &skel_, &mesh_));
    io::BvhOptions bo;
    bo.scale = 100;  // centimetres, what Blender's and most BVH importers expect
    bo.camera_to_yup = true;
    keep(io::write_bvh(opt_.dir + "/motion.bvh", skel_, motion_, bo));
    io::GltfOptions go;
    go.camera_to_yup = true;
    go.generator = "mtc capture";
    keep(io::write_glb(opt_.dir + "/motion.glb", skel_, mesh_, &motion_, go));
  }
  return first;
}

std::vector<std::string> Outputs::files() const {
  std::vector<std::string> f = {opt_.dir + "/params.jsonl", opt_.dir + "/joints.csv"};
  if (motion_.frame_count > 0) {
    f.push_back(opt_.dir + "/motion.bvh");
    f.push_back(opt_.dir + "/motion.glb");
  }
  if (opt_.overlay) {
    f.push_back(opt_.dir + "/overlay.avi");
    f.push_back(opt_.dir + "/overlay/");
  }
  if (opt_.obj) f.push_back(opt_.dir + "/obj/");
  return f;
}

}  // namespace capture
}  // namespace mtc
