// capture/outputs.h — everything `mtc capture` writes into -o DIR (README "Outputs"), and the
// mesh those files export and draw (ExportMesh):
//   params.jsonl      io/params_jsonl.h schema, one line per frame (with or without a person),
//                     flushed after every line
//   joints.csv        io/joints_csv.h: the 62 fitted joints per frame with a person, camera frame
//                     metres, and their projections in image px; flushed per frame
//   motion.bvh        io/bvh_writer.h: the 62-joint skeleton (hands included), centimetres,
//                     Y up (camera_to_yup), one motion line per input frame (frames without a
//                     person repeat the last pose; before the first, the rest pose)
//   motion.glb        io/gltf_writer.h: skinned mesh (rest pose with the sequence's shared φ) +
//                     skeleton + expression morph targets + animation, Y up
//   world.json        (world mode) the camera-to-world transform motion.bvh/.glb use
// OutputOptions::world puts BVH/glTF in the world frame estimated from the whole sequence at
// close() (capture/world_frame.h); params.jsonl lines carry the causal estimate and contacts;
// --vmc streams each frame as it is written (io/vmc.h), in the causal world frame.
//   obj/frame_NNNNNN.obj   (--obj) posed mesh with UVs, camera frame, per frame with a person
//   overlay/frame_NNNNNN.png (--overlay) the fitted mesh shaded over the frame plus the
//                     projected skeleton, and overlay.avi (MJPEG) of the same frames
// Stream outputs (jsonl, csv, avi) are written as frames arrive; BVH and glTF at close() (both
// atomically), from motion kept in memory (reserved for the expected frame count, or
// kMotionReserveFrames for an unknown-length stream; beyond that it grows geometrically).
// One writer per folder: open() takes an exclusive flock on DIR/.mtc.lock (the file holds the
// writer's pid; close() or the destructor removes it, and a killed run's lock ends with the
// process, its file left behind and taken over by the next run). A second writer is refused with
// the holder's pid. open() then removes what an earlier run left of the
// outputs above (the fixed names, *.tmp, obj/frame_*.obj, overlay/frame_*.png; nothing else), so
// the folder never mixes two runs.
// Once warm, write() allocates nothing (tests/test_harden.cpp counts, --overlay included). Every write error names the file and
// the frame (disk full, ...).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "capture/arkit.h"
#include "capture/capture.h"
#include "capture/retarget.h"
#include "capture/world_frame.h"
#include "core/zero_pages.h"
#include "io/avi_writer.h"
#include "io/desc.h"
#include "io/joints_csv.h"
#include "io/params_jsonl.h"
#include "io/stb_arena.h"
#include "io/vmc.h"
#include "io/file.h"
#include "render/overlay.h"
#include "render/raster.h"
#include "render/texture.h"

namespace mtc {
namespace capture {

// Frames of motion reserved at open() when the stream length is unknown (10 min at 30 fps).
constexpr int64_t kMotionReserveFrames = 18000;
// Frame rate of motion.bvh, motion.glb and overlay.avi when the input's is unknown.
constexpr double kDefaultFps = 30;

// The mesh the outputs export (motion.glb, OBJ) and draw (overlay): the body model's skinned
// mesh, or with the skeleton model a proxy of one octahedron per bone. It poses with its own
// evaluator, so it runs beside the Capture it was set up from.
class ExportMesh {
 public:
  // From CAP's model (CAP initialised; it must outlive this). Allocates (start-up).
  Status init(const Capture& cap);
  // Skeleton and mesh in the rest pose (θ = 0, t = 0: camera axes, pelvis at the origin) with
  // shape PHI (the sequence's shared φ; nullptr = mean shape). The mesh has one vertex per
  // distinct (vertex, uv) pair of the model; morph targets = the first
  // CaptureOptions::morph_targets expression bases (camera axes). Allocates (start-up / end).
  Status export_rest(const double* phi, io::SkeletonDesc* skel, io::SkinnedMeshDesc* mesh);
  // Posed mesh of R for the overlay / OBJ: OUT (vertex_count() x 3, camera frame); the
  // triangles to draw are triangles(), triangle_count(). No allocation.
  void pose(const FrameResult& r, double* out);
  int vertex_count() const;
  const int32_t* triangles() const;
  int triangle_count() const;
  // Vertex i of export_rest's mesh is posed vertex export_vertex_source()[i].
  const std::vector<int>& export_vertex_source() const { return exp_src_; }

 private:
  void build_proxy_();
  const Capture* cap_ = nullptr;
  const model::BodyModel* body_ = nullptr;  // null: the skeleton model
  model::Evaluator ev_;
  model::Params params_;
  fit::SkeletonSource skel_src_;
  // proxy mesh (skeleton model): rest (camera axes, pelvis at 0), vertex -> joint, triangles
  std::vector<double> proxy_rest_, rest_joints_;
  std::vector<int> proxy_joint_;
  std::vector<int32_t> proxy_tris_;
  std::vector<float> proxy_uv_;
  std::vector<int> exp_src_;
};

// The defaults are the camera-frame output (mtc names, A-pose rest, centimetre BVH, the first
// expression bases as morph targets); `mtc capture` sets the world-frame defaults (README
// "Outputs and coordinate frames").
struct OutputOptions {
  std::string dir;
  bool obj = false, overlay = false;
  double fps = 0;             // 0: unknown (time null in params.jsonl; kDefaultFps for BVH/glTF/AVI)
  int64_t expected_frames = 0;
  // World frame (capture/world_frame.h) for motion.bvh / motion.glb / VMC, params.jsonl schema
  // 0.2 with the transform and foot contacts; frames before the first person hold its first
  // pose. false: camera frame (schema 0.1, the rest pose at the camera before the first person).
  bool world = false;
  SkeletonNames names = SkeletonNames::kMtc;  // joint names in BVH / glTF (capture/retarget.h)
  bool tpose = false;          // BVH rest: T-pose (capture/retarget.h) instead of the model's A-pose
  double bvh_scale = 100;      // BVH units per metre (100: centimetres, 1: metres)
  bool arkit = false;          // glTF morph targets and weights as ARKit names (capture/arkit.h)
  bool plant_feet = false;     // world: contact-aware clean-up of BVH/glTF (capture/foot_contact.h)
  // The person's appearance baked into the glTF's UV atlas: Eq. 3.12's texture T_i extracted
  // from up to kTextureFrames frames (every kTextureStep-th with a person), averaged per texel,
  // holes filled from their neighbours (body model only).
  bool texture = false;
  std::string vmc;             // HOST:PORT: stream every frame over the VMC protocol (io/vmc.h)
  bool vmc_bundled = true;
  // Several people (capture/people_outputs.h): the id streamed over VMC; -1: the lowest id
  // present, kept until that person has been out of sight for kVmcHoldSeconds.
  int vmc_person = -1;
};
// As long as a hidden person keeps their id (measure::IdentityOptions::max_hidden_s).
constexpr double kVmcHoldSeconds = 2;

// The local rotation of one joint as motion.bvh / motion.glb store it (camera axes), from θ_j
// (axis-angle, model axes): what Outputs records per frame (capture/people_outputs.h too).
void bvh_local_rotation(const double aa[3], float Q[9]);
// DIR and its parents, as open() makes them.
Status make_output_dirs(const std::string& dir);

// The per-frame pieces Outputs and PeopleOutputs (capture/people_outputs.h) both write; no
// allocation once the scratch buffers are sized.
// The OBJ of a posed mesh at DIR + NAME: POSED is ExportMesh::pose's output (camera frame, m),
// MESH the rest export; OBJ_POS (MESH's vertex count x 3) and PATH are the caller's scratch.
// P's camera, Ψ (θ, φ, σ, t; as floats in THETA_F / PHI_F / SIGMA_F, the caller's scratch of
// kJoints x 3, model::kMaxShape and model::kMaxExpr floats, which P then points to), part
// confidences and seen flags, from R and CAM; the other fields are the caller's.
void fill_frame_params(const FrameResult& r, const PinholeCamera& cam, float* theta_f, float* phi_f, float* sigma_f,
                       io::FrameParams* p);
Status write_posed_obj(const std::string& dir, const char* name, const ExportMesh& em, const io::SkinnedMeshDesc& mesh,
                       const double* posed, std::vector<float>* obj_pos, std::string* path);
// R's mesh (POSED, as above) shaded in MESH_COLOUR over CANVAS (image px, through CAM), and R's
// projected skeleton: bones in BONE_COLOUR, joints in JOINT_COLOUR.
Status draw_person(ImageU8* canvas, render::Rasterizer* raster, const PinholeCamera& cam, const ExportMesh& em,
                   const double* posed, const FrameResult& r, render::Rgb mesh_colour, render::Rgb bone_colour,
                   render::Rgb joint_colour);
// CANVAS as DIR/overlay/frame_NNNNNN.png (FRAME_INDEX; written through FILE) and as the next
// frame of AVI. ARENA holds stb_image_write's scratch and grows after a frame that needed more.
Status write_overlay_frame(const std::string& dir, int frame_index, const ImageU8& canvas, io::OutFile* file,
                           io::AviWriter* avi, io::StbArena* arena, std::string* path);
// Closes the per-frame streams of a run: PARAMS, CSV and, when *AVI_OPEN, AVI (then
// *AVI_OPEN = false). Every stream is closed whatever the others gave; returns the first error.
Status close_frame_streams(io::ParamsWriter* params, io::JointsCsvWriter* csv, io::AviWriter* avi, bool* avi_open);

// The joint above each sole point (capture/world_frame.h SolePoint order): joints.csv's contact rows.
constexpr int kSoleJoint[kSolePoints] = {model::kAnkleL, model::kToeL, model::kAnkleR, model::kToeR};
// Rest heights of the sole points (capture/world_frame.h SolePoint) under their joints, m: from
// SKEL and MESH as ExportMesh::export_rest gives them (camera axes, pelvis at the origin, y
// down; the rest body stands on the floor, the mesh's lowest point).
void sole_heights(const io::SkeletonDesc& skel, const io::SkinnedMeshDesc& mesh, double sole_h[kSolePoints]);
// One frame's FootSample (camera frame, m) of R; SOLE_H from sole_heights(). No allocation.
void foot_sample(const FrameResult& r, const double sole_h[kSolePoints], FootSample* s);
// DIR/world.json: W as the camera-to-world transform the motion files use (atomic).
Status write_world_json(const std::string& dir, const WorldFrame& W);

// One person's recorded motion for write_motion_files().
struct PersonMotion {
  const io::MotionFrames* motion = nullptr;  // one entry per input frame, camera axes (Outputs::write)
  const double* phi = nullptr;               // shape of the rest pose (num_phi 0: the mean shape)
  int num_phi = 0;
  int first_frame = -1;  // the person's first fitted frame (world: the frames before hold its pose)
  const std::vector<uint8_t>* texture_jpeg = nullptr;  // baked UV atlas for the GLB, or null
};
// STEM.bvh and STEM.glb of one person, as motion.bvh / motion.glb (README "Outputs"): with
// OPT.world in the world frame W, feet planted (OPT.plant_feet, SOLE_H), OPT's joint names,
// T-pose rest, BVH units and ARKit targets (ARKIT from build_arkit_map of EM's morph names);
// otherwise the camera-frame files of schema 0.1 as recorded. Outputs::close and
// PeopleOutputs::close (motion_<id>.*, one W for everyone) both write through it. Each file is
// atomic; out of memory is a Status. Allocates (end of the run).
Status write_motion_files(const OutputOptions& opt, const std::string& stem, ExportMesh* em, const PersonMotion& pm,
                          const WorldFrame& W, const double sole_h[kSolePoints], const ArkitMap& arkit);

// --texture (OutputOptions::texture): a person's appearance for their GLB's UV atlas. Eq. 3.12's
// texture T_i of the export mesh posed at the frame's fit, extracted from up to kFrames frames
// (every kStep-th frame with the person), averaged per texel (bake()). TextureBaker holds what
// every person shares (the atlas mapping, a rasterizer, one frame's atlas and, for compact
// stores, a frame-sized image to replay them on); TextureSums one person's running sums, 13 B
// per texel (13.6 MB at 1024^2), on pages of their own that take memory only where a texel is
// seen.
// A compact store (start(.., true), the several-people path) keeps each extraction instead as the
// fit and the crop of the frame the extraction reads (the box of the posed mesh's projection, 2 px
// wider), and sums them only when the person is baked (fold()), in the same order, so the texture
// is the same bytes as from running sums. A person 250 px tall at 640x480 keeps about 80 KB per
// extraction. A store whose crops would outgrow kCompactBytes is folded then, and the person goes
// on with running sums; a person whose first crop, kFrames times, would already outgrow it starts
// with running sums.
struct TextureCrop {
  FrameResult fit;     // the fit the extraction posed the mesh at
  int rect[4] = {};    // x0, y0, x1, y1: the frame's pixels it reads (image px, x1 and y1 exclusive)
  size_t offset = 0;   // of its RGB rows in TextureSums::crops
};
struct TextureSums {
  ZeroPages<float> sum;    // RGB per texel
  ZeroPages<uint8_t> n;    // extractions that saw the texel (at most kFrames)
  int extractions = 0, seen = 0;
  bool compact = false;    // extractions go to the store below, not yet into the sums
  int stored = 0;          // extractions in the store
  size_t crop_bytes = 0;   // bytes of crops used
  ZeroPages<TextureCrop> store;  // kFrames
  ZeroPages<uint8_t> crops;      // kCompactBytes
};
class TextureBaker {
 public:
  static constexpr int kSize = 1024, kFrames = 40, kStep = 5;
  static_assert(kFrames <= 255, "TextureSums::n counts extractions in a byte");
  // A compact store's crops at most: half of the running sums' bytes.
  static constexpr size_t kCompactBytes = size_t(kSize) * kSize * 13 / 2;
  // From the rest export MESH (triangles, UVs) for frames of CAM's size; COMPACT: people will have
  // compact stores (the frame-sized image they are replayed on). Allocates (start-up).
  Status init(const io::SkinnedMeshDesc& mesh, const PinholeCamera& cam, bool compact = false);
  // Maps one person's SUMS, zero (COMPACT: with a compact store, from a baker made with compact).
  // Allocates address space (start-up, or when a person first appears); pages take memory as
  // they are written.
  static Status start(TextureSums* sums, bool compact = false);
  // One frame with the person fitted as R (FRAME the input, CAM its camera): an extraction on
  // every kStep-th call, at most kFrames. EM poses the mesh into POSED (EM's vertex_count() x 3,
  // the caller's scratch). No allocation.
  Status add(ExportMesh* em, const PinholeCamera& cam, const FrameResult& r, const ImageU8& frame, double* posed,
             TextureSums* sums);
  // Sums a compact store's extractions into SUMS (posed by EM at their fits, read from their
  // crops) and unmaps the store; SUMS then goes on as running sums. Nothing to do without a
  // store. No allocation.
  Status fold(ExportMesh* em, const PinholeCamera& cam, double* posed, TextureSums* sums);
  // JPEG of the mean colour per texel; texels never seen take the mean of their seen
  // 4-neighbours, grown outwards for 8 passes, the rest the skin tone of the untextured material.
  // SUMS without a store (fold() first). Allocates (end of the run); JPEG empty when the encode
  // fails.
  static void bake(const TextureSums& sums, std::vector<uint8_t>* jpeg);

 private:
  void pose_(ExportMesh* em, const FrameResult& r, double* posed);  // pos_: the export mesh at R
  void crop_rect_(const PinholeCamera& cam, int rect[4]) const;     // pixels an extraction of pos_ reads
  Status accumulate_(const PinholeCamera& cam, const ImageU8& frame, TextureSums* s);  // Eq. 3.12 of pos_ into S
  render::TextureMapper mapper_;
  render::Rasterizer raster_;
  render::TextureAtlas frame_;
  ImageU8 replay_;  // compact: a stored extraction's crop, in place in a frame-sized image
  std::vector<double> pos_;
  std::vector<int32_t> tris_;
};

// One VMC frame of a person (io/vmc.h): local T-pose-relative rotations of the Unity
// HumanBodyBones (Unity axes), the Hips in the world frame W (metres), the ARKit weights.
// init() from the rest skeleton SKEL (ExportMesh::export_rest, mean shape) and the ARKit map of
// its morph names; build() allocates nothing.
class VmcFrameBuilder {
 public:
  void init(const io::SkeletonDesc& skel, const ArkitMap& arkit);
  // R's fit (θ as bvh_local_rotation gives LOCAL_ROT, J x 9; R.t, R.sigma) at TIME seconds, the
  // Hips in W. The frame points into this builder until the next build().
  const io::VmcFrame& build(const FrameResult& r, const float* local_rot, const WorldFrame& W, double time);

 private:
  const ArkitMap* arkit_ = nullptr;
  std::vector<float> offsets_;   // the skeleton's rest offsets (camera axes, m)
  std::vector<double> tpose_B_;  // T-pose rest rotations (capture/retarget.h tpose_rest)
  std::vector<io::VmcBone> bones_;
  float blend_[kArkitCount] = {};
  io::VmcFrame frame_;
};

class Outputs {
 public:
  Outputs() = default;
  ~Outputs();  // releases the folder lock (close() first to write the motion files)
  Outputs(const Outputs&) = delete;
  Outputs& operator=(const Outputs&) = delete;
  // Creates DIR (and obj/, overlay/), locks it, removes an earlier run's outputs, opens the
  // stream files. CAP must be initialised and outlive. Out of memory is a Status, not a throw.
  Status open(const OutputOptions& opt, Capture* cap);
  // FRAME is the input image (for the overlay). Writes and flushes everything of this frame.
  Status write(const FrameResult& r, const ImageU8& frame);
  // Closes streams, writes motion.bvh and motion.glb. Safe to call after a failed write (it
  // writes whatever frames were recorded). Returns the first error.
  Status close();
  int64_t frames_written() const { return frames_; }
  bool reads_frame_image() const { return opt_.overlay || tex_on_; }  // write() reads FRAME
  std::vector<std::string> files() const;  // what close() produced, for the summary

 private:
  Status write_overlay(const FrameResult& r, const ImageU8& frame);
  Status open_impl_(const OutputOptions& opt, Capture* cap);
  Status lock_dir_();
  void unlock_dir_();
  int lock_fd_ = -1;  // DIR/.mtc.lock, flock'ed
  OutputOptions opt_;
  Capture* cap_ = nullptr;
  io::SkeletonDesc skel_;
  ExportMesh export_;
  io::SkinnedMeshDesc mesh_;  // export mesh (rest) for --obj's per-frame meshes; empty otherwise
  double last_phi_[model::kMaxShape] = {};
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
  float theta_f_[kJoints * 3], xyz_f_[kJoints * 3], uv_f_[kJoints * 2], phi_f_[model::kMaxShape], sigma_f_[model::kMaxExpr];
  std::vector<float> last_rot_;  // last pose (J x 9) and root
  float last_root_[3] = {0, 0, 0};
  int64_t frames_ = 0;
  bool open_ = false, avi_open_ = false;
  std::string path_buf_;
  // stb_image_write's scratch for the overlay PNG and MJPEG encodes: sized after the first
  // frame from what that frame needed (last_demand, + 25 %), so later frames stay off the heap.
  io::StbArena enc_arena_;
  io::OutFile png_file_;  // reused for every overlay PNG
  // world frame, contacts, VMC
  double sole_h_[kSolePoints] = {};  // rest height of the sole point under each joint, m
  std::vector<FootSample> samples_;  // one per frame (world mode)
  WorldFrameEstimator west_;
  FootContactDetector contact_;
  double world_R_[9] = {}, world_t_[3] = {};
  ArkitMap arkit_;
  io::VmcSender vmc_;
  VmcFrameBuilder vmc_frame_;
  bool vmc_on_ = false;
  // --texture
  bool tex_on_ = false;
  TextureBaker tex_;
  TextureSums tex_sums_;
  std::vector<std::string> files_extra_;
};

}  // namespace capture
}  // namespace mtc
