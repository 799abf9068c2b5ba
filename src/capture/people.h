// capture/people.h — several people per frame: one Capture (stages 1-3) per person, sharing the
// nets' weights, with identities kept across frames.
//
// Per frame:
//   1. detection: on the first frame, every redetect_every frames (hidden_redetect_every while
//      someone followed is out of sight), after a person is lost and while nobody is followed, the
//      person detector's full set (measure::Frontend::detect_people, score >= min_detection);
//      a detection whose alignment ROI lies on a person already followed is skipped, the others
//      start a free slot at their ROI (most confident first), up to max_people; the rest are
//      counted in capped_detections().
//   2. stage 1 per followed person from its tracked ROI only (the slot never runs the detector
//      itself, so it cannot jump to someone else); a slot whose body net loses its person is freed.
//   3. one person, one body: two slots on the same person (body boxes overlapping by more than
//      max_duplicate_iou, or the smaller inside the other by more than max_duplicate_contained)
//      keep the one whose box moved least since the previous frame (then the older id); a person whose body box is under min_person_px tall,
//      or touches the frame edge with under half its landmarks visible, is not fitted.
//   4. identities (measure::IdentityTracker): box, COCO keypoints and torso/leg colour; a slot
//      whose id changes (someone else now) restarts stages 2-3 cold.
//   5. hands: a hand found from a person's wrist is kept only when its own wrist lies nearer to that
//      person's wrists than to anyone else's (measure::wrist_owner); a face only when its mesh's
//      centre lies nearer to that person's nose than to anyone else's.
//   6. stages 2-3 per person, in slot order.
// Output: one PersonFrame per fitted person, sorted by id. Threads: with a pool of 2+, stages 1
// and 2 of the people run side by side (one person per task, each single-threaded; the detector
// too runs single-threaded), and stage 3 runs person after person with the pool inside it (one
// shared tracker). Each person's work reads only their own state and shared read-only weights,
// results are gathered in slot order and no result depends on the thread count, so the output
// is the same for any thread count. Frames and units are capture.h's (image px; camera frame, metres).
// Memory: init() allocates max_people Captures (each with its own arenas, stage-2 and stage-3
// buffers and a copy of the body model; the nets' weights are shared); process() allocates nothing.
#pragma once
#include <memory>
#include <vector>

#include "capture/capture.h"
#include "measure/identity.h"

namespace mtc {
namespace capture {

constexpr int kMaxPeopleSlots = 8;

struct PeopleOptions {
  int max_people = 8;                   // 1..kMaxPeopleSlots
  int redetect_every = 10;              // frames between detector runs (video)
  int hidden_redetect_every = 3;        // the same while someone followed is out of sight
  float min_detection = measure::kMinPeopleDetection;
  int detect_tile_rows = 2;             // detector tiles besides the whole frame (Frontend::detect_people_tiled)
  std::string detector = "movenet";     // measure::FrontendOptions::people_detector: blazepose, movenet, both
  float max_duplicate_iou = 0.5f;
  float max_duplicate_contained = 0.7f;  // or the smaller body box lying this much inside the other
  float min_person_px = 48;             // body box height below which a person is not fitted
  measure::IdentityOptions identity;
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

  // Loads the nets once and plans every person's buffers for WIDTH x HEIGHT frames.
  Status init(const CaptureOptions& opt, const PeopleOptions& popt, int width, int height, ThreadPool* pool);
  // One RGB8 frame. OUT (capacity >= max_people) gets one entry per fitted person, by id; *N = count.
  Status process(const ImageU8& frame, int frame_index, PersonFrame* out, int* n);
  // Detections not followed because every slot was taken (summed over the run).
  int64_t capped_detections() const { return capped_; }
  const measure::IdentityTracker& identities() const { return ids_; }
  // The first person's Capture (camera, layout, export of the rest mesh for the outputs).
  Capture& first() { return *slot_[0]; }

 private:
  struct Slot {
    bool active = false;
    int id = -1;     // identity of the person this slot follows (-1: not yet known)
    int age = 0;     // frames followed
    float box[4] = {};
    float prev_box[4] = {};  // box of the previous frame (valid from age 2)
    FrontResult fr;
  };
  CaptureOptions opt_;
  PeopleOptions popt_;
  std::vector<std::unique_ptr<Capture>> slot_;
  std::vector<Slot> st_;
  measure::IdentityTracker ids_;
  measure::PersonDetection dets_[measure::kMaxDetections];
  measure::PersonObservation obs_[kMaxPeopleSlots];
  int obs_slot_[kMaxPeopleSlots] = {};
  int frames_ = 0;
  bool lost_ = false;  // a person was lost in the last frame: detect in this one
  int64_t capped_ = 0;
  int width_ = 0, height_ = 0;
  ThreadPool* pool_ = nullptr;
  bool parallel_ = false;  // stages 1-2 of several people side by side on pool_ (size >= 2)
};

}  // namespace capture
}  // namespace mtc
