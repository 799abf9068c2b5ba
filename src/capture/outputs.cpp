// capture/outputs.cpp — writers of `mtc capture` (see outputs.h).
#include "capture/outputs.h"

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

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
  MTC_TRY(cap->export_rest(nullptr, &skel_, &mesh_));
  const int V = cap->render_vertex_count();
  posed_.assign(size_t(V) * 3, 0.0);
  obj_pos_.assign(size_t(mesh_.vertex_count()) * 3, 0.f);
  num_phi_ = 0;
  last_morph_.assign(mesh_.morph_names.size(), 0.f);
  if (opt.overlay) {
    MTC_TRY(raster_.init(cam.width, cam.height, V));
    canvas_.reserve(cam.width, cam.height, 3);
    MTC_TRY(avi_.open(opt.dir + "/overlay.avi", cam.width, cam.height, opt.fps > 0 ? opt.fps : 30, 90,
                      opt.expected_frames));
    avi_open_ = true;
  }
  motion_ = io::MotionFrames();
  motion_.joint_count = kJoints;
  motion_.fps = opt.fps > 0 ? opt.fps : 30;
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
  if (r.person && (opt_.obj || opt_.overlay)) cap_->pose_mesh(r, posed_.data());
  if (r.person && opt_.obj) {
    const std::vector<int>& src = cap_->export_vertex_source();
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
    mv.num_vertices = cap_->render_vertex_count();
    mv.triangles = cap_->render_triangles();
    mv.num_triangles = cap_->render_triangle_count();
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
    keep(cap_->export_rest(num_phi_ > 0 ? last_phi_ : nullptr, &skel_, &mesh_));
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

namespace mtc {
namespace capture {

void bvh_local_rotation(const double aa[3], float Q[9]) { local_rotation_camera_axes(aa, Q); }
Status make_output_dirs(const std::string& dir) { return make_dirs(dir); }

}  // namespace capture
}  // namespace mtc
