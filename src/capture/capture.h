// capture/capture.h — the whole per-frame pipeline behind `mtc capture` and libmtc's C API:
//
//   RGB8 frame ──stage 1 (measure::Frontend)──▶ Measurements ──adapter──▶ fit::FitFrame
//     ──stage 2 (fit::SequenceFitter: cold first frame, warm after, shape φ shared over the
//     sequence)──▶ Ψ = (θ, φ, σ, t)
//     ──stage 3 (track::Tracker, Sec. 3.4: texture of the previous frame at its refined Ψ_i^+,
//     flow from the synthetic image to this frame, Eq. 3.16 from Ψ_{i+1}; video with the body
//     model only, CaptureOptions::track)──▶ Ψ^+ ──▶ posed joints (camera frame), projections
// Stage 2 keeps its own warm-start state (Ψ, not Ψ^+), so its output does not depend on stage 3;
// stage 3 restarts (Ψ^+ = Ψ) on the first frame of a clip and after a frame without a person.
//
// Stage-2 model (CaptureOptions::model):
//   "body"     (default) the open total-body model models/body.mtcmodel (model/body_model.h)
//              through fit::ModelSource: 62 joints, shape φ, expression σ (the first
//              ModelSource::kExprFit fitted), the skinned MakeHuman mesh with UVs for the glTF,
//              OBJ and overlay outputs, expression bases as glTF morph targets.
//   "skeleton" fit::SkeletonSource: the same 62-joint skeleton without a surface (10 bone-length
//              modes, no σ); the mesh outputs use a proxy mesh of one octahedron per bone.
// Measurements -> FitFrame: fit::frame_from_measurements (the layout says which landmark
// measures which keypoint).
//
// Frames and units
//   image : pixels, x right, y down, origin at the top-left corner of the top-left pixel.
//   camera: metres, x right, y down, z forward; pinhole K from --focal or
//           PinholeCamera::default_for (fx = fy = max(W, H)).
//   θ     : axis-angle radians per joint, parent-relative in the rest (model) axes; θ_0 global.
//   t     : camera-frame position of the pelvis (joint 0), metres.
//
// Memory: init() sizes every buffer; process(), measure() and fit() allocate nothing
// (tests/test_capture.cpp, tests/test_harden.cpp count).
// Threads: the pool is used by stage 1's nets and stage 3's texture mapper and flow, whose
// results do not depend on the thread count; stage 2 and the LMs are single-threaded. Output is
// identical for any thread count.
// Pipelining (capture/pipeline.h): process() = front() (stages 1-2) then back() (stage 3 and the
// posed joints). Stage 1 of frame i+1 needs only stage 1's own state from frame i (the frontend's
// ROIs and their one-euro filter) and stage 2 only its own warm start, never stage 3, so
// front(i+1) may run on one thread while back(i) runs on another; init() with two pools gives
// each side its own.
#pragma once
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "fit/camera_pitch.h"
#include "fit/fitter.h"
#include "fit/model_source.h"
#include "nn/embedded.h"
#include "fit/skeleton.h"
#include "model/body_model.h"
#include "io/desc.h"
#include "measure/facing.h"
#include "measure/frontend.h"
#include "measure/measurements.h"
#include "track/tracker.h"

namespace mtc {
namespace capture {

constexpr int kJoints = model::kNumJoints;
constexpr int kParts = 5;  // body, left hand, right hand, face, feet (io::Part order)

// Adam's 62-joint tree, as the body model defines it (model/body_model.h).
using model::kJointNames;
using model::kJointParents;

struct CaptureOptions {
  std::string model = "body";     // body | skeleton (above)
  std::string model_file;         // default models_dir/body.mtcmodel
  int morph_targets = 10;         // expression bases exported as glTF morph targets
  // Folder of the .mtcnet files and body.mtcmodel; nn::kEmbeddedDir ("embedded:", the default in
  // a make EMBED=1 build) reads the copies linked into the binary and opens no file.
  std::string models_dir = nn::default_models_dir();
  std::string people_detector = "blazepose";  // measure::FrontendOptions::people_detector (capture/people.h)
  bool movenet_on_demand = false;             // measure::FrontendOptions::movenet_on_demand
  std::string body_net = "full";  // lite | full | heavy
  bool hands = true, face = true;
  bool upper_body = false;  // Section 4.5: torso and legs assumed to point down, legs ignored
  double focal_px = 0;      // 0: default_for (max(W, H))
  // The world's down direction in the camera frame (unit; camera frame of core/camera.h), when
  // the camera's pitch and roll are known (a levelled tripod, a phone's IMU): stage 2's gravity
  // prior (fit::FitWeights::gravity_torso / gravity_legs) pulls the body upright in the world.
  bool has_gravity = false;
  double gravity_down[3] = {0, 1, 0};
  // Without a known gravity: the camera's pitch estimated from the body measurements
  // (fit/camera_pitch.h) and used as a known pitch is (docs/e2e.md "The camera's pitch from the
  // video"). On video the running median of the first pitch_frames frames' estimates, then held;
  // an image (video = false) uses its own. Not with upper_body (the estimate needs the legs).
  // Off by default: on the benchmark's tuning parts it lowers the error, on its held-out parts
  // it raises it (near-level cameras get a wrong pitch; docs/e2e.md).
  bool estimate_pitch = false;
  int pitch_frames = 10;
  bool track = true;        // stage 3 on video with the body model (--no-track: off)
  track::TrackOptions track_options;  // stage 3's weights, rounds, flow (track/options.h)
  bool video = true;        // frames are consecutive (ROI tracking, warm starts)
  double fps = 30;          // frame rate of the input (timestamps of the ROI smoothing, stage 1)
  int shape_frames = 5;     // frames over which φ is averaged before it is held (Section 3.3.2)
  bool bound_sigma = false;  // σ fitted in [0, 1] (fit::FitWeights::sigma_min/max; ARKit weights)
  // Stage 2's weights for the body model: fit::FitWeights::for_landmark_nets() (true: measurements
  // from the nets, docs/fit.md "Weights for real measurements") or the FitWeights defaults
  // (false: measurements as precise as the synthetic checks', e.g. track_eval --mode gt).
  bool landmark_weights = true;
  // Stage 2's joint-limit weight w_lim (fit::FitWeights::limits_body) and body POF weight
  // w_POF^B (fit::FitWeights::pof_body); < 0: the weights' own.
  double joint_limit_weight = -1, body_pof_weight = -1;
  // Stage 3's buffers (~170 B per frame pixel, track::Tracker::init) are planned by init() (false)
  // or by the first back() (true), once a whole frame has been read: `mtc capture` sets it, so a
  // stream whose header claims a large frame and whose pixels never arrive costs no more than
  // the pixels read. Either way nothing is allocated after the first frame.
  bool plan_track_at_first_frame = false;
  // Front/back guard on video (measure::FacingGuard, docs/e2e.md "Front/back"): a frame whose
  // BlazePose facing jumps from clearly front to clearly back (or the reverse) against the
  // previous frame is fitted with its left/right labelling swapped and its depths mirrored, so
  // the facing continues. Off by default: on the benchmark's tuning clips it never fires, and
  // on track_eval's synthetic clip the one jump is BlazePose correcting a wrong first frame.
  bool facing_check = false;
  // Stage 1's person search falls back to MoveNet MultiPose when BlazePose's detector finds
  // nobody (measure::FrontendOptions::movenet_fallback; docs/e2e.md "Detection fallback": it
  // finds the people cut at the knees that the detector misses on the tuning part). Off by
  // default: MoveNet is not linked into every build (EMBED=1 NETS=lite). false: the detector alone.
  bool movenet_fallback = false;
};

// Why a stage-2 fit is not written as a confident pose (FrameResult::implausible), each measured
// on the fit's own Ψ and the frame's stage-1 measurements:
enum : int {
  kImplausiblePrior = 1,      // body pose prior score (Eq. 3.6) above kPriorScoreFactor x the largest
                              // score of the prior's held-out CMU frames
  kImplausibleLimits = 2,     // a body joint angle (toes excepted) beyond the model's limits by more than kLimitMarginRad
  kImplausibleReproj = 4,     // RMS reprojection error above kReprojTorsoFraction x the measured torso (px)
  kImplausibleUpsideDown = 8, // fitted torso (pelvis -> neck, projected) against the detected one (mid-hip ->
                              // mid-shoulder): more than 90 deg apart, or shorter than kTorsoMinFraction of it;
                              // or the fitted torso within 45 deg of the image's down direction
  kImplausibleRootSpeed = 16, // pelvis faster than kMaxRootSpeed since the previous frame (video)
};
constexpr double kPriorScoreFactor = 4.0;
constexpr double kLimitMarginRad = 0.35;
constexpr double kReprojTorsoFraction = 0.5;
constexpr double kTorsoMinFraction = 0.3;
constexpr double kMaxRootSpeed = 10.0;  // m/s
// Front/back guard: BlazePose's facing (measure::world_facing) beyond ±kFacingClear m² is
// clearly front or back: about ±0.2 m² straight on, 0.10–0.15 m² at 55–60 degrees from the
// front, within ±0.075 m² in the side views of the benchmark's tuning clips (docs/e2e.md)
constexpr float kFacingClear = 0.1f;
constexpr float kImplausibleConfidence = 0.1f;  // body confidence of a kept implausible pose

// One frame's result. Fixed size; copying it is a memcpy.
struct FrameResult {
  int frame = 0;
  bool person = false;               // stage 1 found a body and stage 2 fitted it
  double theta[kJoints][3] = {};     // θ
  int num_shape = 0;
  double phi[model::kMaxShape] = {};   // φ
  int num_expr = 0;
  double sigma[model::kMaxExpr] = {};  // σ (empty with the skeleton model)
  double t[3] = {};
  double joints3d[kJoints][3] = {};  // camera frame, metres
  double joints2d[kJoints][2] = {};  // image px
  double rot_global[kJoints][9] = {};  // Rg_j, camera frame, row-major
  float confidence[kParts] = {};     // io::Part order
  bool seen[kParts] = {};
  double rms_reproj_px = 0;
  // Plausibility of stage 2's fit (Capture::implausible_): bits of kImplausible* of the written
  // fit (prior, limits: kept with body confidence <= kImplausibleConfidence; reprojection, upside
  // down, root speed: re-initialised, then rejected, person = false) or, with reinitialised, of
  // the warm fit that a cold one replaced.
  int implausible = 0;
  bool reinitialised = false;
  // Stage 2 fitted this frame cold (the first frame of a person or after a gap, a restart, a lost
  // or re-initialised fit): the motion does not continue from the previous frame (capture/smooth.h
  // smooths within such segments only).
  bool cold = false;
  // Front/back guard (CaptureOptions::facing_check): stage 2 fitted stage 1's body with its
  // left/right labelling swapped (measure::swap_facing)
  bool facing_swapped = false;
  bool tracked = false;              // stage 3 refined this frame (θ, t are Ψ^+)
  int track_vertices = 0;            // F_tex vertices of stage 3
  int track_half_res_flows = 0;      // stage 3's flows at half resolution (track::TrackReport::half_res_flows)
  double ms_stage1 = 0, ms_stage2 = 0, ms_stage3 = 0;  // wall clock
  // CPU time of the thread that ran each stage (CLOCK_THREAD_CPUTIME_ID; a pool's workers are not
  // included): with single-threaded stages, the work itself, whatever the machine's load.
  double cpu_stage1 = 0, cpu_stage2 = 0, cpu_stage3 = 0;
  measure::FrontendTimes stage1_times;  // the frontend's per-net timings of this frame
};

enum : int { kRestartFit = 1, kRestartPerson = 2 };  // FrontResult::restart

// Stages 1-2 of one frame (Capture::front), what stage 3 (Capture::back) needs. Fixed size.
struct FrontResult {
  FrameResult r;               // everything but stage 3 (final when stage 3 is off)
  measure::Measurements meas;  // stage 1: image px / camera axes as measure/measurements.h
  fit::FitFrame ff;            // stage 2's observations (stage 3 reuses them)
  double psi[fit::kMaxParams] = {};  // stage 2's Ψ (valid when r.person)
  // Stages 2 and 3 restart at this frame, set by a caller whose Capture now follows someone else
  // (capture/people.h), so that each restart happens in fit() and back(), on its own stage's
  // side of a pipeline: kRestartFit stage 2 cold with the shared shape φ forgotten and stage 3
  // with Ψ^+ = Ψ; kRestartPerson also the last root position (the root-speed check's).
  int restart = 0;
};

class Capture {
 public:
  Capture() = default;
  Capture(const Capture&) = delete;
  Capture& operator=(const Capture&) = delete;

  // Loads the nets and plans every buffer for WIDTH x HEIGHT frames. POOL may be null and must
  // outlive the Capture.
  Status init(const CaptureOptions& opt, int width, int height, ThreadPool* pool);
  // The same with one pool for stage 1 (POOL1) and one for stage 3 (POOL23), for running front()
  // and back() concurrently on two threads: the pools must then be distinct (a ThreadPool
  // serves one caller at a time) or null. Either may be null. (Stage 2 is single-threaded.)
  Status init(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23);
  // Another person's Capture: SRC's options, frame size and model, its nets' weights shared
  // (measure::Frontend::init_shared), every state and arena of its own (capture/people.h) except
  // stage 3's scratch buffers (track::Tracker keeps no state between frames), which are SRC's:
  // back() of SRC and of this Capture must not run at the same time. DETECTOR false: no person
  // detector of its own (its arena saved; set_person_search(true) and detect_people then fail).
  Status init_shared(const Capture& src, ThreadPool* pool1, ThreadPool* pool23, bool detector = true);
  // After the last frame: frees the nets and stage 3's planned buffers, so that writing the
  // outputs (the GLB is built in memory) does not add to the run's peak; camera(), the body
  // model and the motion record stay. No frame can be processed afterwards.
  void release_frame_buffers();
  // One frame (width x height x 3, RGB8). A frame with nobody gives person = false and Ok; the
  // next frame with a person starts the fit cold. = front() then back().
  Status process(const ImageU8& frame, int frame_index, FrameResult* out);
  // Stages 1-2 of FRAME into FR. Stage 1 of frame i+1 depends on frame i only through the
  // frontend's tracking state, stage 2 only through its own warm start (Ψ, never Ψ^+: see the
  // top), so front() touches the frontend, the fitter and their state, and back() the tracker,
  // the outputs' evaluator and theirs: front(i+1) may run on one thread while back(i) runs on
  // another (distinct pools, see init()). Every frame goes through front() and then back(), both
  // in frame order.
  Status front(const ImageU8& frame, int frame_index, FrontResult* fr);
  // front() in its two halves, for callers that look at stage 1's measurements before stage 2
  // (capture/people.h drops a hand that belongs to another person): measure() = stage 1 into
  // FR->meas and the confidences; fit() = stage 2 from FR->meas (after any edits of its hands).
  Status measure(const ImageU8& frame, int frame_index, FrontResult* fr);
  Status fit(int frame_index, FrontResult* fr);
  // The next frame starts a new person from ROI (a detection, image px): stage 1's tracking is
  // forgotten and stage 1 begins at ROI. Stages 2 and 3 restart when the caller sets
  // FrontResult::restart on the next frame fitted (capture/people.h).
  void seed_body_roi(const measure::RotatedRect& roi);
  // Stage 1 runs the person detector when it has lost its person (on: one person per Capture,
  // the default) or measures only seeded and tracked ROIs (off: one person of several).
  void set_person_search(bool on) { fe_.set_detect(on); }
  bool tracking_person() const { return fe_.tracking_body(); }
  // Every person the detector finds (measure::Frontend::detect_people); changes no state.
  Status detect_people(const ImageU8& frame, float min_score, measure::PersonDetection* out, int capacity, int* n) {
    return fe_.detect_people(frame, min_score, out, capacity, n);
  }
  Status detect_people_tiled(const ImageU8& frame, float min_score, int tile_rows, measure::PersonDetection* out,
                             int capacity, int* n) {
    return fe_.detect_people_tiled(frame, min_score, tile_rows, out, capacity, n);
  }
  // The person the one-person path starts from (measure::Frontend::detect_best); changes no state.
  Status detect_best(const ImageU8& frame, measure::PersonDetection* out, bool* found) {
    return fe_.detect_best(frame, out, found);
  }
  // detect_best and the person detector's every detection from the same run
  // (measure::Frontend::detect_best_and_people); changes no state.
  Status detect_best_and_people(const ImageU8& frame, measure::PersonDetection* best, bool* found, float min_score,
                                measure::PersonDetection* out, int capacity, int* n) {
    return fe_.detect_best_and_people(frame, best, found, min_score, out, capacity, n);
  }
  // MoveNet on demand (CaptureOptions::movenet_on_demand; measure::Frontend::load_movenet).
  Status load_movenet() { return fe_.load_movenet(); }
  bool movenet_loaded() const { return fe_.movenet_loaded(); }
  // MoveNet's people (measure::Frontend::detect_movenet, last_movenet); change no state.
  Status detect_movenet(const ImageU8& frame, measure::MoveNetPerson* out, int* n) {
    return fe_.detect_movenet(frame, out, n);
  }
  Status detect_movenet_square(const ImageU8& frame, float x0, float y0, float side, float min_score,
                               measure::MoveNetPerson* out, int* n) {
    return fe_.detect_movenet_square(frame, x0, y0, side, min_score, out, n);
  }
  int last_movenet(measure::MoveNetPerson* out) const { return fe_.last_movenet(out); }
  // Stage 3 and the posed joints of the frame FR came from (FRAME: the same image).
  Status back(const ImageU8& frame, const FrontResult& fr, FrameResult* out);
  // Stages 2-3 only, on measurements FF given in the stage-2 layout (fit/source.h) instead of
  // stage 1's: for evaluations with synthetic measurements (tools/track_eval). Same state and
  // outputs as process().
  Status process_measured(const ImageU8& frame, int frame_index, const fit::FitFrame& ff, FrameResult* out);
  const fit::Layout& layout() const { return src_->layout(); }
  void reset();  // forget tracking and the shared shape

  // front() and back() may run at the same time on two threads: their pools are distinct, or
  // are the same pool that never runs tasks on other threads (null, or size 1 without guests).
  bool can_pipeline() const {
    return pool1_ != pool23_ || !pool1_ || (pool1_->size() == 1 && !pool1_->guests_allowed());
  }
  const PinholeCamera& camera() const { return cam_; }
  const measure::Measurements& measurements() const { return front_.meas; }  // of the last process()
  const measure::Frontend& frontend() const { return fe_; }
  // Stage 1's net buffers (measure::Frontend::buffers / use_buffers): the people of
  // capture/people.h take turns on one set per concurrent task.
  measure::Frontend::Buffers net_buffers() const { return fe_.buffers(); }
  Status use_net_buffers(const measure::Frontend::Buffers& b) { return fe_.use_buffers(b); }
  // The person detector's (detect_best's) buffers (measure::Frontend::detector_buffers).
  nn::Net::Buffers detector_buffers() const { return fe_.detector_buffers(); }
  Status use_detector_buffers(const nn::Net::Buffers& b) { return fe_.use_detector_buffers(b); }
  // Stage 3 runs: body model, video input, CaptureOptions::track.
  bool tracking() const { return track_on_; }
  const std::string& model_name() const { return opt_.model; }
  bool has_body_model() const { return use_body_; }
  const model::BodyModel* body_model() const { return use_body_ ? model_ : nullptr; }  // null: skeleton
  const CaptureOptions& options() const { return opt_; }
  // The camera pitch stage 2 used on the last fitted frame (CaptureOptions::estimate_pitch),
  // degrees below the horizontal; false before any frame gave an estimate.
  bool estimated_pitch(double* deg) const {
    if (pitch_est_.count() == 0) return false;
    *deg = pitch_est_.median_deg();
    return true;
  }

 private:
  Status init_(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23,
               const Capture* share);
  Status check_frame_(const ImageU8& frame, int frame_index) const;
  void reset_fit_();  // reset() of stage 2's state (warm start, shared shape, root speed)
  Status fit_stage2_(int frame_index, std::chrono::steady_clock::time_point t1, FrontResult* fr);
  int implausible_(const fit::FitFrame& ff, const fit::FitReport& rep, int frame_index);
  void finish_(const double* psi_out, FrameResult* out);  // θ, φ, σ, t, joints of PSI_OUT
  void to_params(const double* psi, model::Params* p) const;
  CaptureOptions opt_;
  PinholeCamera cam_;
  measure::Frontend fe_;
  fit::SkeletonSource skel_src_;
  model::BodyModel body_;
  const model::BodyModel* model_ = &body_;  // init_shared: the source's
  fit::ModelSource model_src_;
  fit::KeypointSource* src_ = nullptr;
  bool use_body_ = false;
  fit::Fitter fitter_;
  fit::PitchEstimate pitch_est_;  // CaptureOptions::estimate_pitch; cleared by reset()
  double last_pitch_deg_ = NAN;   // the pitch the previous fitted frame used (NaN: none)
  double phi_sum_[model::kMaxShape] = {};
  int shape_count_ = 0;
  fit::FitOptions fit_opt_;
  FrontResult front_;  // process()'s
  ThreadPool *pool1_ = nullptr, *pool23_ = nullptr;
  model::Evaluator fin_ev_;  // finish_'s (the outputs pose their mesh with their own)
  model::Params final_;
  double psi_[fit::kMaxParams] = {};
  bool have_prev_ = false;
  measure::FacingGuard facing_{kFacingClear};  // front/back guard (CaptureOptions::facing_check)
  double prior_max_ = 0;           // plausibility: the largest prior score of the held-out frames
  double last_root_[3] = {};       // pelvis of the last written frame (camera frame, m)
  int last_root_frame_ = -1;       // its frame index (-1: none, or not the previous frame)
  // stage 3
  bool track_on_ = false, have_track_prev_ = false;
  bool track_planned_ = false;  // tracker_.init done (see CaptureOptions::plan_track_at_first_frame)
  Status plan_track_();
  track::Tracker tracker_;
  bool share_detector_ = true;  // init_shared's DETECTOR
  track::Tracker* trk_ = &tracker_;  // init_shared: the source's (its back() and ours never overlap)
  track::KeptFrame prev_frame_;  // I_i at stage 3's working resolution (track::Tracker::keep)
  model::Params prev_plus_;    // Ψ_i^+
  model::Params stage2_, plus_;
};

}  // namespace capture
}  // namespace mtc
