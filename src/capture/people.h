// capture/people.h — several people per frame: one Capture (stages 1-3) per person, sharing the
// nets' weights, with identities kept across frames.
//
// Per frame:
//   1. detection: on the first frame, every redetect_every frames (hidden_redetect_every while
//      someone followed is out of sight, calm_redetect_every while one person is followed alone
//      and nobody was lost lately; hidden_redetect_every too while a slot is young and someone
//      else is about), after a person is lost and while nobody is followed, the
//      person detector's full set (measure::Frontend::detect_people, score >= min_detection;
//      with MoveNet also the BlazePose detector's best, with_best_detection, first when MoveNet
//      sees only that person, so that a lone person starts from --max-people 1's ROI; with
//      movenet_on_demand, the BlazePose detector alone until it, the change check or a still
//      image shows that the scene may hold someone else, when MoveNet is loaded);
//      a detection whose alignment ROI lies on a person already followed is skipped, the others
//      start a free slot at their ROI (most confident first), up to max_people; the rest are
//      counted in capped_detections().
//   1b. optionally (young_split_every, off), MoveNet on a square around each young slot's box: a
//      second person there, whom the whole frame showed as one with the slot's, starts a slot.
//   1c. (tile_every, video, MoveNet loaded) MoveNet on the next square of a grid of zoomed squares
//      over the frame every tile_every frames while the scene is not calm (with the frame's
//      detection when one runs, else on its own), the whole grid with a calm detection: people
//      too small for the whole-frame pass at 256 px start slots as step 1's detections do.
//   2. stage 1 per followed person from its tracked ROI only (the slot never runs the detector
//      itself, so it cannot jump to someone else), with mask_others on the frame with the other
//      people's pixels greyed; a slot whose body net loses its person is freed.
//      With movenet_limbs, while two followed people's landmark boxes overlap (or one's overlaps
//      that of someone hidden), MoveNet's people of the frame are matched to them and each
//      person's limb landmarks lying on another MoveNet person's keypoint rather than their own
//      are rejected (measure/limbs.h).
//   3. one person, one body: a slot whose box holds two other slots' people spans them and is
//      given up; two slots on the same person (body boxes overlapping by more than
//      max_duplicate_iou, or the smaller inside the other by more than max_duplicate_contained)
//      keep the one that stood in front in the previous frame (box bottom lower by more than
//      duplicate_depth_margin), else the one whose box moved least since the previous frame
//      (then the older id); a person under min_person_px tall (all 33 landmarks, seen or not),
//      or touching the frame edge with under half its landmarks visible and without the face and
//      a shoulder in view (a close-up is fitted), is not fitted.
//   4. identities (measure::IdentityTracker): box, COCO keypoints and torso/leg colour; a slot
//      whose id changes (someone else now) restarts stages 2-3 cold.
//   5. hands: a hand found from a person's wrist is kept only when its own wrist lies nearer to that
//      person's wrists than to anyone else's (measure::wrist_owner); a face only when its mesh's
//      centre lies nearer to that person's nose than to anyone else's. Optionally (off), while
//      the person overlaps someone: unsure arm landmarks rejected (unsure_limbs), hands that
//      disagree with the person's seen wrist dropped (hand_wrist_agree), elbows and wrists on a
//      hidden person's predicted keypoints rejected or held (hidden_claim, hold_claimed).
//   6. stage 2 per fitted person (front()), then stage 3 per person in slot order (back()).
// Output: one PersonFrame per fitted person, sorted by id.
// Pipelining: process() = front() (steps 1-5 and stage 2) then back() (stage 3 per person, in
// slot order). front() of frame i+1 may run on one thread while back() of frame i runs on another
// (capture/pipeline.h run_people). Stage 1 of frame i+1 needs only stage 1's own state (the
// frontend's ROIs and filter), stage 2 only its own warm start and stage 3 its own I_i, Ψ_i⁺
// (capture.h); here stages 1-2 are front()'s and stage 3 is back()'s, as in Capture::front() /
// back(), and a slot that now follows someone else (a new detection, an id change) restarts
// them through FrontResult::restart, which Capture::fit() and Capture::back() apply on their
// side. So the pipelined order computes the same bytes as the sequential one.
// Threads: with a front pool of 2+ threads, or one that takes guests, the people's stage 1 runs
// side by side (single-threaded tasks, one per concurrent thread, each measuring its share of
// the people in slot order on its own set of net buffers; the detector runs single-threaded), and so
// does stage 2 on the same pool; stage 3 runs person after person with the stage-3 pool
// inside it (one shared tracker). Each person's work reads only their own state and shared
// read-only weights, results are gathered in slot order and no result depends on the thread
// count, so the output is the same for any thread count. Frames and units are capture.h's
// (image px; camera frame, metres).
// Memory: init() makes max_people Captures, or with lazy_slots one, the others when a detection
// needs them, and with movenet_on_demand MoveNet when the gate opens (each slot with its own
// stage-2 buffers and previous frame; the nets' weights and graphs, the body model and stage
// 3's tracker are shared, and stage 1's nets run on one set of activation buffers per
// concurrent task (a slot's own set is zero pages, never written, unless it is a task's),
// borrowed by the person being measured, as is the task's copy of
// the frame with the others greyed; MoveNet and the BlazePose detector run on the first task's
// set, or the detector on the second's beside MoveNet; loaded on demand, MoveNet and the first
// slot's nets move to one new set, measure::Frontend::load_movenet);
// otherwise front(), back() and process() allocate nothing.
#pragma once
#include <memory>
#include <vector>

#include "capture/capture.h"
#include "measure/identity.h"
#include "measure/limbs.h"

namespace mtc {
namespace capture {

constexpr int kMaxPeopleSlots = 8;

struct PeopleOptions {
  int max_people = 8;                   // 1..kMaxPeopleSlots
  int redetect_every = 10;              // frames between detector runs (video)
  // the same while someone followed is out of sight, and while a slot has been followed for
  // under young_frames frames with someone else about (not calm, below): a slot started on two
  // people overlapping, the one behind hidden, is shown that one as they come out, before it
  // slides onto them (young_frames 0: off)
  int hidden_redetect_every = 3;
  int young_frames = 12;
  // While the one person followed alone (calm) is in their first young_frames frames, the change
  // check (calm_check_every) may fire hidden_redetect_every frames after the last detection
  // instead of redetect_every: the detection that found them may have missed someone else in
  // view, whose movement then shows sooner (docs/people.md "A person missed by the first look")
  bool young_change_check = true;
  // a slot's person is followed but not fitted (no output) in its first young_hold_frames frames
  // while someone else is followed: no id is given out while the slot may still be on two
  // people (docs/people.md "Identity switches": fewer switches, lower recall; 0: off)
  int young_hold_frames = 0;
  // Every young_split_every frames of a slot's first young_split_frames (from its first measured
  // frame) while the scene is not calm, MoveNet runs on the square of side young_split_grow times the
  // longer side of the slot's landmark box, centred on it (step 1b): a slot started on two people
  // overlapping, which the whole frame at 256 px shows as one, is seen as two there. When it finds
  // people scoring min_detection or more besides the slot's own (the one whose head and torso
  // keypoints lie nearest the slot's landmarks, or, unless nearer by young_split_margin, the one
  // in front: MoveNet box bottom lowest) with another face and on nobody else followed, each of
  // them starts a slot, and (young_split_reseed) the slot's ROI is seeded from its own person's.
  // A slot it starts never takes the slot's id while young (young_split_not_id). Off by default:
  // two switches fewer on the tuning clips, none on the held-out ones, more mixed joints on
  // both, one MoveNet run per young slot and frame (docs/people.md "Identity switches"). 0: off.
  int young_split_every = 0;
  int young_split_frames = 6;  // at most young_frames
  float young_split_grow = 1.2f;
  float young_split_margin = 0.2f;
  bool young_split_reseed = true;
  // a slot started by the split never takes the id of the slot it was split from while young
  bool young_split_not_id = true;
  float min_detection = measure::kMinPeopleDetection;
  // Step 1c (video, MoveNet loaded, max_people > 1): MoveNet on the squares of a grid over the
  // frame (People::tile_grid: squares of side max(W, H) / tile_zoom, overlapping by a quarter of
  // the side or more), the next square in turn every tile_every frames while the scene is not
  // calm, with the frame's detection when one runs then, else on its own (each such frame costs
  // one more MoveNet run), and (calm_tiles) the whole grid with each calm detection (every
  // calm_redetect_every frames, or the change check's: with MoveNet loaded, the one-person path
  // of movenet_on_demand never runs them). In a square a person is tile_zoom times larger on the
  // net's grid than in the whole-frame pass (pedestrians of 50-100 px in a 640 x 480 street
  // scene, whom the pass at 256 px misses). A square's detection that the square cuts (its
  // MoveNet box within tile_edge_margin of the square's side of a side that is not the frame's
  // edge), that lies on a person followed (the "already followed" test) or on one found by the
  // frame's pass or an earlier square (face boxes: measure::same_face, or centres within the
  // larger face's side) is dropped; the others join the frame's detections after them, most
  // confident first within a square. 0: off.
  int tile_every = 2;
  bool calm_tiles = true;
  float tile_zoom = 2.f;
  float tile_edge_margin = 0.02f;
  // When the whole grid runs (a calm detection), a person that every square seeing them cuts
  // (a body taller than the squares' overlap, or one whose head lies on a square's edge) is kept
  // from the square that cuts them least (their box farthest inside its cutting sides), unless
  // on a person followed or found already; otherwise nobody would find them
  bool tile_keep_least_cut = true;
  int detect_tile_rows = 2;             // detector tiles besides the whole frame (Frontend::detect_people_tiled)
  std::string detector = "movenet";     // measure::FrontendOptions::people_detector: blazepose, movenet, both
  // detector "movenet": every detection also runs the BlazePose person detector on the whole
  // frame and puts its best detection at the one-person threshold first (Capture::detect_best:
  // the person --max-people 1 would follow), so that nobody the one-person path finds is missed
  bool with_best_detection = true;
  float max_duplicate_iou = 0.5f;
  float max_duplicate_contained = 0.7f;  // or the smaller body box lying this much inside the other
  // A slot whose box holds two other slots' boxes (each more than max_duplicate_contained inside
  // it) that are not one person spans two people and is given up (measure::spans_two_boxes)
  bool give_up_spanning = true;
  // Of two slots on one person, the one whose box bottom lay lower in the previous frame (by more
  // than this many box heights: in front, on a ground plane) keeps them; <= 0: not used
  float duplicate_depth_margin = 0.05f;
  float min_person_px = 48;             // height of all 33 landmarks below which a person is not fitted
  // Stage 1 of a person sees the frame with the other people's pixels greyed
  // (measure::grey_out_others): the regions of the others followed (their landmarks of the
  // previous frame) where they lie outside this person's region or in front of them (lower box
  // bottom), and of the people hidden within identity.max_hidden_s (their last keypoints moved
  // by their velocity) outside this person's region. Off by default: on the synthetic scenes it
  // helps only the clips it was tuned on (docs/people.md, "Measured").
  bool mask_others = false;
  // While two followed people's landmark boxes overlap, MoveNet MultiPose runs on the frame (or its
  // detection of this frame is used) and each person's limb landmarks that lie on another MoveNet
  // person's keypoint rather than their own are rejected (measure/limbs.h).
  bool movenet_limbs = false;
  // also while a followed person's box overlaps that of someone hidden within
  // identity.max_hidden_s whom no slot follows (their last box moved by their velocity)
  bool limbs_hidden = true;
  bool limbs_every_frame = false;  // the rule on every frame, overlap or not (for measurement)
  // where the rule ran, the identity step sees each matched person's MoveNet keypoints in place
  // of their BlazePose landmarks
  bool limbs_identity = false;
  measure::LimbOptions limbs;
  // While a person's landmark box overlaps another followed person's, or the last box (moved by
  // their velocity) of someone hidden within identity.max_hidden_s whom no slot follows:
  // unsure_limbs: their elbow and wrist landmarks under unsure_limb_vis are rejected with what
  // hangs from them (measure::reject_unsure_limbs; unsure_legs: the knees and ankles too);
  // hand_wrist_agree > 0: a hand is kept only when the body's wrist on that side is seen and the
  // hand net's wrist lies within hand_wrist_agree of the person's landmark box height of it
  // (measure::detach_disagreeing_hands).
  bool unsure_limbs = false;
  bool unsure_legs = false;
  float unsure_limb_vis = 0.5f;
  float hand_wrist_agree = 0;
  // hidden_claim > 0: a person's elbow or wrist landmark lying within hidden_claim of a hidden
  // person's box height of that person's elbow or wrist, as their identity track last saw it
  // moved by their velocity (someone within identity.max_hidden_s whom no slot follows, their
  // box overlapping this person's), is theirs: rejected with what hangs from it
  // (measure::reject_claimed_limbs).
  float hidden_claim = 0;
  // with hidden_claim: a claimed elbow or wrist is not dropped but held: its landmark of the
  // previous frame (as this step left it), moved with the person's hip centre, at that
  // landmark's visibility; the wrist's hand rows and hand measurements are dropped
  bool hold_claimed = false;
  // Periodic detections while one person is followed alone, with nobody hidden and nobody lost
  // within identity.max_hidden_s (calm): every calm_redetect_every frames, the detector's own
  // pass alone (MoveNet, or the tiles), without the BlazePose detector's best detection.
  int calm_redetect_every = 60;
  // Between them, every calm_check_every frames, a change check: the frame's luminance on a grid
  // of kChangeCellsX x kChangeCellsY cells against the frame of the last detection, outside the
  // followed person's body box then and now (each grown by half its longer side and a cell); when
  // at least change_min_cells cells moved by more than change_level (0-255), someone may have
  // entered and the detection runs now, if the last one was redetect_every frames ago or more
  // (hidden_redetect_every while the person is young: young_change_check) (a moving camera
  // changes every cell: it then detects as often as a scene of several). 0: no check.
  int calm_check_every = 5;
  float change_level = 10;
  int change_min_cells = 2;
  // false: init() makes all max_people slots (nothing is allocated afterwards); true: a slot is
  // made when a detection needs one (the first at init()), so a run costs the memory of the
  // most people followed at once, and a frame with a new person allocates (`mtc capture`).
  bool lazy_slots = false;
  // detector "movenet": MoveNet is loaded only once a scene may hold someone not yet followed
  // (`mtc capture`; false: at init). Until then a detection runs the BlazePose detector alone:
  // its best detection and, from the same run, its every detection at gate_min_detection on the
  // whole frame (the gate). When they show exactly one person, the one already followed or the
  // one the best detection starts, the result is that person (as MoveNet's would have been);
  // anyone else, nobody at all, the change check firing or a still image loads MoveNet, and the
  // frame's detection runs as it would with MoveNet loaded from the start; it then stays loaded.
  // (The BlazePose detector keys on faces: a body seen from the side or behind scores 0.02-0.1.)
  // Without MoveNet in the models (a NETS=lite build), detector "blazepose" for the run.
  bool movenet_on_demand = false;
  float gate_min_detection = 0.05f;
  measure::IdentityOptions identity;
};

constexpr int kChangeCellsX = 32, kChangeCellsY = 24;  // PeopleOptions::calm_check_every's grid

// Detection and stages 1-2 of one frame for everyone followed (People::front), what People::back needs.
struct PeopleFront {
  int frame = 0;
  int nfit = 0;                          // people for stage 3, in slot order
  double ms_detect = 0, cpu_detect = 0;  // the person detector in this frame (wall, thread CPU)
  int slot[kMaxPeopleSlots] = {};
  int id[kMaxPeopleSlots] = {};
  float box[kMaxPeopleSlots][4] = {};    // body boxes (image px), as PersonFrame::box
  FrontResult fr[kMaxPeopleSlots];       // by slot
};

// The root-speed check per person id (People::back): the ids and pelvis positions (camera frame,
// metres) written for the last frame, and whether a person now moved faster than kMaxRootSpeed
// from where the same id was in the frame just before. Fixed size: at most kMaxPeopleSlots people
// per frame.
class IdRootSpeed {
 public:
  // Whether ID at PELVIS in FRAME (FPS frames per second) moved no faster than kMaxRootSpeed
  // since the last committed frame; true when that frame is not FRAME − 1 or did not hold ID.
  bool plausible(int frame, double fps, int id, const double pelvis[3]) const;
  // The N people written for FRAME: IDS and their PELVIS positions.
  void commit(int frame, const int* ids, const double (*pelvis)[3], int n);

 private:
  int frame_ = -2, n_ = 0;
  int id_[kMaxPeopleSlots] = {};
  double root_[kMaxPeopleSlots][3] = {};
};

struct PersonFrame {
  int person_id = -1;
  float box[4] = {};  // body box from the visible landmarks: xmin, ymin, xmax, ymax (image px)
  FrameResult r;
};

class People {
 public:
  People() = default;
  People(const People&) = delete;
  People& operator=(const People&) = delete;

  // Loads the nets once and plans every person's buffers for WIDTH x HEIGHT frames. One POOL for
  // everything (process() one frame at a time), or a front pool POOL1 (the people's stages 1 and 2
  // side by side when it has 2+ threads or takes guests) and a stage-3 pool POOL23, distinct, for
  // front() and back() on two threads. Pools may be null
  // and must outlive the People.
  Status init(const CaptureOptions& opt, const PeopleOptions& popt, int width, int height, ThreadPool* pool);
  Status init(const CaptureOptions& opt, const PeopleOptions& popt, int width, int height, ThreadPool* pool1,
              ThreadPool* pool23);
  // One RGB8 frame. OUT (capacity >= max_people) gets one entry per fitted person, by id; *N = count.
  // = front() then back().
  Status process(const ImageU8& frame, int frame_index, PersonFrame* out, int* n);
  // Steps 1-5 (detection, stage 1, identities, hands) and stage 2 of FRAME into PF. Every frame goes through
  // front() and then back(), both in frame order; front() of the next frame may run beside
  // back() of this one.
  Status front(const ImageU8& frame, int frame_index, PeopleFront* pf);
  // Stage 3 of the people PF holds (FRAME: the image PF came from), as process()'s OUT and *N.
  Status back(const ImageU8& frame, PeopleFront& pf, PersonFrame* out, int* n);
  // front() and back() may run on two threads at once (distinct pools, as Capture::can_pipeline).
  bool can_pipeline() const { return pool1_ != pool23_ || !pool1_; }
  int max_people() const { return popt_.max_people; }
  // Detections not followed because every slot was taken (summed over the run).
  int64_t capped_detections() const { return capped_; }
  const measure::IdentityTracker& identities() const { return ids_; }
  // MoveNet on demand (PeopleOptions::movenet_on_demand): the frame it was loaded at (-1: never
  // loaded, or loaded at init) and whether it is loaded now.
  int movenet_loaded_at() const { return movenet_loaded_at_; }
  // On demand, but MoveNet is not in the models: the BlazePose detector searches alone
  // (PeopleOptions::detector "blazepose" for the run).
  bool movenet_missing() const { return movenet_missing_; }
  bool movenet_loaded() const { return nslots_ > 0 && slot_[0]->movenet_loaded(); }
  // movenet_limbs: frames the rule ran (people overlapping), its MoveNet runs (those frames
  // without a MoveNet detection of their own), limb landmarks rejected and its thread CPU (ms,
  // MoveNet included), over the run.
  int64_t limb_frames() const { return limb_frames_; }
  double limb_cpu_ms() const { return limb_cpu_ms_; }
  int64_t limb_movenet_runs() const { return limb_movenet_runs_; }
  int64_t limbs_rejected() const { return limbs_rejected_; }
  // Person-frames back() dropped because that id's pelvis moved faster than kMaxRootSpeed since
  // the id's previous frame (the identity step gave it to someone else), over the run.
  int64_t speed_rejected() const { return speed_rejected_; }
  // unsure_limbs / hand_wrist_agree: limb landmarks and hands rejected over the run.
  int64_t unsure_rejected() const { return unsure_rejected_; }
  int64_t hands_detached() const { return hands_detached_; }
  int64_t claimed_rejected() const { return claimed_rejected_; }
  // young_split_every: zoomed MoveNet runs and the slots they started, over the run
  int64_t split_runs() const { return split_runs_; }
  int64_t splits() const { return splits_; }
  // tile_every: the squares of the grid for W x H frames and TILE_ZOOM (image px:
  // top-left corners X0, Y0 and the side, row-major; at most kMaxTiles; returns how many).
  static constexpr int kMaxTiles = 64;
  static int tile_grid(int width, int height, float tile_zoom, float* x0, float* y0, float* side);
  // tile_every: MoveNet runs on squares and the detections they added (not dropped as
  // cut, followed or found by the frame's pass), over the run
  int64_t tile_runs() const { return tile_runs_; }
  int64_t tile_detections() const { return tile_detections_; }
  // The first person's Capture (camera, layout, export of the rest mesh for the outputs).
  Capture& first() { return *slot_[0]; }
  // After the last frame: every slot's Capture::release_frame_buffers and the tasks' net buffers
  // and masked frames, so that writing the outputs (each person's GLB is built in memory) does
  // not add to the run's peak. No frame can be processed afterwards.
  void release_frame_buffers();

 private:
  struct Slot {
    bool active = false;
    int id = -1;     // identity of the person this slot follows (-1: not yet known)
    int age = 0;     // frames followed
    float box[4] = {};
    int restart = 0;  // someone else since its last fitted frame: FrontResult::restart
    // young_split_not_id: the id of the slot whose square this slot's person was found beside
    // (step 1b), which it never takes while young; -1 none
    int not_id = -1;
    float prev_box[4] = {};  // box of the previous frame (valid from age 2)
    measure::Keypoint body[measure::kBodyCount] = {};  // body landmarks of the last frame measured
    // hold_claimed: the elbows and wrists (left, right elbow, left, right wrist) and hip centre
    // of the frame held_frame as step 5b left them
    measure::Keypoint held[4] = {};
    float held_hip[2] = {};
    int held_frame = -10;
  };
  CaptureOptions opt_;
  PeopleOptions popt_;
  Status add_slot_();  // the next slot's Capture (init_shared from slot 0)
  // A free slot (made with lazy_slots while *S < max_people) started at ROI: its index in
  // *STARTED, or -1 when every slot is taken (counted in capped_).
  Status start_slot_(const measure::RotatedRect& roi, int frame_index, int* S, int* started);
  // Step 1b (young_split_every): MoveNet on each young slot's square; a second person there
  // starts a slot.
  Status split_young_(const ImageU8& frame, int frame_index, int* S, PeopleFront* pf);
  int64_t split_runs_ = 0, splits_ = 0;
  // Step 1c (tile_every): the grid (planned at init) and the next square to run; COUNT squares
  // in turn, their new detections appended to dets_[*ND..]
  Status detect_tiles_(const ImageU8& frame, int frame_index, int S, int count, int* nd);
  // The detections dets_[0..ND) not on a person followed (nor on an earlier one of them) start
  // free slots (step 1); *S slots made
  Status start_detections_(int frame_index, int nd, int* S);
  float tile_x0_[kMaxTiles] = {}, tile_y0_[kMaxTiles] = {}, tile_side_ = 0;
  // tile_keep_least_cut: the detections of one grid pass that only a cut dropped, and how far
  // inside their square's cutting sides each box lies (image px; negative: over the edge)
  measure::PersonDetection cut_[measure::kMaxDetections];
  float cut_inside_[measure::kMaxDetections] = {};
  int ntiles_ = 0, tile_next_ = 0;
  int64_t tile_runs_ = 0, tile_detections_ = 0;
  // the detections that started a slot in this frame (step 1 and step 1b)
  measure::PersonDetection started_[kMaxPeopleSlots];
  int nstarted_ = 0;
  std::unique_ptr<Capture> slot_[kMaxPeopleSlots];
  int nslots_ = 0;  // slots made: max_people, or (lazy_slots) as many as were needed at once
  std::vector<Slot> st_;
  measure::IdentityTracker ids_;
  measure::PersonDetection dets_[measure::kMaxDetections];
  measure::PersonDetection gate_[measure::kMaxDetections];  // the BlazePose detector's every detection (movenet_on_demand)
  int movenet_loaded_at_ = -1;
  bool movenet_missing_ = false;
  measure::PersonObservation obs_[kMaxPeopleSlots];
  int obs_slot_[kMaxPeopleSlots] = {};
  int frames_ = 0;
  bool lost_ = false;  // a person was lost in the last frame: detect in this one
  double last_loss_s_ = -1e30;  // when a person was last lost (s)
  // the change check (PeopleOptions::calm_check_every): cell luminance of the frame of the last
  // detection and of this one, and the box of the people followed at the last detection (px)
  float change_ref_[kChangeCellsX * kChangeCellsY] = {}, change_cur_[kChangeCellsX * kChangeCellsY] = {};
  float change_ref_box_[4] = {};
  bool change_ref_valid_ = false, change_ref_box_valid_ = false;
  int last_detect_frame_ = 0;  // frames_ of the last detection
  int64_t capped_ = 0;
  // movenet_limbs: MoveNet's people of this frame, whether the detection of this frame ran MoveNet,
  // and the frames and limb landmarks of the rule (summed over the run)
  measure::MoveNetPerson mn_[measure::kMoveNetPeople];
  bool detected_movenet_ = false;
  int64_t limb_frames_ = 0, limb_movenet_runs_ = 0, limbs_rejected_ = 0;
  int64_t unsure_rejected_ = 0, hands_detached_ = 0, claimed_rejected_ = 0;
  // slot S's landmark box overlaps another followed person's, or (limbs_hidden) the last box,
  // moved by their velocity, of someone hidden within identity.max_hidden_s whom no slot follows
  bool overlaps_someone_(int s, double time_s) const;
  // Identity track T seen within identity.max_hidden_s whom no slot follows: its last box moved by
  // its velocity to TIME_S into HB (image px) and that move into *DX, *DY; false otherwise.
  bool unfollowed_track_box_(int t, double time_s, float hb[4], float* dx, float* dy) const;
  double limb_cpu_ms_ = 0;
  int mn_match_[kMaxPeopleSlots] = {};  // this frame's MoveNet person of each slot (-1: none)
  // back(): the root-speed check per id over the people written
  IdRootSpeed root_speed_;
  int64_t speed_rejected_ = 0;
  bool ensure_movenet_();  // MoveNet is there for movenet_limbs (loaded at init with detector movenet / both)
  Status reject_foreign_limbs_(const ImageU8& frame, int frame_index, double time_s, PeopleFront* pf);
  int width_ = 0, height_ = 0;
  ThreadPool *pool1_ = nullptr, *pool23_ = nullptr;
  bool parallel_ = false;  // stages 1-2 of several people side by side on pool1_
  // Stage 1's net buffers, one set per concurrent task (the first ntasks_ slots' own): task k
  // runs the people k, k + T, k + 2T, ... of a frame on set k, so no two people run on one set
  // at once and the other slots' own buffers are never touched (they take no memory).
  int ntasks_ = 1;
  measure::Frontend::Buffers task_buf_[kMaxPeopleSlots];
  nn::Net::Buffers det_own_;  // the first slot's detector's own set (the BlazePose detector borrows set 1 beside MoveNet)
  ImageU8 masked_[kMaxPeopleSlots];  // per task (mask_others): the frame with the others greyed
  // mask_others, per frame: each slot's region and the hidden people's (measure::person_region)
  measure::PersonRegion region_[kMaxPeopleSlots], hidden_region_[measure::kMaxPeople];
  int nhidden_ = 0;
  Status measure_person_(const ImageU8& frame, int frame_index, int s, int task, FrontResult* fr);
  std::unique_ptr<PeopleFront> own_;  // process()'s
};

}  // namespace capture
}  // namespace mtc
