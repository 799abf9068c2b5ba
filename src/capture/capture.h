// capture/capture.h — the whole per-frame pipeline behind `mtc capture` and libmtc's C API:
//
//   RGB8 frame ──stage 1 (measure::Frontend)──▶ Measurements ──adapter──▶ fit::FitFrame
//     ──stage 2 (fit::SequenceFitter: cold first frame, warm after, shape φ shared over the
//     sequence)──▶ Ψ = (θ, φ, σ, t) ──▶ posed joints (camera frame) and their projections
//     [stage 3, src/track: not in the tree yet — Capture::stage3_available() says so]
//
// Stage-2 model. The fitter consumes a fit::KeypointSource. The open body model
// (model/body_model.h) has no implementation on main yet, so the pipeline fits
// fit::SkeletonSource: the same 62-joint Adam skeleton (22 body + 2 x 20 hand joints, same
// numbering and posing equations as model/body_model.h) with 10 bone-length shape modes and
// no expression (σ is empty). Its keypoints are the subset of stage 1's measurements listed in
// capture.cpp (kBodyMap, hands 1:1, 12 face-mesh points). The mesh-shaped outputs (glTF skin,
// OBJ, overlay) use a proxy mesh built from the skeleton's bones (proxy_mesh below), rigidly
// skinned, not the body model's surface. When model/ lands, an Evaluator adapter replaces the
// SkeletonSource and the body mesh replaces the proxy; nothing else changes.
//
// Frames and units
//   image : pixels, x right, y down, origin at the top-left corner of the top-left pixel.
//   camera: metres, x right, y down, z forward; pinhole K from --focal or
//           PinholeCamera::default_for (fx = fy = max(W, H)).
//   θ     : axis-angle radians per joint, parent-relative in the rest (model) axes; θ_0 global.
//   t     : camera-frame position of the pelvis (joint 0), metres.
//
// Memory: init() sizes every buffer; process() allocates nothing (tests/test_capture.cpp counts).
// Threads: the pool is used by stage 1's nets, whose results do not depend on the thread count;
// stage 2 is single-threaded. Output is identical for any thread count.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "fit/fitter.h"
#include "fit/skeleton.h"
#include "io/desc.h"
#include "measure/frontend.h"
#include "measure/measurements.h"

namespace mtc {
namespace capture {

constexpr int kJoints = 62;
constexpr int kParts = 5;  // body, left hand, right hand, face, feet (io::Part order)

extern const char* const kJointNames[kJoints];
extern const int kJointParents[kJoints];

struct CaptureOptions {
  std::string models_dir = "models";
  std::string body_net = "full";  // lite | full | heavy
  bool hands = true, face = true;
  bool upper_body = false;  // Section 4.5: torso and legs assumed to point down, legs ignored
  double focal_px = 0;      // 0: default_for (max(W, H))
  bool track = true;        // stage 3 when available
  bool video = true;        // frames are consecutive (ROI tracking, warm starts)
  int shape_frames = 5;     // frames over which φ is averaged before it is held (Section 3.3.2)
};

// One frame's result. Fixed size; copying it is a memcpy.
struct FrameResult {
  int frame = 0;
  bool person = false;               // stage 1 found a body and stage 2 fitted it
  double theta[kJoints][3] = {};     // θ
  int num_shape = 0;
  double phi[30] = {};               // φ
  int num_expr = 0;
  double sigma[200] = {};            // σ (empty with the skeleton model)
  double t[3] = {};
  double joints3d[kJoints][3] = {};  // camera frame, metres
  double joints2d[kJoints][2] = {};  // image px
  double rot_global[kJoints][9] = {};  // Rg_j, camera frame, row-major
  float confidence[kParts] = {};     // io::Part order
  bool seen[kParts] = {};
  double rms_reproj_px = 0;
  double ms_stage1 = 0, ms_stage2 = 0, ms_stage3 = 0;
};

class Capture {
 public:
  Capture() = default;
  Capture(const Capture&) = delete;
  Capture& operator=(const Capture&) = delete;

  // Loads the nets and plans every buffer for WIDTH x HEIGHT frames. POOL may be null and must
  // outlive the Capture.
  Status init(const CaptureOptions& opt, int width, int height, ThreadPool* pool);
  // One frame (width x height x 3, RGB8). A frame with nobody gives person = false and Ok; the
  // next frame with a person starts the fit cold.
  Status process(const ImageU8& frame, int frame_index, FrameResult* out);
  void reset();  // forget tracking and the shared shape

  const PinholeCamera& camera() const { return cam_; }
  const measure::Measurements& measurements() const { return meas_; }
  const measure::Frontend& frontend() const { return fe_; }
  static bool stage3_available() { return false; }  // src/track is not in the tree yet
  const char* model_name() const { return "fit::SkeletonSource (62 joints; body model pending)"; }

  // Skeleton of the outputs (camera frame, rest pose with the pelvis at the origin).
  const io::SkeletonDesc& skeleton() const { return skel_; }
  // Proxy mesh (rest pose, camera frame), rigidly skinned: every vertex to one joint.
  const io::SkinnedMeshDesc& mesh() const { return mesh_; }
  // Poses the proxy mesh with R's joints into OUT (vertex_count x 3 camera frame); no allocation.
  void pose_mesh(const FrameResult& r, double* out) const;

 private:
  void to_fit_frame(const measure::Measurements& m);
  void build_skeleton_and_mesh();
  Status seq_fitter_init();
  CaptureOptions opt_;
  PinholeCamera cam_;
  measure::Frontend fe_;
  fit::SkeletonSource src_;
  fit::Fitter fitter_;
  double phi_sum_[32] = {};
  int shape_count_ = 0;
  fit::FitOptions fit_opt_;
  fit::FitFrame ff_;
  measure::Measurements meas_;
  double psi_[fit::kMaxParams] = {};
  io::SkeletonDesc skel_;
  io::SkinnedMeshDesc mesh_;
  std::vector<int> mesh_joint_;        // vertex -> joint
  std::vector<double> rest_joints_;    // [62][3] camera-frame rest
  std::vector<double> mesh_rest_;      // [V][3] doubles
  bool have_prev_ = false;
};

}  // namespace capture
}  // namespace mtc
