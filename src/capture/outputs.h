// capture/outputs.h — everything `mtc capture` writes into -o DIR (README "Outputs"):
//   params.jsonl      io/params_jsonl.h schema, one line per frame (with or without a person),
//                     flushed after every line
//   joints.csv        io/joints_csv.h: the 62 fitted joints per frame with a person, camera frame
//                     metres, and their projections in image px; flushed per frame
//   motion.bvh        io/bvh_writer.h: the 62-joint skeleton (hands included), centimetres,
//                     Y up (camera_to_yup), one motion line per input frame (frames without a
//                     person repeat the last pose; before the first, the rest pose)
//   motion.glb        io/gltf_writer.h: skinned mesh (rest pose with the sequence's shared φ) +
//                     skeleton + expression morph targets + animation, Y up
//   obj/frame_NNNNNN.obj   (--obj) posed mesh with UVs, camera frame, per frame with a person
//   overlay/frame_NNNNNN.png (--overlay) the fitted mesh shaded over the frame plus the
//                     projected skeleton, and overlay.avi (MJPEG) of the same frames
// Stream outputs (jsonl, csv, avi) are written as frames arrive; BVH and glTF at close() (both
// atomically), from motion kept in memory (reserved for the expected frame count, or
// kMotionReserveFrames for an unknown-length stream; beyond that it grows geometrically).
// Once warm, write() allocates nothing (tests/test_harden.cpp counts, --overlay included). Every write error names the file and
// the frame (disk full, ...).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "io/avi_writer.h"
#include "io/joints_csv.h"
#include "io/params_jsonl.h"
#include "io/stb_arena.h"
#include "render/raster.h"

namespace mtc {
namespace capture {

// Frames of motion reserved at open() when the stream length is unknown (10 min at 30 fps).
constexpr int64_t kMotionReserveFrames = 18000;

struct OutputOptions {
  std::string dir;
  bool obj = false, overlay = false;
  double fps = 0;             // 0: unknown (time null in params.jsonl; 30 for BVH/glTF/AVI)
  int64_t expected_frames = 0;
};

// The local rotation of one joint as motion.bvh / motion.glb store it (camera axes), from θ_j
// (axis-angle, model axes): what Outputs records per frame (capture/people_outputs.h too).
void bvh_local_rotation(const double aa[3], float Q[9]);
// DIR and its parents, as open() makes them.
Status make_output_dirs(const std::string& dir);

class Outputs {
 public:
  // Creates DIR (and obj/, overlay/), opens the stream files. CAP must be initialised and outlive.
  Status open(const OutputOptions& opt, Capture* cap);
  // FRAME is the input image (for the overlay). Writes and flushes everything of this frame.
  Status write(const FrameResult& r, const ImageU8& frame);
  // Closes streams, writes motion.bvh and motion.glb. Safe to call after a failed write (it
  // writes whatever frames were recorded). Returns the first error.
  Status close();
  int64_t frames_written() const { return frames_; }
  std::vector<std::string> files() const;  // what close() produced, for the summary

 private:
  Status write_overlay(const FrameResult& r, const ImageU8& frame);
  OutputOptions opt_;
  Capture* cap_ = nullptr;
  io::SkeletonDesc skel_;
  io::SkinnedMeshDesc mesh_;  // export mesh (rest), refreshed with the shared φ at close()
  double last_phi_[30] = {};
  int num_phi_ = 0;
  std::vector<float> last_morph_;
  io::ParamsWriter params_;
  io::JointsCsvWriter csv_;
  io::AviWriter avi_;
  render::Rasterizer raster_;
  ImageU8 canvas_;
  std::vector<double> posed_;
  std::vector<float> obj_pos_;
  io::MotionFrames motion_;
  float theta_f_[kJoints * 3], xyz_f_[kJoints * 3], uv_f_[kJoints * 2], phi_f_[30], sigma_f_[200];
  std::vector<float> last_rot_;  // last pose (J x 9) and root
  float last_root_[3] = {0, 0, 0};
  int64_t frames_ = 0;
  bool open_ = false, avi_open_ = false;
  std::string path_buf_;
  // stb_image_write's scratch for the overlay PNG and MJPEG encodes: sized after the first
  // frame from what that frame needed (last_demand, + 25 %), so later frames stay off the heap.
  io::StbArena enc_arena_;
  io::OutFile png_file_;  // reused for every overlay PNG
};

}  // namespace capture
}  // namespace mtc
