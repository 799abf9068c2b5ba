// capture/outputs.cpp — the export mesh and the writers of `mtc capture` (see outputs.h).
#include "capture/outputs.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>
#include <utility>

#include "capture/foot_contact.h"
#include "io/bvh_writer.h"
#include "io/gltf_writer.h"
#include "io/image_codec.h"
#include "io/obj_writer.h"
#include "io/text.h"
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

void mul3(const double* A, const double* B, double* O) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) O[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

// Right-handed Y-up (model / world axes) to Unity's left-handed Y-up: x -> −x; a rotation R ->
// S R S with S = diag(−1, 1, 1), i.e. quaternion (x, y, z, w) -> (x, −y, −z, w).
void to_unity(const double R[9], const double p[3], io::VmcBone* b) {
  float Rf[9], q[4];
  for (int k = 0; k < 9; ++k) Rf[k] = float(R[k]);
  io::matrix_to_quaternion(Rf, q);
  b->q[0] = q[0], b->q[1] = -q[1], b->q[2] = -q[2], b->q[3] = q[3];
  b->p[0] = float(-p[0]), b->p[1] = float(p[1]), b->p[2] = float(p[2]);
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

// Removes the files of SUB (a folder of DIR) whose names start with PREFIX and end with one of
// SUFFIXES: an earlier run's per-frame outputs. Other files are left alone.
Status remove_matching(const std::string& dir, const char* prefix, const char* const* suffixes, int n_suffixes) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return Status::Ok();  // no such folder: nothing left from before
  Status st;
  const size_t plen = std::strlen(prefix);
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.compare(0, plen, prefix) != 0) continue;
    bool match = false;
    for (int k = 0; k < n_suffixes; ++k) {
      const size_t sl = std::strlen(suffixes[k]);
      if (name.size() > plen + sl && name.compare(name.size() - sl, sl, suffixes[k]) == 0) match = true;
    }
    if (!match) continue;
    const std::string path = dir + "/" + name;
    if (::unlink(path.c_str()) != 0 && errno != ENOENT && st.ok())
      st = Status::Errorf("%s: cannot remove the earlier run's file: %s", path.c_str(), std::strerror(errno));
  }
  ::closedir(d);
  return st;
}

}  // namespace

// ---------------------------------------------------------------------------- the outputs
Outputs::~Outputs() { unlock_dir_(); }

void Outputs::unlock_dir_() {
  if (lock_fd_ < 0) return;
  ::unlink((opt_.dir + "/.mtc.lock").c_str());  // while still locked: see lock_dir_
  ::close(lock_fd_);                             // closing the descriptor ends the flock
  lock_fd_ = -1;
}

// flock(2) on DIR/.mtc.lock, which holds the holder's pid and is removed by the holder before it
// unlocks. A run that locked a file another run had just removed holds nothing: after the lock it
// checks that the path still names its file (same inode) and otherwise starts again.
Status Outputs::lock_dir_() {
  if (lock_fd_ >= 0) return Status::Ok();
  const std::string path = opt_.dir + "/.mtc.lock";
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0)
      return Status::Errorf("%s: cannot create the folder's lock file: %s", path.c_str(), std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      char buf[32] = {0};
      const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
      ::close(fd);
      if (e != EWOULDBLOCK)
        return Status::Errorf("%s: cannot lock the output folder: %s", path.c_str(), std::strerror(e));
      const long pid = n > 0 ? std::strtol(buf, nullptr, 10) : 0;
      if (pid > 0)
        return Status::Errorf("%s: another mtc (pid %ld) is writing into this folder (lock %s); wait for it or "
                              "choose another -o", opt_.dir.c_str(), pid, path.c_str());
      return Status::Errorf("%s: another mtc is writing into this folder (lock %s); wait for it or choose another -o",
                            opt_.dir.c_str(), path.c_str());
    }
    struct stat held, named;
    if (::fstat(fd, &held) != 0 || ::stat(path.c_str(), &named) != 0 || held.st_ino != named.st_ino ||
        held.st_dev != named.st_dev) {
      ::close(fd);  // the file was removed by the run that held it: lock the new one
      continue;
    }
    char pid[32];
    const int len = std::snprintf(pid, sizeof pid, "%ld\n", long(::getpid()));
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid, size_t(len), 0) != len) {
      const int e = errno;
      ::close(fd);
      return Status::Errorf("%s: cannot write the lock file: %s", path.c_str(), std::strerror(e));
    }
    lock_fd_ = fd;
    return Status::Ok();
  }
  return Status::Errorf("%s: cannot lock the output folder (its lock file keeps being replaced)", path.c_str());
}

Status Outputs::open(const OutputOptions& opt, Capture* cap) {
  try {
    return open_impl_(opt, cap);
  } catch (const std::bad_alloc&) {
    return Status::Errorf("%s: out of memory while opening the outputs (motion kept for %lld frames, %s%s)",
                          opt.dir.c_str(), (long long)(opt.expected_frames > 0 ? opt.expected_frames : kMotionReserveFrames),
                          opt.overlay ? "overlay rasterizer and canvas" : "no overlay", opt.obj ? ", OBJ meshes" : "");
  }
}

Status Outputs::open_impl_(const OutputOptions& opt, Capture* cap) {
  opt_ = opt;
  cap_ = cap;
  frames_ = 0;
  MTC_TRY(make_dirs(opt.dir));
  MTC_TRY(lock_dir_());
  {  // an earlier run's outputs (the files this class writes, and their .tmp)
    static const char* const kFixed[] = {"params.jsonl", "joints.csv", "motion.bvh", "motion.glb", "overlay.avi"};
    for (const char* f : kFixed) {
      for (const char* ext : {"", ".tmp"}) {
        const std::string path = opt.dir + "/" + f + ext;
        if (::unlink(path.c_str()) != 0 && errno != ENOENT)
          return Status::Errorf("%s: cannot remove the earlier run's file: %s", path.c_str(), std::strerror(errno));
      }
    }
    static const char* const kObj[] = {".obj", ".obj.tmp"};
    static const char* const kPng[] = {".png", ".png.tmp"};
    MTC_TRY(remove_matching(opt.dir + "/obj", "frame_", kObj, 2));
    MTC_TRY(remove_matching(opt.dir + "/overlay", "frame_", kPng, 2));
  }
  if (opt.obj) MTC_TRY(make_dirs(opt.dir + "/obj"));
  if (opt.overlay) MTC_TRY(make_dirs(opt.dir + "/overlay"));
  MTC_TRY(params_.open(opt.dir + "/params.jsonl"));
  std::vector<std::string> names(kJointNames, kJointNames + kJoints);
  MTC_TRY(csv_.open(opt.dir + "/joints.csv", names, opt.world));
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
  // Rest heights of the sole points (export_rest: camera axes, pelvis at the origin, y down;
  // the rest body stands on the floor, the mesh's lowest point).
  sole_heights(skel_, mesh_, sole_h_);
  west_.reset();
  contact_.reset();
  samples_.clear();
  if (opt.world) samples_.reserve(reserve);
  build_arkit_map(mesh_.morph_names, &arkit_);
  tex_on_ = opt.texture && cap->has_body_model();
  if (tex_on_) {
    MTC_TRY(tex_.init(mesh_, cam));
    MTC_TRY(TextureBaker::start(&tex_sums_));
  }
  // Only --obj reads the rest mesh per frame; close() builds its own (write_motion_files), so
  // without --obj its ~3 MB (positions, skin, morph targets) are not kept through the run.
  if (!opt.obj) mesh_ = io::SkinnedMeshDesc();
  vmc_on_ = false;
  if (!opt.vmc.empty()) {
    MTC_TRY(vmc_.open(opt.vmc, opt.vmc_bundled, kJoints, kArkitCount));
    vmc_frame_.init(skel_, arkit_);
    vmc_on_ = true;
  }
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
  fill_frame_params(r, cam, theta_f_, phi_f_, sigma_f_, &p);
  WorldFrame W;
  FootSample fs;
  bool contact[kSolePoints] = {false, false, false, false};
  if (opt_.world || vmc_on_) {
    foot_sample(r, sole_h_, &fs);
    west_.add(fs);
    W = west_.current();
    if (opt_.world) {
      samples_.push_back(fs);
      for (int k = 0; k < 9; ++k) world_R_[k] = W.R[k];
      W.translation(world_t_);
      p.world_R = world_R_;
      p.world_t = world_t_;
      p.world_known = W.valid;
      contact_.update(fs, W, 1.0 / motion_.fps, contact);
      for (int q = 0; q < kSolePoints; ++q) p.contact[q] = contact[q];
    }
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
    int8_t jc[kJoints];
    for (int j = 0; j < kJoints; ++j) jc[j] = -1;
    for (int q = 0; q < kSolePoints; ++q) jc[kSoleJoint[q]] = contact[q] ? 1 : 0;
    st = csv_.write(r.frame, p.time_known ? p.time : r.frame, xyz_f_, uv_f_, opt_.world ? jc : nullptr);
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
  if (tex_on_ && r.person) {
    st = tex_.add(&export_, cam, r, frame, posed_.data(), &tex_sums_);
    if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
  }
  if (vmc_on_ && r.person) {
    st = vmc_.send_frame(vmc_frame_.build(r, last_rot_.data(), W, r.frame / motion_.fps));
    if (!st.ok()) return Status::Errorf("frame %d: %s", r.frame, st.message().c_str());
  }
  if (r.person && (opt_.obj || opt_.overlay)) export_.pose(r, posed_.data());
  if (r.person && opt_.obj) {
    std::snprintf(name, sizeof name, "/obj/frame_%06d.obj", r.frame);
    st = write_posed_obj(opt_.dir, name, export_, mesh_, posed_.data(), &obj_pos_, &path_buf_);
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
  if (r.person)
    MTC_TRY(draw_person(&canvas_, &raster_, cap_->camera(), export_, posed_.data(), r, render::Rgb{90, 170, 255},
                        render::Rgb{255, 220, 60}, render::Rgb{255, 60, 60}));
  return write_overlay_frame(opt_.dir, r.frame, canvas_, &png_file_, &avi_, &enc_arena_, &path_buf_);
}

void fill_frame_params(const FrameResult& r, const PinholeCamera& cam, float* theta_f, float* phi_f, float* sigma_f,
                       io::FrameParams* out) {
  io::FrameParams& p = *out;
  p.width = cam.width;
  p.height = cam.height;
  p.fx = cam.fx, p.fy = cam.fy, p.cx = cam.cx, p.cy = cam.cy;
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) theta_f[3 * j + a] = float(r.theta[j][a]);
  for (int k = 0; k < r.num_shape; ++k) phi_f[k] = float(r.phi[k]);
  for (int k = 0; k < r.num_expr; ++k) sigma_f[k] = float(r.sigma[k]);
  p.theta = theta_f;
  p.joint_count = kJoints;
  p.phi = phi_f;
  p.phi_count = r.num_shape;
  p.sigma = sigma_f;
  p.sigma_count = r.num_expr;
  for (int a = 0; a < 3; ++a) p.t[a] = float(r.t[a]);
  for (int k = 0; k < kParts; ++k) {
    p.confidence[k] = r.confidence[k];
    p.seen[k] = r.seen[k];
  }
}

Status write_posed_obj(const std::string& dir, const char* name, const ExportMesh& em, const io::SkinnedMeshDesc& mesh,
                       const double* posed, std::vector<float>* obj_pos, std::string* path) {
  const std::vector<int>& src = em.export_vertex_source();
  for (size_t i = 0; i < src.size(); ++i)
    for (int c = 0; c < 3; ++c) (*obj_pos)[3 * i + c] = float(posed[3 * size_t(src[i]) + c]);
  path->assign(dir);
  path->append(name);
  return io::write_obj(*path, mesh, obj_pos->data(), io::ObjOptions());
}

Status draw_person(ImageU8* canvas, render::Rasterizer* raster, const PinholeCamera& cam, const ExportMesh& em,
                   const double* posed, const FrameResult& r, render::Rgb mesh_colour, render::Rgb bone_colour,
                   render::Rgb joint_colour) {
  render::MeshView mv;
  mv.vertices = posed;
  mv.num_vertices = em.vertex_count();
  mv.triangles = em.triangles();
  mv.num_triangles = em.triangle_count();
  MTC_TRY(raster->rasterize(cam, mv));
  MTC_TRY(render::draw_shaded_mesh(canvas, *raster, mv, mesh_colour, 0.6f));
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
  render::draw_skeleton(canvas, pts, kJoints, pairs, kJoints - 1, bone_colour, joint_colour, 1.5);
  return Status::Ok();
}

Status write_overlay_frame(const std::string& dir, int frame_index, const ImageU8& canvas, io::OutFile* file,
                           io::AviWriter* avi, io::StbArena* arena, std::string* path) {
  char name[40];
  std::snprintf(name, sizeof name, "/overlay/frame_%06d.png", frame_index);
  path->assign(dir);
  path->append(name);
  io::StbArenaScope scope(arena);
  MTC_TRY(io::write_png(*path, canvas, file));
  MTC_TRY(avi->add(canvas));
  const size_t need = arena->last_demand();
  if (need > arena->capacity()) arena->reserve(need + need / 4);  // first frame (rare later)
  return Status::Ok();
}

void sole_heights(const io::SkeletonDesc& skel, const io::SkinnedMeshDesc& mesh, double sole_h[kSolePoints]) {
  double floor_y = -1e300;
  for (size_t v = 0; v < mesh.positions.size() / 3; ++v) floor_y = std::fmax(floor_y, double(mesh.positions[3 * v + 1]));
  std::vector<double> P(kJoints * 3, 0.0);
  for (int j = 1; j < kJoints; ++j)
    for (int c = 0; c < 3; ++c) P[3 * j + c] = P[3 * size_t(kJointParents[j]) + c] + skel.offsets[3 * size_t(j) + c];
  for (int q = 0; q < kSolePoints; ++q) sole_h[q] = std::fmax(0.0, floor_y - P[3 * size_t(kSoleJoint[q]) + 1]);
}

void foot_sample(const FrameResult& r, const double sole_h[kSolePoints], FootSample* s) {
  s->person = r.person;
  if (!r.person) return;
  for (int k = 0; k < 3; ++k) {
    s->pelvis[k] = r.joints3d[0][k];
    s->neck[k] = r.joints3d[model::kNeck][k];
    s->forward[k] = r.rot_global[0][3 * k + 2];  // Rg_0 (0, 0, 1): the model's forward
  }
  // a sole point hangs below its joint by the joint's rest height, along the joint's own
  // model-frame down (0, −1, 0): X − h Rg_j e_y
  for (int q = 0; q < kSolePoints; ++q) {
    const int j = kSoleJoint[q];
    for (int k = 0; k < 3; ++k) s->sole[q][k] = r.joints3d[j][k] - sole_h[q] * r.rot_global[j][3 * k + 1];
  }
}

void VmcFrameBuilder::init(const io::SkeletonDesc& skel, const ArkitMap& arkit) {
  arkit_ = &arkit;
  offsets_.assign(skel.offsets.begin(), skel.offsets.end());
  const double down[3] = {0, 1, 0};  // camera axes
  tpose_rest(skel, down, &tpose_B_);
  bones_.clear();
  bones_.reserve(kJoints);
}

const io::VmcFrame& VmcFrameBuilder::build(const FrameResult& r, const float* local_rot, const WorldFrame& W,
                                           double time) {
  static const double C[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  bones_.clear();
  for (int j = 0; j < kJoints; ++j) {
    if (!is_humanoid_bone(j)) continue;
    double Q[9], BT[9], T[9], Qt[9], A[9], R[9], p[3];
    for (int k = 0; k < 9; ++k) Q[k] = local_rot[9 * size_t(j) + size_t(k)];
    const double* Bj = &tpose_B_[9 * size_t(j)];
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) BT[3 * a + b] = Bj[3 * b + a];
    mul3(Q, BT, T);
    const int par = kJointParents[j];
    io::VmcBone b;
    b.name = joint_name(SkeletonNames::kUnity, j);
    if (par < 0) {
      // world rotation acting on model-axis offsets: R_wc Q'_0 C; position R_wc (t − o)
      mul3(W.R, T, A);
      mul3(A, C, R);
      W.to_world(r.t, p);
    } else {
      mul3(&tpose_B_[9 * size_t(par)], T, Qt);  // B_p Q B_jᵀ, camera axes
      mul3(C, Qt, A);
      mul3(A, C, R);  // model axes
      const float* o = &offsets_[3 * size_t(j)];
      const double* Bp = &tpose_B_[9 * size_t(par)];
      for (int a = 0; a < 3; ++a) {
        const double v = Bp[3 * a] * o[0] + Bp[3 * a + 1] * o[1] + Bp[3 * a + 2] * o[2];
        p[a] = a ? -v : v;  // camera axes -> model axes
      }
    }
    to_unity(R, p, &b);
    bones_.push_back(b);
  }
  arkit_weights(*arkit_, r.sigma, r.num_expr, blend_);
  frame_ = io::VmcFrame();
  frame_.time = time;
  frame_.bones = bones_.data();
  frame_.bone_count = int(bones_.size());
  frame_.blend_names = kArkitNames;
  frame_.blend_values = blend_;
  frame_.blend_count = kArkitCount;
  return frame_;
}

Status TextureBaker::init(const io::SkinnedMeshDesc& mesh, const PinholeCamera& cam, bool compact) {
  const int Ve = mesh.vertex_count(), T = int(mesh.triangles.size() / 3);
  tris_.assign(mesh.triangles.begin(), mesh.triangles.end());
  MTC_TRY(mapper_.init(kSize, kSize, 3, T, tris_.data(), Ve, render::UvView{mesh.uvs.data(), Ve, nullptr}));
  mapper_.make_atlas(&frame_);
  MTC_TRY(raster_.init(cam.width, cam.height, Ve));
  pos_.assign(size_t(Ve) * 3, 0.0);
  replay_ = ImageU8();
  if (compact) replay_.reset(cam.width, cam.height, 3);
  return Status::Ok();
}

Status TextureBaker::start(TextureSums* s, bool compact) {
  *s = TextureSums();
  const size_t N = size_t(kSize) * kSize;
  bool ok = s->sum.allocate(N * 3) && s->n.allocate(N);
  if (compact) ok = ok && s->store.allocate(kFrames) && s->crops.allocate(kCompactBytes);
  if (!ok) {
    *s = TextureSums();
    return Status::Error("--texture: out of memory for a person's texture sums");
  }
  s->compact = compact;
  return Status::Ok();
}

void TextureBaker::pose_(ExportMesh* em, const FrameResult& r, double* posed) {
  em->pose(r, posed);
  const std::vector<int>& src = em->export_vertex_source();
  for (size_t i = 0; i < src.size(); ++i)
    for (int c = 0; c < 3; ++c) pos_[3 * i + size_t(c)] = posed[3 * size_t(src[i]) + size_t(c)];
}

// The pixels Eq. 3.12 reads for the mesh at pos_: a texel's surface point lies on a triangle, whose
// projection (all corners in front of the camera) lies within the box of its corners'; the colour
// is bilinear (the pixel at floor(u - 0.5) and the next, edge-clamped), so the box of every
// vertex's projection, 2 px wider and clipped to the frame, holds every pixel read. A vertex at
// or behind the camera plane (or not finite) gives the whole frame.
void TextureBaker::crop_rect_(const PinholeCamera& cam, int rect[4]) const {
  const int W = cam.width, H = cam.height;
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  const size_t V = pos_.size() / 3;
  for (size_t i = 0; i < V; ++i) {
    const double* X = &pos_[3 * i];
    double uv[2] = {0, 0};
    if (X[2] > 0) cam.project(X, uv);
    if (!(X[2] > 0) || !std::isfinite(uv[0]) || !std::isfinite(uv[1])) {
      rect[0] = rect[1] = 0, rect[2] = W, rect[3] = H;
      return;
    }
    for (int a = 0; a < 2; ++a) lo[a] = std::min(lo[a], uv[a]), hi[a] = std::max(hi[a], uv[a]);
  }
  const int size[2] = {W, H};
  for (int a = 0; a < 2; ++a) {
    const double l = std::floor(std::max(-4.0, std::min(lo[a], double(size[a])))) - 2;
    const double h = std::floor(std::max(-4.0, std::min(hi[a], double(size[a])))) + 3;
    rect[a] = std::max(0, int(l));
    rect[2 + a] = std::min(size[a], int(h));
    if (rect[2 + a] < rect[a]) rect[2 + a] = rect[a];
  }
}

// Eq. 3.12 on the export mesh at pos_, accumulated per texel.
Status TextureBaker::accumulate_(const PinholeCamera& cam, const ImageU8& frame, TextureSums* s) {
  render::MeshView mv{pos_.data(), int(pos_.size() / 3), tris_.data(), int(tris_.size() / 3)};
  MTC_TRY(raster_.rasterize(cam, mv));
  MTC_TRY(mapper_.extract(frame, cam, mv, raster_, &frame_));
  const size_t N = size_t(kSize) * kSize;
  const float* col = frame_.color.data();
  const uint8_t* ok = frame_.valid.data();
  float* sum = s->sum.data();
  uint8_t* n = s->n.data();
  for (size_t i = 0; i < N; ++i) {
    if (!ok[i]) continue;
    for (int c = 0; c < 3; ++c) sum[3 * i + size_t(c)] += col[3 * i + size_t(c)];
    ++n[i];
  }
  return Status::Ok();
}

// Every kStep-th frame with the person, at most kFrames: into the running sums, or into the
// compact store (see TextureSums).
Status TextureBaker::add(ExportMesh* em, const PinholeCamera& cam, const FrameResult& r, const ImageU8& frame,
                         double* posed, TextureSums* s) {
  if (s->extractions >= kFrames || (s->seen++ % kStep) != 0) return Status::Ok();
  if (s->sum.empty()) return Status::Error("--texture: texture sums not started");
  pose_(em, r, posed);
  if (s->compact) {
    int rect[4];
    crop_rect_(cam, rect);
    const size_t row = size_t(rect[2] - rect[0]) * 3, bytes = row * size_t(rect[3] - rect[1]);
    if (s->extractions == 0 && bytes * kFrames > s->crops.size()) {
      // a person this large costs less as running sums from the first extraction
      s->compact = false;
      s->store.release();
      s->crops.release();
    } else if (s->crop_bytes + bytes > s->crops.size()) {
      MTC_TRY(fold(em, cam, posed, s));
      pose_(em, r, posed);
    } else {
      TextureCrop& c = s->store[size_t(s->stored)];
      c.fit = r;
      for (int k = 0; k < 4; ++k) c.rect[k] = rect[k];
      c.offset = s->crop_bytes;
      for (int y = rect[1]; y < rect[3]; ++y)
        std::memcpy(s->crops.data() + c.offset + size_t(y - rect[1]) * row, frame.row(y) + size_t(rect[0]) * 3, row);
      s->crop_bytes += bytes;
      ++s->stored;
      ++s->extractions;
      return Status::Ok();
    }
  }
  MTC_TRY(accumulate_(cam, frame, s));
  ++s->extractions;
  return Status::Ok();
}

Status TextureBaker::fold(ExportMesh* em, const PinholeCamera& cam, double* posed, TextureSums* s) {
  if (!s->compact) return Status::Ok();
  if (s->stored > 0 && (replay_.width() != cam.width || replay_.height() != cam.height))
    return Status::Error("--texture: a compact store without the baker's replay image (init with compact)");
  for (int k = 0; k < s->stored; ++k) {
    const TextureCrop& c = s->store[size_t(k)];
    const size_t row = size_t(c.rect[2] - c.rect[0]) * 3;
    for (int y = c.rect[1]; y < c.rect[3]; ++y)
      std::memcpy(replay_.row(y) + size_t(c.rect[0]) * 3, s->crops.data() + c.offset + size_t(y - c.rect[1]) * row, row);
    pose_(em, c.fit, posed);
    MTC_TRY(accumulate_(cam, replay_, s));
  }
  s->compact = false;
  s->stored = 0;
  s->crop_bytes = 0;
  s->store.release();
  s->crops.release();
  return Status::Ok();
}

// Texels never seen are grown from their neighbours so that bilinear lookups at the edges of
// seen regions and across UV seams stay in colour; what is still empty takes the skin tone
// (parts the video never showed stay neutral rather than borrowing a neighbouring island's colour).
void TextureBaker::bake(const TextureSums& s, std::vector<uint8_t>* jpeg) {
  const int S = kSize;
  const size_t N = size_t(S) * S;
  std::vector<float> c(3 * N, 0.f);
  std::vector<uint8_t> have(N, 0);
  for (size_t i = 0; i < N; ++i)
    if (s.n[i]) {
      for (int k = 0; k < 3; ++k) c[3 * i + size_t(k)] = s.sum[3 * i + size_t(k)] / s.n[i];
      have[i] = 1;
    }
  std::vector<uint8_t> next = have;
  for (int pass = 0; pass < 8; ++pass) {
    bool grew = false;
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const size_t i = size_t(y) * S + size_t(x);
        if (have[i]) continue;
        float acc[3] = {0, 0, 0};
        int n = 0;
        const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
        for (const auto& q : nb) {
          if (q[0] < 0 || q[1] < 0 || q[0] >= S || q[1] >= S) continue;
          const size_t j = size_t(q[1]) * S + size_t(q[0]);
          if (!have[j]) continue;
          for (int k = 0; k < 3; ++k) acc[k] += c[3 * j + size_t(k)];
          ++n;
        }
        if (!n) continue;
        for (int k = 0; k < 3; ++k) c[3 * i + size_t(k)] = acc[k] / n;
        next[i] = 1;
        grew = true;
      }
    have = next;
    if (!grew) break;
  }
  ImageU8 img(S, S, 3);
  static const float skin[3] = {204, 158, 133};
  for (size_t i = 0; i < N; ++i)
    for (int k = 0; k < 3; ++k) {
      const float v = have[i] ? c[3 * i + size_t(k)] : skin[k];
      img.data()[3 * i + size_t(k)] = uint8_t(v < 0 ? 0 : (v > 255 ? 255 : v + 0.5f));
    }
  if (!io::encode_jpeg(img, 90, jpeg).ok()) jpeg->clear();
}

Status write_world_json(const std::string& dir, const WorldFrame& W) {
  std::string s = "{\"schema\":\"mtc.world/0.1\",\"valid\":";
  s.append(W.valid ? "true" : "false");
  s.append(",\"camera_to_world\":{\"R\":[");
  double t[3];
  W.translation(t);
  for (int k = 0; k < 9; ++k) {
    if (k) s.push_back(',');
    io::append_json_double(&s, W.R[k]);
  }
  s.append("],\"t\":[");
  for (int k = 0; k < 3; ++k) {
    if (k) s.push_back(',');
    io::append_json_double(&s, t[k]);
  }
  s.append("]},\"units\":\"m\",\"up\":\"+y\",\"floor\":\"y=0\"}\n");
  return io::write_file_atomic(dir + "/world.json", s.data(), s.size());
}

Status write_motion_files(const OutputOptions& opt, const std::string& stem, ExportMesh* em, const PersonMotion& pm,
                          const WorldFrame& W, const double sole_h[kSolePoints], const ArkitMap& arkit) {
  if (pm.motion->frame_count <= 0) return Status::Ok();
  Status first;
  auto keep = [&](Status s) {
    if (!s.ok() && first.ok()) first = s;
  };
  // the rest pose with the sequence's shared shape φ (the last fitted frame's). Each writer is
  // atomic (PATH.tmp, then rename), so a file that could not be finished, for want of memory
  // or disk, is absent, never cut.
  std::string doing = "building the rest pose";
  const std::string bvh_path = stem + ".bvh", glb_path = stem + ".glb";
  const size_t slash = stem.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : stem.substr(0, slash), base = stem.substr(slash + 1);
  io::SkeletonDesc skel;
  io::SkinnedMeshDesc rest_mesh;
  auto write_motion = [&]() {
    keep(em->export_rest(pm.num_phi > 0 ? pm.phi : nullptr, &skel, &rest_mesh));
    const bool legacy = !opt.world && opt.names == SkeletonNames::kMtc && !opt.tpose && !opt.arkit;
    io::BvhOptions bo;
    bo.scale = opt.bvh_scale;
    bo.camera_to_yup = true;
    io::GltfOptions go;
    go.camera_to_yup = true;
    go.generator = "mtc capture";
    if (legacy) {  // the camera-frame output, written from the recorded motion as it is
      doing = "writing " + base + ".bvh";
      keep(io::write_bvh(bvh_path, skel, *pm.motion, bo));
      doing = "writing " + base + ".glb";
      keep(io::write_glb(glb_path, skel, rest_mesh, pm.motion, go));
      return;
    }
    go.animation_extras = true;
    go.lit = true;
    io::SkeletonDesc sk = skel;
    for (int j = 0; j < kJoints; ++j) sk.names[size_t(j)] = joint_name(opt.names, j);
    io::MotionFrames m = *pm.motion;
    if (opt.world) {
      const int f0 = pm.first_frame;
      if (W.valid && f0 >= 0 && f0 < m.frame_count) {
        const size_t J9 = size_t(kJoints) * 9, M = size_t(m.morph_count);
        for (int f = 0; f < f0; ++f) {  // before the first person: its first pose, where it is first seen
          std::copy_n(&m.rotations[size_t(f0) * J9], J9, &m.rotations[size_t(f) * J9]);
          std::copy_n(&m.root_translation[size_t(f0) * 3], 3, &m.root_translation[size_t(f) * 3]);
          if (M) std::copy_n(&m.morph_weights[size_t(f0) * M], M, &m.morph_weights[size_t(f) * M]);
        }
        // Camera-axes root (capture.h: Q_0 = C R(θ_0) C, t) such that the writers' camera_to_yup
        // gives the world frame: Q_0' = C R_wc Q_0, t' = C R_wc (t − o).
        static const double C[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
        double Mw[9];
        mul3(C, W.R, Mw);
        for (int f = 0; f < m.frame_count; ++f) {
          float* Q = &m.rotations[size_t(f) * J9];
          double Qd[9], O[9];
          for (int k = 0; k < 9; ++k) Qd[k] = Q[k];
          mul3(Mw, Qd, O);
          for (int k = 0; k < 9; ++k) Q[k] = float(O[k]);
          float* t = &m.root_translation[size_t(f) * 3];
          const double v[3] = {t[0] - W.o[0], t[1] - W.o[1], t[2] - W.o[2]};
          for (int a = 0; a < 3; ++a) t[a] = float(Mw[3 * a] * v[0] + Mw[3 * a + 1] * v[1] + Mw[3 * a + 2] * v[2]);
        }
      }
    }
    if (opt.world && opt.plant_feet) {  // feet planted while they touch the floor (foot_contact.h)
      FootPlantReport rep;
      plant_feet(sk, sole_h, FootPlantOptions(), &m, &rep);
    }
    io::SkinnedMeshDesc* mesh = &rest_mesh;
    io::SkinnedMeshDesc arkit_mesh;
    if (opt.arkit && m.morph_count > 0) {
      std::vector<int> names;
      arkit_mesh = rest_mesh;
      arkit_targets(arkit, rest_mesh.morph_deltas, &names, &arkit_mesh.morph_deltas);
      arkit_mesh.morph_names.clear();
      for (int a : names) arkit_mesh.morph_names.push_back(kArkitNames[a]);
      std::vector<float> w(size_t(m.frame_count) * names.size());
      std::vector<double> sigma(size_t(m.morph_count));
      float aw[kArkitCount];
      for (int f = 0; f < m.frame_count; ++f) {
        for (int k = 0; k < m.morph_count; ++k) sigma[size_t(k)] = m.morph_weights[size_t(f) * size_t(m.morph_count) + size_t(k)];
        arkit_weights(arkit, sigma.data(), m.morph_count, aw);
        for (size_t q = 0; q < names.size(); ++q) w[size_t(f) * names.size() + q] = aw[names[q]];
      }
      m.morph_count = int(names.size());
      m.morph_weights.swap(w);
      mesh = &arkit_mesh;
    }
    go.base_color_jpeg = pm.texture_jpeg;
    doing = "writing " + base + ".glb";
    keep(io::write_glb(glb_path, sk, *mesh, &m, go));
    doing = "writing " + base + ".bvh";
    if (opt.names != SkeletonNames::kMtc) {  // fingertips as End Sites, as Mixamo/Unity rigs end
      bo.end_site.assign(size_t(kJoints), false);
      for (int j = 0; j < kJoints; ++j) bo.end_site[size_t(j)] = is_fingertip(j);
    }
    if (opt.tpose) {
      std::vector<double> B;
      const double down[3] = {0, 1, 0};  // camera axes
      tpose_rest(sk, down, &B);
      io::SkeletonDesc skt;
      tpose_offsets(sk, B, &skt);
      tpose_motion(sk, B, &m);
      keep(io::write_bvh(bvh_path, skt, m, bo));
    } else {
      keep(io::write_bvh(bvh_path, sk, m, bo));
    }
  };
  try {
    write_motion();
  } catch (const std::bad_alloc&) {
    keep(Status::Errorf("%s: out of memory while %s (%d frames of motion)", dir.c_str(), doing.c_str(),
                        pm.motion->frame_count));
    ::unlink((bvh_path + ".tmp").c_str());
    ::unlink((glb_path + ".tmp").c_str());
  }
  return first;
}

Status close_frame_streams(io::ParamsWriter* params, io::JointsCsvWriter* csv, io::AviWriter* avi, bool* avi_open) {
  Status first = params->close();
  const Status c = csv->close();
  if (first.ok()) first = c;
  if (*avi_open) {
    const Status a = avi->close();
    if (first.ok()) first = a;
  }
  *avi_open = false;
  return first;
}

Status Outputs::close() {
  if (!open_) return Status::Ok();
  open_ = false;
  Status first = close_frame_streams(&params_, &csv_, &avi_, &avi_open_);
  auto keep = [&](Status s) {
    if (!s.ok() && first.ok()) first = s;
  };
  if (motion_.frame_count > 0) {
    const bool legacy = !opt_.world && opt_.names == SkeletonNames::kMtc && !opt_.tpose && !opt_.arkit;
    PersonMotion pm;
    pm.motion = &motion_;
    pm.phi = last_phi_;
    pm.num_phi = num_phi_;
    WorldFrame W;
    std::vector<uint8_t> jpeg;
    try {
      if (opt_.world) {
        W = estimate_world_frame(samples_);
        keep(write_world_json(opt_.dir, W));
        files_extra_.assign(1, opt_.dir + "/world.json");
        for (size_t f = 0; f < samples_.size() && pm.first_frame < 0; ++f)
          if (samples_[f].person) pm.first_frame = int(f);
      }
      if (!legacy && tex_on_ && tex_sums_.extractions > 0) {
        TextureBaker::bake(tex_sums_, &jpeg);
        pm.texture_jpeg = &jpeg;
      }
    } catch (const std::bad_alloc&) {
      keep(Status::Errorf("%s: out of memory while estimating the world frame or baking the texture (%d frames of motion)",
                          opt_.dir.c_str(), motion_.frame_count));
    }
    keep(write_motion_files(opt_, opt_.dir + "/motion", &export_, pm, W, sole_h_, arkit_));
  }
  unlock_dir_();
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
  f.insert(f.end(), files_extra_.begin(), files_extra_.end());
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
