// capture/people_outputs.cpp — see people_outputs.h.
#include "capture/people_outputs.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <new>

#include "io/image_codec.h"
#include "io/obj_writer.h"
#include "render/overlay.h"

namespace mtc {
namespace capture {

Status PeopleOutputs::open(const OutputOptions& opt, Capture* cap) {
  opt_ = opt;
  cap_ = cap;
  frames_ = 0;
  tracks_.clear();
  MTC_TRY(make_output_dirs(opt.dir));
  if (opt.obj) MTC_TRY(make_output_dirs(opt.dir + "/obj"));
  if (opt.overlay) MTC_TRY(make_output_dirs(opt.dir + "/overlay"));
  MTC_TRY(params_.open(opt.dir + "/params.jsonl"));
  std::vector<std::string> names(kJointNames, kJointNames + kJoints);
  MTC_TRY(csv_.open_people(opt.dir + "/joints.csv", names, opt.world));
  const PinholeCamera& cam = cap->camera();
  MTC_TRY(export_.init(*cap));
  MTC_TRY(export_.export_rest(nullptr, &skel_, &mesh_));
  const int V = export_.vertex_count();
  tex_on_ = opt.texture && cap->has_body_model();
  if (opt.obj || opt.overlay || tex_on_) posed_.assign(size_t(V) * 3, 0.0);
  if (opt.obj) obj_pos_.assign(size_t(mesh_.vertex_count()) * 3, 0.f);
  if (opt.overlay) {
    MTC_TRY(raster_.init(cam.width, cam.height, V));
    canvas_.reserve(cam.width, cam.height, 3);
    MTC_TRY(avi_.open(opt.dir + "/overlay.avi", cam.width, cam.height, opt.fps > 0 ? opt.fps : 30, 90,
                      opt.expected_frames));
    avi_open_ = true;
  }
  sole_heights(skel_, mesh_, sole_h_);
  build_arkit_map(mesh_.morph_names, &arkit_);
  morph_count_ = mesh_.morph_names.size();
  if (tex_on_) MTC_TRY(tex_.init(mesh_, cam, true));  // compact stores: each person's crops, summed at the end
  vmc_on_ = false;
  vmc_id_ = -1;
  vmc_last_ = -1;
  vmc_ids_.clear();
  if (!opt.vmc.empty()) {
    MTC_TRY(vmc_.open(opt.vmc, opt.vmc_bundled, kJoints, kArkitCount));
    vmc_frame_.init(skel_, arkit_);
    vmc_ids_.reserve(64);
    vmc_on_ = true;
  }
  // Only --obj reads the rest mesh per frame; close() builds its own (write_motion_files), so
  // without --obj its ~4 MB (positions, skin, morph targets) are not kept through the run.
  if (!opt.obj) mesh_ = io::SkinnedMeshDesc();
  samples_.clear();
  west_.reset();
  if (opt.world) samples_.reserve(size_t(std::max<int64_t>(opt.expected_frames, 1)) * 2);
  rest_rot_.assign(kJoints * 9, 0.f);
  for (int j = 0; j < kJoints; ++j) rest_rot_[9 * j] = rest_rot_[9 * j + 4] = rest_rot_[9 * j + 8] = 1;
  tracks_.reserve(64);
  path_buf_.reserve(opt.dir.size() + 64);
  open_ = true;
  return Status::Ok();
}

PeopleOutputs::Track* PeopleOutputs::track_(int id) {
  for (auto& t : tracks_)
    if (t->id == id) return t.get();
  std::unique_ptr<Track> t(new Track);
  t->id = id;
  io::MotionFrames& m = t->motion;
  m.joint_count = kJoints;
  m.fps = opt_.fps > 0 ? opt_.fps : 30;
  m.kind = io::RotationKind::Matrix;
  m.morph_count = int(morph_count_);
  const size_t reserve = size_t(std::max<int64_t>(opt_.expected_frames, frames_ + 1));
  m.rotations.reserve(reserve * kJoints * 9);
  m.root_translation.reserve(reserve * 3);
  m.morph_weights.reserve(reserve * morph_count_);
  t->rot = rest_rot_;
  t->morph.assign(morph_count_, 0.f);
  if (tex_on_ && !TextureBaker::start(&t->tex, true).ok()) throw std::bad_alloc();  // as the reserves above
  for (int64_t f = 0; f < frames_; ++f) {  // the rest pose before the person's first frame
    m.rotations.insert(m.rotations.end(), t->rot.begin(), t->rot.end());
    m.root_translation.insert(m.root_translation.end(), t->root, t->root + 3);
    m.morph_weights.insert(m.morph_weights.end(), t->morph.begin(), t->morph.end());
    ++m.frame_count;
  }
  tracks_.push_back(std::move(t));
  return tracks_.back().get();
}

Status PeopleOutputs::write(int frame_index, const PersonFrame* people, int n, const ImageU8& frame) {
  if (!open_) return Status::Error("capture outputs: not open");
  if (n < 0 || n > kMaxPeopleSlots) return Status::Errorf("frame %d: %d people", frame_index, n);
  const PinholeCamera& cam = cap_->camera();
  const bool time_known = opt_.fps > 0;
  const double time = time_known ? frame_index / opt_.fps : 0;
  Status st;
  char name[48];
  WorldFrame W;
  if (opt_.world || vmc_on_) {  // everyone's feet and body vertical give the one world frame of the run
    for (int i = 0; i < n; ++i) {
      foot_sample(people[i].r, sole_h_, &fs_[i]);
      if (opt_.world) samples_.push_back(fs_[i]);
      west_.add(fs_[i]);
    }
    W = west_.current();  // causal: the frames up to this one, everyone in them
    for (int k = 0; k < 9; ++k) world_R_[k] = W.R[k];
    W.translation(world_t_);
  }
  for (int i = 0; i < n; ++i) {
    const FrameResult& r = people[i].r;
    ids_[i] = people[i].person_id;
    io::FrameParams p;
    p.frame = frame_index;
    p.person_id = people[i].person_id;
    p.time_known = time_known;
    p.time = time;
    p.person = true;
    fill_frame_params(r, cam, theta_f_, phi_f_, sigma_f_, &p);
    Track* t = track_(people[i].person_id);
    if (t->first_frame < 0) t->first_frame = int(frames_);
    if (opt_.world) {  // as Outputs::write: the causal world frame, this person's contacts
      p.world_R = world_R_;
      p.world_t = world_t_;
      p.world_known = W.valid;
      if (t->last_written != frames_ - 1) t->contact.reset();  // not fitted in the previous frame
      t->contact.update(fs_[i], W, 1.0 / t->motion.fps, p.contact);
    }
    t->last_written = frames_;
    st = params_.write(p);
    if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
    for (int j = 0; j < kJoints; ++j) {
      for (int a = 0; a < 3; ++a) xyz_f_[3 * j + a] = float(r.joints3d[j][a]);
      uv_f_[2 * j] = float(r.joints2d[j][0]);
      uv_f_[2 * j + 1] = float(r.joints2d[j][1]);
    }
    int8_t jc[kJoints];  // the contact column (world frame): 1/0 under the sole joints, none elsewhere
    for (int j = 0; j < kJoints; ++j) jc[j] = -1;
    for (int q = 0; q < kSolePoints; ++q) jc[kSoleJoint[q]] = p.contact[q] ? 1 : 0;
    st = csv_.write_person(frame_index, time_known ? time : frame_index, people[i].person_id, xyz_f_, uv_f_,
                           opt_.world ? jc : nullptr);
    if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
    for (int j = 0; j < kJoints; ++j) bvh_local_rotation(r.theta[j], &t->rot[9 * size_t(j)]);
    for (int a = 0; a < 3; ++a) t->root[a] = float(r.t[a]);
    t->num_phi = r.num_shape;
    for (int k = 0; k < r.num_shape; ++k) t->phi[k] = r.phi[k];
    for (size_t k = 0; k < t->morph.size(); ++k) t->morph[k] = int(k) < r.num_expr ? float(r.sigma[k]) : 0.f;
    if (tex_on_) {
      st = tex_.add(&export_, cam, r, frame, posed_.data(), &t->tex);
      if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
    }
    if (opt_.obj) {
      export_.pose(r, posed_.data());
      std::snprintf(name, sizeof name, "/obj/frame_%06d_%d.obj", frame_index, people[i].person_id);
      st = write_posed_obj(opt_.dir, name, export_, mesh_, posed_.data(), &obj_pos_, &path_buf_);
      if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
    }
  }
  st = params_.write_people(frame_index, time_known, time, ids_, n);
  if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
  // motion: one entry per frame for everyone seen so far (the last pose held)
  for (auto& tp : tracks_) {
    Track& t = *tp;
    io::MotionFrames& m = t.motion;
    m.rotations.insert(m.rotations.end(), t.rot.begin(), t.rot.end());
    m.root_translation.insert(m.root_translation.end(), t.root, t.root + 3);
    m.morph_weights.insert(m.morph_weights.end(), t.morph.begin(), t.morph.end());
    ++m.frame_count;
  }
  if (vmc_on_) {
    st = send_vmc_(frame_index, people, n, W);
    if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
  }
  if (opt_.overlay) {
    st = write_overlay_(frame_index, people, n, frame);
    if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
  }
  ++frames_;
  return Status::Ok();
}

// The person of this frame's VMC stream (people_outputs.h), sent as Outputs sends one person:
// their last local rotations, the Hips in the causal world frame W.
Status PeopleOutputs::send_vmc_(int frame_index, const PersonFrame* people, int n, const WorldFrame& W) {
  const double fps = opt_.fps > 0 ? opt_.fps : kDefaultFps;
  int pick = -1;
  for (int i = 0; i < n; ++i)
    if (people[i].person_id == (opt_.vmc_person >= 0 ? opt_.vmc_person : vmc_id_)) pick = i;
  if (pick < 0 && opt_.vmc_person < 0 && n > 0 &&
      (vmc_id_ < 0 || double(frames_ - vmc_last_) > kVmcHoldSeconds * fps)) {
    pick = 0;  // PEOPLE is sorted by id: the lowest id present
    vmc_id_ = people[0].person_id;
    vmc_ids_.push_back(vmc_id_);
  }
  if (pick < 0) return Status::Ok();  // the streamed person is out of sight: the avatar holds its pose
  if (opt_.vmc_person >= 0 && vmc_ids_.empty()) vmc_ids_.push_back(opt_.vmc_person);
  vmc_last_ = frames_;
  const Track* t = nullptr;
  for (const auto& tp : tracks_)
    if (tp->id == people[pick].person_id) t = tp.get();
  if (!t) return Status::Errorf("VMC: person %d has no record", people[pick].person_id);  // write() made it
  return vmc_.send_frame(vmc_frame_.build(people[pick].r, t->rot.data(), W, frame_index / fps));
}

Status PeopleOutputs::write_overlay_(int frame_index, const PersonFrame* people, int n, const ImageU8& frame) {
  canvas_.reset(frame.width(), frame.height(), 3);
  std::memcpy(canvas_.data(), frame.data(), size_t(frame.width()) * frame.height() * 3);
  int order[kMaxPeopleSlots];
  for (int i = 0; i < n; ++i) order[i] = i;
  // far to near (insertion sort, n <= 8): the nearer person is drawn over
  for (int i = 1; i < n; ++i)
    for (int j = i; j > 0 && people[order[j]].r.t[2] > people[order[j - 1]].r.t[2]; --j) std::swap(order[j], order[j - 1]);
  for (int k = 0; k < n; ++k) {
    const PersonFrame& pf = people[order[k]];
    const FrameResult& r = pf.r;
    const render::Rgb col = render::person_color(pf.person_id);
    export_.pose(r, posed_.data());
    MTC_TRY(draw_person(&canvas_, &raster_, cap_->camera(), export_, posed_.data(), r, col, col,
                        render::Rgb{255, 255, 255}));
    double top = 1e30, cx = 0;  // the id above the topmost joint
    for (int j = 0; j < kJoints; ++j)
      if (r.joints2d[j][1] < top) top = r.joints2d[j][1], cx = r.joints2d[j][0];
    const int scale = std::max(2, frame.height() / 160);
    render::draw_number(&canvas_, int(cx) - 2 * scale, int(top) - 9 * scale, pf.person_id, scale, col);
  }
  return write_overlay_frame(opt_.dir, frame_index, canvas_, &png_file_, &avi_, &enc_arena_, &path_buf_);
}

Status PeopleOutputs::close() {
  if (!open_) return Status::Ok();
  open_ = false;
  Status first = close_frame_streams(&params_, &csv_, &avi_, &avi_open_);
  auto keep = [&](Status s) {
    if (!s.ok() && first.ok()) first = s;
  };
  WorldFrame W;
  if (opt_.world && !tracks_.empty()) {
    try {
      W = estimate_world_frame(samples_);
    } catch (const std::bad_alloc&) {
      keep(Status::Errorf("%s: out of memory while estimating the world frame", opt_.dir.c_str()));
    }
    keep(write_world_json(opt_.dir, W));
  }
  const bool legacy = !opt_.world && opt_.names == SkeletonNames::kMtc && !opt_.tpose && !opt_.arkit;
  std::vector<uint8_t> jpeg;
  for (auto& tp : tracks_) {
    Track& t = *tp;
    PersonMotion pm;
    pm.motion = &t.motion;
    pm.phi = t.phi;
    pm.num_phi = t.num_phi;
    pm.first_frame = t.first_frame;
    if (!legacy && tex_on_ && t.tex.extractions > 0) {  // as Outputs::close, per person
      try {
        const Status st = tex_.fold(&export_, cap_->camera(), posed_.data(), &t.tex);
        keep(st);
        if (st.ok()) {
          TextureBaker::bake(t.tex, &jpeg);
          pm.texture_jpeg = &jpeg;
        }
      } catch (const std::bad_alloc&) {
        keep(Status::Errorf("%s: out of memory while baking the texture of person %d", opt_.dir.c_str(), t.id));
      }
      t.tex = TextureSums();  // their sums are no longer needed
    }
    keep(write_motion_files(opt_, opt_.dir + "/motion_" + std::to_string(t.id), &export_, pm, W, sole_h_, arkit_));
  }
  return first;
}

std::vector<std::string> PeopleOutputs::files() const {
  std::vector<std::string> f = {opt_.dir + "/params.jsonl", opt_.dir + "/joints.csv"};
  for (const auto& t : tracks_) f.push_back(opt_.dir + "/motion_" + std::to_string(t->id) + ".{bvh,glb}");
  if (opt_.world && !tracks_.empty()) f.push_back(opt_.dir + "/world.json");
  if (opt_.overlay) {
    f.push_back(opt_.dir + "/overlay.avi");
    f.push_back(opt_.dir + "/overlay/");
  }
  if (opt_.obj) f.push_back(opt_.dir + "/obj/");
  return f;
}

}  // namespace capture
}  // namespace mtc
