// capture/people_outputs.h — what `mtc capture --max-people N` (N > 1) writes into -o DIR:
//   params.jsonl      per frame, one line per fitted person with "person_id", then a "people"
//                     line listing the ids present (io/params_jsonl.h, schema 0.2); in the
//                     world frame each person line carries "world" (the causal estimate over
//                     everyone fitted up to this frame, the same on every line of the frame) and
//                     that person's "contact" as the one-person lines do
//   joints.csv        io/joints_csv.h with a person_id column (open_people)
//   motion_<id>.bvh   per person, written as motion.bvh is (write_motion_files, capture/outputs.h:
//   motion_<id>.glb   the same joint names, rest pose, BVH units, morph targets and foot
//                     planting), with that person's shape φ, one motion line per input frame so
//                     that the files line up in time when imported together: the last pose held
//                     while they are not fitted; before their first frame the rest pose (camera
//                     frame) or their first pose (world frame). One file per person rather than
//                     one scene with several skins: each person has their own shape (own rest
//                     mesh and inverse binds), and importers (Blender, three.js) bring in one
//                     character per file.
//   world.json        (OutputOptions::world) the one world frame of all the people's files:
//                     estimate_world_frame (capture/world_frame.h) over every fitted person of
//                     every frame (each person's sole points are their own contact candidates),
//                     so everyone stands on one floor; the origin is under the pelvis of the
//                     lowest id of the first frame with anyone, facing as they do.
//                     With OutputOptions::texture (body model) each person's GLB carries their
//                     own texture (TextureBaker, from the frames they were fitted in).
//   --vmc HOST:PORT   one person's frames over VMC (Outputs' stream): a VMC receiver (VSeeFace,
//                     Warudo, VNyan, EVMC4U) drives one avatar from one stream, and the protocol
//                     names bones, not performers. OutputOptions::vmc_person picks the id; -1
//                     (the default) streams the lowest id present and keeps them while they are
//                     out of sight up to kVmcHoldSeconds (nothing is sent meanwhile: the avatar
//                     holds its pose), then moves to the lowest id present.
//   obj/frame_NNNNNN_<id>.obj  (--obj) posed mesh per person
//   overlay/frame_NNNNNN.png + overlay.avi (--overlay): every person's mesh shaded in their own
//                     colour (render::person_color), far to near, their skeleton, and their id
//                     printed above their head.
// Memory: motion is kept per person for close(), reserved for the expected frame count when a
// person first appears (~2.3 KB per frame per person), and with --texture their compact texture
// store (TextureSums: the fits and frame crops of their extractions, about 80 KB each for a person
// 250 px tall, summed when their GLB is baked; a person whose crops would outgrow
// TextureBaker::kCompactBytes goes on with running sums, 13.6 MB at most); pages of their own,
// mapped when the person first appears and taking memory as they are written. A new person
// allocates, a frame of people already seen does not (once the reserve is not exceeded).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "capture/outputs.h"
#include "capture/people.h"

namespace mtc {
namespace capture {

class PeopleOutputs {
 public:
  // Creates DIR (and obj/, overlay/) and the stream files. CAP: any person's Capture (camera,
  // rest export, posed mesh); it must outlive this.
  Status open(const OutputOptions& opt, Capture* cap);
  // One frame: PEOPLE[0..N) sorted by person_id (capture::People::process); FRAME the input.
  Status write(int frame_index, const PersonFrame* people, int n, const ImageU8& frame);
  // Closes the streams, writes motion_<id>.bvh / .glb. Returns the first error.
  Status close();
  int64_t frames_written() const { return frames_; }
  bool reads_frame_image() const { return opt_.overlay || tex_on_; }  // write() reads FRAME
  int people_seen() const { return int(tracks_.size()); }
  // --vmc: the ids streamed, in the order they were taken up (a person taken up twice twice).
  const std::vector<int>& vmc_ids() const { return vmc_ids_; }
  std::vector<std::string> files() const;

 private:
  struct Track {
    int id = -1;
    io::MotionFrames motion;
    std::vector<float> rot, morph;  // last pose (J x 9), expression weights
    float root[3] = {0, 0, 0};
    double phi[model::kMaxShape] = {};
    int num_phi = 0;
    int first_frame = -1;  // the first input frame they were fitted in
    int64_t last_written = -1;     // the last written frame (frames_ count) they were fitted in
    FootContactDetector contact;   // their heel/toe contacts (params.jsonl "contact")
    TextureSums tex;               // --texture
  };
  Track* track_(int id);  // existing or new (padded with the rest pose up to this frame)
  Status write_overlay_(int frame_index, const PersonFrame* people, int n, const ImageU8& frame);
  Status send_vmc_(int frame_index, const PersonFrame* people, int n, const WorldFrame& W);
  OutputOptions opt_;
  Capture* cap_ = nullptr;
  ExportMesh export_;  // the mesh of every person (the shared body model)
  io::SkeletonDesc skel_;
  io::SkinnedMeshDesc mesh_;  // the rest mesh, kept with --obj only
  size_t morph_count_ = 0;    // its morph targets
  io::ParamsWriter params_;
  io::JointsCsvWriter csv_;
  io::AviWriter avi_;
  render::Rasterizer raster_;
  ImageU8 canvas_;
  std::vector<double> posed_;
  std::vector<float> obj_pos_;
  std::vector<std::unique_ptr<Track>> tracks_;  // in order of first appearance
  std::vector<float> rest_rot_;
  double sole_h_[kSolePoints] = {};  // sole_heights() of the rest export
  ArkitMap arkit_;
  std::vector<FootSample> samples_;  // OutputOptions::world: every fitted person of every frame, in order
  WorldFrameEstimator west_;         // the causal estimate over the same samples (params.jsonl "world")
  FootSample fs_[kMaxPeopleSlots];   // this frame's samples, PersonFrame order
  double world_R_[9] = {}, world_t_[3] = {};
  float theta_f_[kJoints * 3], xyz_f_[kJoints * 3], uv_f_[kJoints * 2], phi_f_[model::kMaxShape], sigma_f_[model::kMaxExpr];
  int ids_[kMaxPeopleSlots] = {};
  int64_t frames_ = 0;
  bool open_ = false, avi_open_ = false;
  bool tex_on_ = false;
  TextureBaker tex_;
  bool vmc_on_ = false;
  io::VmcSender vmc_;
  VmcFrameBuilder vmc_frame_;
  int vmc_id_ = -1;            // the person streamed (-1: nobody yet)
  int64_t vmc_last_ = -1;      // the last frame (frames_ count) they were sent in
  std::vector<int> vmc_ids_;
  std::string path_buf_;
  io::StbArena enc_arena_;
  io::OutFile png_file_;
};

}  // namespace capture
}  // namespace mtc
