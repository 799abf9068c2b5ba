// measure/frontend.h — stage 1: find and follow one person and produce Measurements.
//
// Per frame: (no body ROI from the previous frame) person detector on the letterboxed frame ->
// alignment ROI -> body net on the aligned 256x256 crop -> 33 landmarks (image px), world
// landmarks (metres, camera axes), pose flag -> next frame's body ROI from the net's auxiliary
// alignment rows, one-euro filtered over time as in MediaPipe's pose graph (smoothing.h)
// (tracking; re-detection when the flag drops below min_tracking or the ROI leaves the frame).
// Stills (tracking off): the detector's ROI is re-cropped from the net's own alignment rows
// within the frame (refine_detected_roi). Hands: ROI from the body's wrist/index/pinky (or the previous frame's hand) ->
// hand net -> 21 landmarks + world + flag + handedness. Face: ROI from the body's face landmarks
// (or the previous mesh) -> face mesh -> 468 landmarks + flag. A fresh (body-derived) hand or face
// ROI is refined once by re-running the net on the ROI of its own landmarks.
// Threads: a tracked frame on a pool of 2+ threads runs the body net, the tracked hands (one net
// instance per side) and the tracked face as concurrent pool tasks, each net single-threaded;
// otherwise each net splits its own layers over the pool. Either way the output bytes are the
// same for any thread count (results of concurrent tasks are used only where the sequential
// order would compute the same thing).
// Input: RGB8 frame (core/image.h). Output: Measurements (measurements.h). All buffers are the
// nets' own arenas and fixed members: process() allocates nothing.
#pragma once
#include <string>

#include "core/image.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "measure/detector.h"
#include "measure/geometry.h"
#include "measure/measurements.h"
#include "nn/net.h"

namespace mtc {
namespace measure {

struct FrontendOptions {
  std::string models_dir = "models";
  // person detector: models/<detector>.mtcnet. Default: the weights MediaPipe Holistic runs
  // (pose_detection.tflite mapped onto our graph, mk/measure.mk); "blazepose-detector" is the
  // TFJS export, whose first ROI differs from Holistic's (use refine_detected_roi = 1 with it).
  std::string detector = "blazepose-detector-holistic";
  std::string body_net = "full";    // lite | full | heavy -> models/blazepose-<net>.mtcnet
  std::string hand_net = "full";    // lite | full -> models/handlandmark-<net>.mtcnet
  bool hands = true, face = true;
  bool tracking = true;             // video: ROIs follow from the previous frame
  bool heatmap_refine = true;       // refine 2D body keypoints from the net's heatmap
  int refine_detected_roi = 0;      // stills (tracking off): after the detection, rerun the body
                                    // net this many times on the ROI of its own alignment rows --
                                    // the re-crop MediaPipe's tracking makes on the next frame; in
                                    // a video the next frame makes it (as in MediaPipe's graph).
                                    // 0 = Holistic's single pass on a still (right for its detector)
  int refine_part_roi = 1;          // same for a fresh (body-derived) hand or face ROI
  float min_detection = 0.5f;       // detector score
  // The detector of detect_people_tiled (several people): "blazepose" (the person detector
  // above, on the frame and on tiles), "movenet" (MoveNet MultiPose on the whole frame,
  // models/movenet-multipose.mtcnet, measure/movenet.h: up to 6 people) or "both" (the union,
  // one detection per person). "movenet" and "both" load MoveNet at init (unless
  // movenet_on_demand); process() never uses it.
  std::string people_detector = "blazepose";
  // "movenet" / "both": MoveNet is not loaded at init but by load_movenet(), when a caller finds
  // that a scene may hold someone the person detector alone would not find (capture/people.h).
  bool movenet_on_demand = false;
  // process(): when the person detector finds nobody, MoveNet MultiPose's most confident person
  // (score >= kMinPeopleDetection) gives the body ROI (detection_from_movenet); the body net's
  // flag still decides. Loads MoveNet at init. (docs/e2e.md "Detection fallback")
  bool movenet_fallback = false;
  float min_tracking = 0.5f;        // body pose flag
  float min_hand_flag = 0.5f;
  float min_face_flag = 0.5f;
  float min_wrist_visibility = 0.1f;  // a hand is searched for only when its wrist is this visible
  float min_face_visibility = 0.5f;   // ... and the face when the nose is
  bool smooth_body_roi = true;        // one-euro filter on the alignment points that give the next
                                      // frame's body ROI (MediaPipe's pose graph; smoothing.h)
  double fps = 30;                    // frame rate for timestamps when process() gets none
  bool detect = true;                 // process() runs the person detector when it has no body ROI;
                                      // false: only a seeded or tracked ROI is measured (one person
                                      // of several, capture/people.h, never jumps to another one)
};

// Timings of the last process() call, ms. detector..total: wall clock (with concurrent nets, the
// per-net times overlap and add up to more than total); cpu: CPU time of the whole process
// during the call (all threads, including pool workers waiting for work).
struct FrontendTimes {
  double detector = 0, body = 0, hands = 0, face = 0, total = 0, cpu = 0;
  bool detected = false;    // the detector ran this frame
  bool concurrent = false;  // body, hands and face nets ran as concurrent tasks (tracked frame)
  // concurrent frames: CPU time of each task on its own thread (body, left hand, right hand,
  // face; 0 = did not run), for estimating the idle-machine wall time from a loaded one
  double task_cpu[4] = {0, 0, 0, 0};
  double serial_cpu = 0;  // CPU time of the calling thread outside the concurrent tasks
};

// Detector score from which detect_people() candidates are tried by the body net (see there).
constexpr float kMinPeopleDetection = 0.2f;

// One person found by the person detector (Frontend::detect_people), image px.
struct PersonDetection {
  float score = 0;                               // detector confidence (sigmoid)
  float xmin = 0, ymin = 0, xmax = 0, ymax = 0;  // the detector's box
  RotatedRect roi;                               // the body net's alignment ROI for this person
};

// Whether two detections are one person: their face boxes (the detector's box) overlap by more
// than 0.3 of their union or 0.6 of the smaller one. People side by side have body ROIs that
// overlap by most of their size, but faces apart.
bool same_face(const PersonDetection& a, const PersonDetection& b);

struct MoveNetPerson;
// A MoveNet person (image px) as a detection: the box is the face's (the square around the
// nose, eyes and ears that MoveNet sees, side 1.5 times their extent and at least a tenth of the
// body's; without them, the top fifth of the person's box), so that same_face() compares like
// with like; the body ROI is the BlazePose alignment rule's (body_roi_from_alignment) with the
// hip centre and a scale point at the distance of the farthest keypoint (times 1.1, at least
// half the box height), towards the shoulders, from keypoints scoring 0.3 or more; without both
// hips that sure, the box centre and 0.55 times the box's longer side.
PersonDetection detection_from_movenet(const MoveNetPerson& p);

class Frontend {
 public:
  Frontend();
  ~Frontend();
  Frontend(const Frontend&) = delete;
  Frontend& operator=(const Frontend&) = delete;

  // Loads the nets (allocates; start-up). POOL may be null; it must outlive the Frontend.
  Status init(const FrontendOptions& opt, ThreadPool* pool);
  // The same options and nets as SRC (initialised), sharing its weights with arenas and tracking
  // state of its own (nn::Net::replicate): one Frontend per person, one copy of the weights.
  // WITH_DETECTOR false: no person detector (a person of several, seeded with seed_body_roi and
  // set_detect(false)): its activation arena is not allocated, and a call that needs the
  // detector returns an error.
  Status init_shared(const Frontend& src, ThreadPool* pool, bool with_detector = true);
  // Every person the detector finds in FRAME with a score of at least MIN_SCORE (weighted NMS; at
  // most CAPACITY, most confident first); *N = how many. Changes no tracking state. No allocation.
  // The detector keys on the face and head: a person seen from behind scores low (0.22 for the
  // man facing away in basketball1.png, against 0.89 for the one facing the camera), so a search
  // for several people takes kMinPeopleDetection and lets the body net's pose flag confirm.
  Status detect_people(const ImageU8& frame, float min_score, PersonDetection* out, int capacity, int* n);
  // detect_people() on the whole frame and, TILE_ROWS >= 1, also on square tiles of side
  // 2H / (TILE_ROWS + 1) overlapping by half (rows x columns covering the frame): the detector
  // sees the frame at 224 px, where a 100 px tall person of a 480 px frame has a face of a few
  // pixels; a tile enlarges it (TILE_ROWS + 1) / 2 times. A tile's detection whose body ROI the
  // tile cuts is dropped (a tile sees part of a large person); a detection whose face box is the
  // same as a more confident one's (same_face) is that person; OUT most confident first.
  // FrontendOptions::people_detector "movenet": MoveNet's people instead (detection_from_movenet;
  // TILE_ROWS unused); "both": MoveNet's and the person detector's, merged as above.
  Status detect_people_tiled(const ImageU8& frame, float min_score, int tile_rows, PersonDetection* out, int capacity,
                             int* n);
  // The person process() starts from when it has no body ROI: the person detector on the whole
  // frame (letterboxed to 224 px) at FrontendOptions::min_detection, its most confident
  // detection after weighted NMS; *FOUND false when none. Changes no tracking state. No allocation.
  Status detect_best(const ImageU8& frame, PersonDetection* out, bool* found);
  // detect_best() and, from the same run of the person detector on the whole frame (letterboxed
  // to 224 px), every detection with a score of at least MIN_SCORE (weighted NMS, most confident
  // first, at most CAPACITY into OUT, *N of them), whatever people_detector says: BEST is
  // detect_best()'s, byte for byte. Changes no tracking state. No allocation.
  Status detect_best_and_people(const ImageU8& frame, PersonDetection* best, bool* found, float min_score,
                                PersonDetection* out, int capacity, int* n);
  // movenet_on_demand: MoveNet loaded now (allocates: its weights, and one new arena and weight
  // scratch that it shares with the nets that share one as init() plans them, in place of theirs,
  // so buffers() and detector_buffers() change; an event, not per frame; a no-op when it is
  // loaded), and whether it is loaded.
  Status load_movenet();
  bool movenet_loaded() const;
  // MoveNet MultiPose's kMoveNetPeople candidates in FRAME, every score, most confident first,
  // boxes and keypoints in image px, into OUT (capacity kMoveNetPeople); *N = how many. Needs
  // MoveNet loaded (movenet_loaded()). Changes no tracking state. No allocation.
  Status detect_movenet(const ImageU8& frame, MoveNetPerson* out, int* n);
  // The same on the square of FRAME at (X0, Y0) of side SIDE (image px; MoveNet::detect_square):
  // the candidates scoring MIN_SCORE or more. Leaves last_movenet() as it was.
  Status detect_movenet_square(const ImageU8& frame, float x0, float y0, float side, float min_score, MoveNetPerson* out,
                               int* n);
  // The candidates of the last MoveNet run (detect_people(_tiled) or detect_movenet), as
  // detect_movenet gives them, into OUT (capacity kMoveNetPeople); returns how many.
  int last_movenet(MoveNetPerson* out) const;
  // detect_people(_tiled), detect_movenet, detect_best and process() of one Frontend run one
  // after the other, never at once: the person detector, MoveNet and (on a pool of fewer than 2
  // threads) the landmark nets share one activation arena.
  // The next process() starts its body from ROI as if it had been tracked from the previous
  // frame (a detection assigned to this Frontend's person), with the ROI smoothing restarted;
  // hands and face are searched afresh from the body.
  void seed_body_roi(const RotatedRect& roi);
  void set_detect(bool on);  // FrontendOptions::detect
  // The activation buffers process() runs its body, hand and face nets on (nn::Net::Buffers),
  // and a switch to another set: several people's Frontends (replicas of one, init_shared) take
  // turns on one set per concurrent task instead of one set each (capture/people.h). use_buffers
  // copies pointers (no allocation) and fails when a set is smaller than a net's plan; the person
  // detector and MoveNet keep their own. Outputs are unchanged byte for byte.
  struct Buffers {
    nn::Net::Buffers body, hand[2], face;
  };
  Buffers buffers() const;
  Status use_buffers(const Buffers& b);
  // The person detector's activation arena and weight scratch (nn::Net::buffers / use_buffers):
  // a caller runs detect_best on another set while detect_people runs MoveNet on this one
  // (capture/people.h); use_detector_buffers fails when B is smaller than the detector's plan.
  nn::Net::Buffers detector_buffers() const;
  Status use_detector_buffers(const nn::Net::Buffers& b);
  // Whether process() will start from a tracked body ROI, and that ROI (image px).
  bool tracking_body() const;
  RotatedRect next_body_roi() const;
  // One frame. FRAME_INDEX is recorded in the output. TIME_S: the frame's time in seconds (for
  // the ROI smoothing); negative -> frame_index / opt.fps. An image with nobody gives an empty
  // Measurements (body_found false) and Ok.
  Status process(const ImageU8& frame, int frame_index, Measurements* out, double time_s = -1);
  void reset();  // forget all tracking state (next frame runs the detector)
  // Frees the nets (weights, arenas) once no frame is left to measure (a run's outputs are
  // written after it); process() then fails until init() again.
  void release_nets();

  const FrontendTimes& times() const { return times_; }
  // ROIs used in the last frame (image px), for overlays; valid when the part was searched.
  RotatedRect body_roi, hand_roi[2], face_roi;
  bool body_roi_valid = false, hand_roi_valid[2] = {false, false}, face_roi_valid = false;

  struct Impl;  // nets, anchors, tracking state (opaque)

 private:
  Impl* impl_;
  FrontendTimes times_;
};

}  // namespace measure
}  // namespace mtc
