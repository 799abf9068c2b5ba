// capture/people.cpp — see people.h.
#include "capture/people.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "core/timing.h"
#include "measure/landmarks.h"
#include "measure/movenet.h"

namespace mtc {
namespace capture {

namespace {

using measure::kBodyCount;
constexpr float kMinLandmarkVis = 0.5f;  // a body landmark counts as seen from this visibility on

// BlazePose landmark of each COCO-17 keypoint (measure/landmarks.h, measure/identity.h).
constexpr int kCocoFromBlazePose[measure::kIdKeypoints] = {
    measure::kNose,      measure::kLeftEye,   measure::kRightEye,      measure::kLeftEar,   measure::kRightEar,
    measure::kLeftShoulder, measure::kRightShoulder, measure::kLeftElbow, measure::kRightElbow,
    measure::kLeftWrist, measure::kRightWrist, measure::kLeftHip,      measure::kRightHip,  measure::kLeftKnee,
    measure::kRightKnee, measure::kLeftAnkle, measure::kRightAnkle};

// Box of the visible body landmarks (image px); false when fewer than 3 are visible.
bool body_box(const measure::Measurements& m, float* box, int* visible) {
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  int n = 0;
  for (int i = 0; i < kBodyCount; ++i) {
    if (m.body[i].conf < kMinLandmarkVis) continue;
    x0 = std::min(x0, m.body[i].x), x1 = std::max(x1, m.body[i].x);
    y0 = std::min(y0, m.body[i].y), y1 = std::max(y1, m.body[i].y);
    ++n;
  }
  *visible = n;
  if (n < 3) return false;
  box[0] = x0, box[1] = y0, box[2] = x1, box[3] = y1;
  return true;
}

float iou(const float* a, const float* b) {
  const float ix = std::min(a[2], b[2]) - std::max(a[0], b[0]), iy = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (ix <= 0 || iy <= 0) return 0.f;
  const float inter = ix * iy;
  const float uni = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
  return uni > 0 ? inter / uni : 0.f;
}

// Intersection of A and B over the smaller one's area.
float contained(const float* a, const float* b) {
  const float ix = std::min(a[2], b[2]) - std::max(a[0], b[0]), iy = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (ix <= 0 || iy <= 0) return 0.f;
  const float small = std::min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]));
  return small > 0 ? ix * iy / small : 0.f;
}

// True when detection D is the person whose body landmarks BODY and body box BOX are: D's face box centre
// lies in the box of M's visible head landmarks (nose to mouth, grown by its size), or D's
// alignment ROI centre (the hip centre) lies within a fifth of BOX's height of M's hip centre.
// (A neighbour's detection lies inside a person's grown body box in a group photo; their head
// and hips do not.)
bool on_person(const measure::PersonDetection& d, const measure::Keypoint* body, const float* box) {
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  int n = 0;
  for (int i = measure::kNose; i <= measure::kMouthRight; ++i) {
    if (body[i].conf < kMinLandmarkVis) continue;
    x0 = std::min(x0, body[i].x), x1 = std::max(x1, body[i].x);
    y0 = std::min(y0, body[i].y), y1 = std::max(y1, body[i].y);
    ++n;
  }
  const float fx = 0.5f * (d.xmin + d.xmax), fy = 0.5f * (d.ymin + d.ymax);
  if (n >= 2) {
    const float g = std::max(x1 - x0, y1 - y0);
    if (fx >= x0 - g && fx <= x1 + g && fy >= y0 - g && fy <= y1 + g) return true;
  }
  const measure::Keypoint &l = body[measure::kLeftHip], &r = body[measure::kRightHip];
  const float hx = 0.5f * (l.x + r.x), hy = 0.5f * (l.y + r.y), tol = 0.2f * (box[3] - box[1]);
  return std::fabs(d.roi.cx - hx) <= tol && std::fabs(d.roi.cy - hy) <= tol;
}

// Mean luminance (R + 2G + B) / 4 of each cell of a kChangeCellsX x kChangeCellsY grid over FRAME,
// from every second pixel of every second row, into OUT (row-major).
void cell_luminance(const ImageU8& frame, float* out) {
  const int W = frame.width(), H = frame.height();
  for (int cy = 0; cy < kChangeCellsY; ++cy) {
    const int y0 = cy * H / kChangeCellsY, y1 = std::max(y0 + 1, (cy + 1) * H / kChangeCellsY);
    for (int cx = 0; cx < kChangeCellsX; ++cx) {
      const int x0 = cx * W / kChangeCellsX, x1 = std::max(x0 + 1, (cx + 1) * W / kChangeCellsX);
      uint32_t sum = 0, n = 0;
      for (int y = y0; y < y1 && y < H; y += 2) {
        const uint8_t* p = frame.row(y);
        for (int x = x0; x < x1 && x < W; x += 2, ++n) sum += uint32_t(p[3 * x]) + 2u * p[3 * x + 1] + p[3 * x + 2];
      }
      out[cy * kChangeCellsX + cx] = n ? float(sum) / float(4 * n) : 0.f;
    }
  }
}

// True when cell (CX, CY) of a W x H frame lies within BOX grown by half its longer side and a
// cell: the person's own hair, clothes and limbs beyond their landmarks (a close-up's head top
// lies some 0.7 box heights above the eyes in franck.mp4).
bool cell_near_box(int cx, int cy, int W, int H, const float* box) {
  const float cw = float(W) / kChangeCellsX, ch = float(H) / kChangeCellsY;
  const float g = 0.5f * std::max(box[2] - box[0], box[3] - box[1]), gx = g + cw, gy = g + ch;
  const float x0 = cx * cw, x1 = x0 + cw, y0 = cy * ch, y1 = y0 + ch;
  return x1 >= box[0] - gx && x0 <= box[2] + gx && y1 >= box[1] - gy && y0 <= box[3] + gy;
}

// MTC_PEOPLE_TRACE=1: one line on stderr per slot lost, duplicate resolved and identity given,
// for diagnosing identity switches (read once).
bool trace_people() {
  static const bool on = [] {
    const char* e = std::getenv("MTC_PEOPLE_TRACE");
    return e && *e && *e != '0';
  }();
  return on;
}

}  // namespace

Status People::init(const CaptureOptions& opt, const PeopleOptions& popt, int width, int height, ThreadPool* pool) {
  return init(opt, popt, width, height, pool, pool);
}

Status People::init(const CaptureOptions& opt, const PeopleOptions& popt, int width, int height, ThreadPool* pool1,
                    ThreadPool* pool23) {
  if (popt.max_people < 1 || popt.max_people > kMaxPeopleSlots)
    return Status::Errorf("--max-people %d: expected 1 to %d", popt.max_people, kMaxPeopleSlots);
  opt_ = opt;
  opt_.plan_track_at_first_frame = false;  // the slots share the first one's stage-3 buffers
  opt_.people_detector = popt.detector;     // loaded by the first slot only (the others never detect)
  opt_.movenet_on_demand = popt.movenet_on_demand && popt.detector == "movenet";
  movenet_loaded_at_ = -1;
  popt_ = popt;
  // on demand without MoveNet in the models (a NETS=lite build): the BlazePose detector's own
  // search for several people (detector "blazepose", the frame and its tiles) in its place
  movenet_missing_ = opt_.movenet_on_demand && !measure::movenet_available(opt.models_dir);
  if (movenet_missing_) {
    opt_.people_detector = popt_.detector = "blazepose";
    opt_.movenet_on_demand = false;
  }
  width_ = width;
  height_ = height;
  for (auto& c : slot_) c.reset();
  nslots_ = 0;
  st_.assign(size_t(popt.max_people), Slot());
  pool1_ = pool1;
  pool23_ = pool23;
  parallel_ = pool1 && (pool1->size() > 1 || pool1->guests_allowed()) && popt.max_people > 1;
  own_.reset(new PeopleFront);
  // stages 1-2 of the people side by side: each single-threaded; stage 3 (one shared tracker)
  // runs person after person with its pool inside it
  slot_[0].reset(new Capture);
  MTC_TRY(slot_[0]->init(opt_, width, height, parallel_ ? nullptr : pool1, pool23));
  slot_[0]->set_person_search(false);
  nslots_ = 1;
  ntasks_ = parallel_ ? std::min(popt.max_people, pool1->size() + (pool1->guests_allowed() ? 1 : 0)) : 1;
  for (auto& b : task_buf_) b = measure::Frontend::Buffers();
  task_buf_[0] = slot_[0]->net_buffers();
  det_own_ = slot_[0]->detector_buffers();
  if (popt.mask_others && popt.max_people > 1)
    for (int k = 0; k < ntasks_; ++k) masked_[k].reserve(width, height, 3);
  while (!popt.lazy_slots && nslots_ < popt.max_people) MTC_TRY(add_slot_());
  last_loss_s_ = -1e30;
  change_ref_valid_ = change_ref_box_valid_ = false;
  last_detect_frame_ = 0;
  ids_ = measure::IdentityTracker(popt.identity);
  frames_ = 0;
  lost_ = false;
  capped_ = 0;
  limb_frames_ = limb_movenet_runs_ = limbs_rejected_ = 0;
  unsure_rejected_ = hands_detached_ = claimed_rejected_ = 0;
  split_runs_ = splits_ = 0;
  tile_runs_ = tile_detections_ = 0;
  tile_next_ = 0;
  ntiles_ = popt.tile_every > 0 ? tile_grid(width, height, popt.tile_zoom, tile_x0_, tile_y0_, &tile_side_) : 0;
  if (popt.tile_every > 0 && ntiles_ == 0)
    return Status::Errorf("tile_zoom %g: expected a zoom over 1 giving at most %d squares of a %dx%d frame",
                          double(popt.tile_zoom), kMaxTiles, width, height);
  limb_cpu_ms_ = 0;
  return Status::Ok();
}

Status People::add_slot_() {
  const int s = nslots_;
  try {
    slot_[s].reset(new Capture);
    MTC_TRY(slot_[s]->init_shared(*slot_[0], parallel_ ? nullptr : pool1_, pool23_, false)
                .prepend("person slot " + std::to_string(s)));
  } catch (const std::bad_alloc&) {
    slot_[s].reset();
    return Status::Errorf("person slot %d: out of memory for another person's buffers", s);
  }
  slot_[s]->set_person_search(false);
  if (s < ntasks_) task_buf_[s] = slot_[s]->net_buffers();
  nslots_ = s + 1;
  return Status::Ok();
}

void People::release_frame_buffers() {
  for (int s = 0; s < nslots_; ++s) slot_[s]->release_frame_buffers();
  for (auto& b : task_buf_) b = measure::Frontend::Buffers();
  det_own_ = nn::Net::Buffers();
  for (auto& m : masked_) m = ImageU8();
}

Status People::process(const ImageU8& frame, int frame_index, PersonFrame* out, int* n) {
  *n = 0;
  MTC_TRY(front(frame, frame_index, own_.get()));
  return back(frame, *own_, out, n);
}

Status People::front(const ImageU8& frame, int frame_index, PeopleFront* pf) {
  pf->frame = frame_index;
  pf->nfit = 0;
  pf->ms_detect = pf->cpu_detect = 0;
  int S = nslots_;
  const double time_s = frame_index / (opt_.fps > 0 ? opt_.fps : 30.0);
  const bool still = !opt_.video;
  if (still) {  // every frame on its own: nobody is followed
    for (int s = 0; s < S; ++s) st_[size_t(s)].active = false;
    ids_.reset();
  }
  // 1. detection
  detected_movenet_ = false;
  nstarted_ = 0;
  bool anyone = false;
  for (int s = 0; s < S; ++s) anyone = anyone || st_[size_t(s)].active;
  // someone recently followed is out of sight (behind another person, or out of the frame):
  // look for them every hidden_redetect_every frames, so that they are found soon after they
  // reappear and their limbs are not left to the person in front
  bool hidden = false;
  for (int t = 0; t < ids_.track_count(); ++t) hidden = hidden || !ids_.track(t).visible;
  const bool look = hidden && frames_ % std::max(1, popt_.hidden_redetect_every) == 0;
  // calm: one person followed alone, nobody hidden and nobody lost within max_hidden_s (who may
  // come back): the periodic detections, which are there to find people entering, come every
  // calm_redetect_every frames instead of every redetect_every
  int followed = 0;
  for (int s = 0; s < S; ++s) followed += st_[size_t(s)].active;
  bool young = false;
  for (int s = 0; s < S; ++s) young = young || (st_[size_t(s)].active && st_[size_t(s)].age < popt_.young_frames);
  const bool calm = !still && followed == 1 && !hidden && time_s - last_loss_s_ > popt_.identity.max_hidden_s;
  const int period = std::max(1, calm ? popt_.calm_redetect_every : popt_.redetect_every);
  const bool periodic = frames_ % period == 0;
  // the change check between calm detections: someone entering changes cells away from the person;
  // for a person followed since a few frames (young_change_check) it may fire sooner after the
  // detection that found them, which may have missed someone else in view
  bool changed = false, have_cur = false;
  const int check_gap = popt_.young_change_check && young ? popt_.hidden_redetect_every : popt_.redetect_every;
  if (calm && !periodic && !lost_ && popt_.calm_check_every > 0 && frames_ % popt_.calm_check_every == 0 &&
      change_ref_valid_ && frames_ - last_detect_frame_ >= check_gap) {
    cell_luminance(frame, change_cur_);
    have_cur = true;
    const float* now_box = nullptr;
    for (int s = 0; s < S; ++s)
      if (st_[size_t(s)].active) now_box = st_[size_t(s)].box;
    int n = 0;
    for (int cy = 0; cy < kChangeCellsY; ++cy)
      for (int cx = 0; cx < kChangeCellsX; ++cx) {
        if (now_box && cell_near_box(cx, cy, width_, height_, now_box)) continue;
        if (change_ref_box_valid_ && cell_near_box(cx, cy, width_, height_, change_ref_box_)) continue;
        const int c = cy * kChangeCellsX + cx;
        n += std::fabs(change_cur_[c] - change_ref_[c]) > popt_.change_level;
      }
    changed = n >= popt_.change_min_cells;
  }
  // a slot followed for under young_frames frames, with someone else about (not calm): it may
  // have started on two people overlapping, the one behind still hidden; looking every
  // hidden_redetect_every frames finds that one as they come out, before the slot slides onto
  // them (people_eval three, seeds 13-18: the walker in front of the standing body at the start)
  const bool look_young = young && !calm && frames_ % std::max(1, popt_.hidden_redetect_every) == 0;
  // 1c. the zoomed squares (PeopleOptions::tile_every): the next one every tile_every frames
  // while the scene is not calm, the whole grid with a calm detection (calm_tiles)
  const bool tiles_on = popt_.tile_every > 0 && ntiles_ > 0 && popt_.max_people > 1 && !still && popt_.detector != "blazepose";
  const bool tile_now = tiles_on && !calm && frames_ % popt_.tile_every == 0;
  bool tiles_done = false;
  if (still || periodic || lost_ || !anyone || look || changed || look_young) {
    // a calm periodic detection looks only for someone new: the detector's own pass without the
    // BlazePose detector's best (with one person followed, the person --max-people 1 follows)
    const bool calm_periodic = calm && !lost_;
    int nd = 0;
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    // The detector's pass and (movenet) the BlazePose detector's best. Both nets share one
    // activation arena with the first slot's landmark nets (measure/frontend.cpp
    // share_net_buffers), so following one person costs no arena of the detectors' own: they run
    // one after the other, or, once a second task's set exists (two people followed at once on
    // 2+ threads), side by side with the BlazePose detector on that set (its person's stage 1
    // comes later in this frame; which set a net runs on changes no byte of its output).
    const bool with_best = popt_.with_best_detection && popt_.detector == "movenet" && !calm_periodic;
    measure::PersonDetection best;
    bool found = false;
    // MoveNet on demand (PeopleOptions::movenet_on_demand): while it is not loaded, the gate
    // looks with the BlazePose detector alone; a scene that may hold anyone but the one person
    // followed (or started) loads MoveNet, and this frame's detection then runs as with it loaded.
    bool use_movenet = !opt_.movenet_on_demand || slot_[0]->movenet_loaded(), gate_ran = false;
    if (!use_movenet) {
      bool open = still || changed;
      if (!open) {
        int ng = 0;
        MTC_TRY(slot_[0]->detect_best_and_people(frame, &best, &found, popt_.gate_min_detection, gate_,
                                                 measure::kMaxDetections, &ng)
                    .prepend("frame " + std::to_string(frame_index)));
        gate_ran = true;
        if (!with_best) found = false;  // a calm detection starts nobody from the best detection
        // the people the BlazePose detector sees beyond those followed: its best detection (if not
        // on a followed person), and any detection on neither a followed person nor the best one
        auto on_followed = [&](const measure::PersonDetection& d) {
          for (int s = 0; s < S; ++s) {
            const Slot& sl = st_[size_t(s)];
            if (sl.active && sl.age > 0 && on_person(d, sl.body, sl.box)) return true;
          }
          return false;
        };
        // a weak detection (under min_detection) whose face box centre lies in the body ROI of the
        // best detection is taken for part of that person (0.07 on the shoulder of the man in
        // basketball1.png): only a confident one there counts as someone else
        auto in_best_roi = [&](const measure::PersonDetection& d) {
          const float h = 0.5f * std::max(best.roi.w, best.roi.h);
          return std::fabs(0.5f * (d.xmin + d.xmax) - best.roi.cx) <= h && std::fabs(0.5f * (d.ymin + d.ymax) - best.roi.cy) <= h;
        };
        const bool best_new = found && !on_followed(best);
        int others = 0;
        for (int g = 0; g < ng; ++g) {
          bool known = on_followed(gate_[g]) || (found && measure::same_face(gate_[g], best)) ||
                       (found && gate_[g].score < popt_.min_detection && in_best_roi(gate_[g]));
          for (int e = 0; e < g && !known; ++e) known = measure::same_face(gate_[g], gate_[e]);
          others += !known;
        }
        // closed: exactly one person, the one followed or the one the best detection starts
        open = others > 0 || followed + int(best_new) != 1;
      }
      if (open) {
        // MoveNet and the first slot's nets then share one new arena and scratch (MoveNet's plan
        // is the largest), as when MoveNet is loaded at init: the first task's set and the
        // detector's own are that one now, and a slot still holding the old set takes the new
        const nn::Net::Buffers old_set = task_buf_[0].body;
        MTC_TRY(slot_[0]->load_movenet().prepend("frame " + std::to_string(frame_index) + ": MoveNet"));
        task_buf_[0] = slot_[0]->net_buffers();
        det_own_ = slot_[0]->detector_buffers();
        for (int s = 1; s < nslots_; ++s)
          if (slot_[s]->net_buffers().body.arena == old_set.arena) MTC_TRY(slot_[s]->use_net_buffers(task_buf_[0]));
#if defined(__GLIBC__)
        malloc_trim(0);  // the net file's image, freed by the load (as at start-up: capture/pipeline.cpp)
#endif
        movenet_loaded_at_ = frame_index;
        use_movenet = true;
      }
    }
    Status st_det[2];
    auto detect_task = [&](int k) {
      if (k == 0) {
        st_det[0] = slot_[0]->detect_people_tiled(frame, popt_.min_detection, popt_.detect_tile_rows, dets_,
                                                  measure::kMaxDetections, &nd);
      } else if (with_best && !gate_ran) {
        st_det[1] = slot_[0]->detect_best(frame, &best, &found);
      }
    };
    if (!use_movenet) {  // the gate's outcome: the best detection alone (on a followed person, or new)
      if (found) dets_[nd++] = best;
    } else if (parallel_ && with_best && !gate_ran && ntasks_ >= 2 && task_buf_[1].body.arena &&
               slot_[0]->use_detector_buffers(task_buf_[1].body).ok()) {
      pool1_->parallel_for(2, detect_task);
      MTC_TRY(slot_[0]->use_detector_buffers(det_own_).prepend("frame " + std::to_string(frame_index)));
    } else {
      detect_task(0);
      detect_task(1);
    }
    for (const Status& st : st_det) MTC_TRY(Status(st).prepend("frame " + std::to_string(frame_index)));
    detected_movenet_ = use_movenet && popt_.detector != "blazepose";  // MoveNet ran on this frame
    // movenet: the person the one-person path would start from (the BlazePose detector's best
    // whole-frame detection at its own threshold) is added, so that a person --max-people 1 finds
    // is found here too (MoveNet scores a head-and-shoulders close-up under 0.2: 0.10-0.13 on
    // franck.mp4); when MoveNet has found them, same_face() below drops the second detection.
    // With MoveNet's only person that one, the BlazePose detection comes first, so that a
    // lone person is followed from --max-people 1's ROI and fitted as --max-people 1 fits them;
    // otherwise MoveNet's come first (with the BlazePose detection first on the synthetic scenes
    // of several people, recall drops on 8 of the 14 clips of seeds 0-6: docs/people.md).
    if (with_best) {
      if (found && (nd == 0 || (nd == 1 && measure::same_face(dets_[0], best)))) {  // MoveNet's only person
        for (int d = std::min(nd, measure::kMaxDetections - 1); d > 0; --d) dets_[d] = dets_[d - 1];
        dets_[0] = best;
        nd = std::min(nd + 1, measure::kMaxDetections);
      } else if (found && nd < measure::kMaxDetections) {
        dets_[nd++] = best;
      }
    }
    // 1c. zoomed squares of the frame: people too small for the whole-frame pass, after its detections
    if (tiles_on && use_movenet && (calm_periodic ? popt_.calm_tiles : tile_now)) {
      MTC_TRY(detect_tiles_(frame, frame_index, S, calm_periodic ? ntiles_ : 1, &nd));
      tiles_done = true;
    }
    last_detect_frame_ = frames_;
    // the change check's reference: this frame, and the box of everyone followed
    if (!still && popt_.calm_check_every > 0) {
      if (!have_cur) cell_luminance(frame, change_cur_);
      std::memcpy(change_ref_, change_cur_, sizeof change_ref_);
      change_ref_valid_ = true;
      change_ref_box_valid_ = false;
      for (int s = 0; s < S; ++s) {
        const Slot& sl = st_[size_t(s)];
        if (!sl.active || sl.age < 1) continue;
        if (!change_ref_box_valid_) {
          std::memcpy(change_ref_box_, sl.box, sizeof change_ref_box_);
          change_ref_box_valid_ = true;
        }
        change_ref_box_[0] = std::min(change_ref_box_[0], sl.box[0]), change_ref_box_[1] = std::min(change_ref_box_[1], sl.box[1]);
        change_ref_box_[2] = std::max(change_ref_box_[2], sl.box[2]), change_ref_box_[3] = std::max(change_ref_box_[3], sl.box[3]);
      }
    }
    pf->ms_detect = ms_since(t0);
    pf->cpu_detect = thread_cpu_ms() - c0;
    MTC_TRY(start_detections_(frame_index, nd, &S));
  }
  // 1c on a frame without a detection: the square's people not followed start slots
  if (tile_now && !tiles_done && slot_[0]->movenet_loaded()) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    int nd = 0;
    MTC_TRY(detect_tiles_(frame, frame_index, S, 1, &nd));
    pf->ms_detect += ms_since(t0);
    pf->cpu_detect += thread_cpu_ms() - c0;
    MTC_TRY(start_detections_(frame_index, nd, &S));
  }
  // 1b. a young slot may hold two people (PeopleOptions::young_split_every): MoveNet on a square
  // around its box, where the two are larger on the net's grid than in the whole frame
  if (popt_.young_split_every > 0 && popt_.max_people > 1 && !still && !calm && slot_[0]->movenet_loaded())
    MTC_TRY(split_young_(frame, frame_index, &S, pf));
  lost_ = false;
  // 2. stage 1 per followed person (side by side on 2+ threads; each slot's work is its own)
  int run[kMaxPeopleSlots], nrun = 0;
  for (int s = 0; s < S; ++s) {
    Slot& sl = st_[size_t(s)];
    if (!sl.active) continue;
    if (!slot_[size_t(s)]->tracking_person()) {
      if (trace_people()) std::fprintf(stderr, "trace frame %d: slot %d (id %d) lost its ROI\n", frame_index, s, sl.id);
      sl.active = false;
      lost_ = true;
      last_loss_s_ = time_s;
      continue;
    }
    run[nrun++] = s;
  }
  // the regions the people's crops keep the others out of (mask_others)
  nhidden_ = 0;
  if (popt_.mask_others && popt_.max_people > 1) {
    float vis[measure::kIdKeypoints];
    measure::Vec2 kp[measure::kIdKeypoints];
    for (int s = 0; s < S; ++s) {
      const Slot& sl = st_[size_t(s)];
      region_[s] = measure::PersonRegion();
      if (!sl.active || sl.age < 1) continue;
      for (int k = 0; k < measure::kIdKeypoints; ++k) {
        const measure::Keypoint& p = sl.body[kCocoFromBlazePose[k]];
        kp[k] = {p.x, p.y};
        vis[k] = p.conf;
      }
      measure::person_region(kp, vis, sl.box[3] - sl.box[1], &region_[s]);
    }
    for (int t = 0; t < ids_.track_count(); ++t) {
      const measure::IdTrack& tr = ids_.track(t);
      if (tr.visible || time_s - tr.last_seen_s > popt_.identity.max_hidden_s) continue;
      bool followed = false;
      for (int s = 0; s < S; ++s) followed = followed || (st_[size_t(s)].active && st_[size_t(s)].id == tr.id);
      if (followed) continue;
      const float dt = float(time_s - tr.last_seen_s);
      for (int k = 0; k < measure::kIdKeypoints; ++k) kp[k] = {tr.last.kp[k].x + tr.vx * dt, tr.last.kp[k].y + tr.vy * dt};
      measure::person_region(kp, tr.last.kp_vis, tr.last.ymax - tr.last.ymin, &hidden_region_[nhidden_++]);
    }
  }
  // task k measures the people k, k + T, ... on the k-th set of net buffers (the slots made so
  // far are at least nrun >= T, so the sets exist)
  Status st1[kMaxPeopleSlots];
  const int T = std::max(1, std::min(nrun, ntasks_));
  auto measure_task = [&](int k) {
    for (int i = k; i < nrun; i += T) {
      st1[i] = measure_person_(frame, frame_index, run[i], k, &pf->fr[run[i]]);
    }
  };
  if (parallel_ && T > 1) {
    pool1_->parallel_for(T, measure_task);
  } else {
    measure_task(0);
  }
  for (int i = 0; i < nrun; ++i) {
    MTC_TRY(st1[i]);
    Slot& sl = st_[size_t(run[i])];
    const FrontResult& fr = pf->fr[run[i]];
    int visible = 0;
    for (int c = 0; c < 4; ++c) sl.prev_box[c] = sl.box[c];
    if (!fr.meas.body_found || !body_box(fr.meas, sl.box, &visible)) {
      if (trace_people()) std::fprintf(stderr, "trace frame %d: slot %d (id %d) found no body\n", frame_index, run[i], sl.id);
      sl.active = false;
      lost_ = true;
      last_loss_s_ = time_s;
      continue;
    }
    std::memcpy(sl.body, fr.meas.body, sizeof sl.body);  // for the next frame's detections
    ++sl.age;
  }
  for (int& m : mn_match_) m = -1;
  if (popt_.movenet_limbs && popt_.max_people > 1) MTC_TRY(reject_foreign_limbs_(frame, frame_index, time_s, pf));
  // 3. one person, one body. A slot whose box holds the boxes of two others that are not one
  // person spans two people (measure::spans_two_boxes): it is given up and the two keep theirs
  // (the duplicate rule below would keep the old slot, whose box moved least, on both, its fit
  // lying between them). Then two slots on one person are one too many. The slot that stayed
  // where it was keeps the person (its box overlapping its own box of the previous frame the
  // most: the other one slid over from someone they hide or who hides them, its box jumping in
  // place and size); a slot new this frame gives way to one followed before; then the older id.
  float boxes[kMaxPeopleSlots][4];
  bool on[kMaxPeopleSlots];
  for (int s = 0; s < S; ++s) {
    std::memcpy(boxes[s], st_[size_t(s)].box, sizeof boxes[s]);
    on[s] = st_[size_t(s)].active;
  }
  for (int a = 0; a < S && popt_.give_up_spanning; ++a) {
    Slot& sa = st_[size_t(a)];
    if (!sa.active || !measure::spans_two_boxes(a, boxes, on, S, popt_.max_duplicate_iou, popt_.max_duplicate_contained))
      continue;
    if (trace_people())
      std::fprintf(stderr, "trace frame %d: slot %d (id %d, box %.0f %.0f %.0f %.0f) spans two slots: given up\n", frame_index, a,
                   sa.id, sa.box[0], sa.box[1], sa.box[2], sa.box[3]);
    sa.active = false;
    on[a] = false;
    lost_ = true;
  }
  for (int a = 0; a < S; ++a)
    for (int b = 0; b < S; ++b) {
      Slot &sa = st_[size_t(a)], &sb = st_[size_t(b)];
      if (a == b || !sa.active || !sb.active) continue;
      if (iou(sa.box, sb.box) <= popt_.max_duplicate_iou && contained(sa.box, sb.box) <= popt_.max_duplicate_contained)
        continue;
      const float ca = sa.age > 1 ? iou(sa.prev_box, sa.box) : -1.f, cb = sb.age > 1 ? iou(sb.prev_box, sb.box) : -1.f;
      bool a_keeps;
      const char* rule = "";
      // depth order: the one whose feet were lower in the previous frame stood in front; the
      // person both now see is the one in front (the other has gone behind them)
      const float depth_margin = popt_.duplicate_depth_margin * std::min(sa.box[3] - sa.box[1], sb.box[3] - sb.box[1]);
      if (popt_.duplicate_depth_margin > 0 && sa.age > 1 && sb.age > 1 &&
          std::fabs(sa.prev_box[3] - sb.prev_box[3]) > depth_margin) {
        a_keeps = sa.prev_box[3] > sb.prev_box[3];
        rule = "depth";
      } else if (ca != cb && std::fabs(ca - cb) > 0.05f) {
        a_keeps = ca > cb;
        rule = "stayed";
      } else {
        rule = "older";
        const bool a_older = sa.id >= 0 && (sb.id < 0 || sa.id < sb.id || (sa.id == sb.id && a < b));
        const bool b_older = sb.id >= 0 && (sa.id < 0 || sb.id < sa.id);
        a_keeps = a_older || (!b_older && a < b);
      }
      if (trace_people())
        std::fprintf(stderr,
                     "trace frame %d: duplicate slots %d (id %d, box %.0f %.0f %.0f %.0f, prev %.0f %.0f %.0f %.0f, age %d)"
                     " and %d (id %d, box %.0f %.0f %.0f %.0f, prev %.0f %.0f %.0f %.0f, age %d): %s, slot %d keeps\n",
                     frame_index, a, sa.id, sa.box[0], sa.box[1], sa.box[2], sa.box[3], sa.prev_box[0], sa.prev_box[1],
                     sa.prev_box[2], sa.prev_box[3], sa.age, b, sb.id, sb.box[0], sb.box[1], sb.box[2], sb.box[3],
                     sb.prev_box[0], sb.prev_box[1], sb.prev_box[2], sb.prev_box[3], sb.age, rule,
                     a_keeps ? a : b);
      (a_keeps ? sb : sa).active = false;
      lost_ = true;  // the one given up may still be there, behind: look again next frame
    }
  // 4. identities
  int nobs = 0;
  for (int s = 0; s < S; ++s) {
    const Slot& sl = st_[size_t(s)];
    if (!sl.active) continue;
    measure::PersonObservation& o = obs_[nobs];
    o = measure::PersonObservation();
    o.xmin = sl.box[0], o.ymin = sl.box[1], o.xmax = sl.box[2], o.ymax = sl.box[3];
    const measure::Measurements& m = pf->fr[s].meas;
    o.score = m.body_flag;
    for (int k = 0; k < measure::kIdKeypoints; ++k) {
      const measure::Keypoint& p = m.body[kCocoFromBlazePose[k]];
      o.kp[k] = {p.x, p.y};
      o.kp_vis[k] = p.conf;
    }
    // limbs_identity: while the limb check ran, the person's keypoints are their MoveNet person's
    if (popt_.limbs_identity && mn_match_[s] >= 0)
      for (int k = 0; k < measure::kIdKeypoints; ++k) {
        o.kp[k] = mn_[mn_match_[s]].kp[k];
        o.kp_vis[k] = mn_[mn_match_[s]].kp_score[k];
      }
    measure::person_histograms(frame, &o);
    obs_slot_[nobs++] = s;
  }
  int ids[kMaxPeopleSlots], hint[kMaxPeopleSlots], not_id[kMaxPeopleSlots];
  bool any_not_id = false;
  for (int i = 0; i < nobs; ++i) {
    const Slot& sl = st_[size_t(obs_slot_[i])];
    hint[i] = sl.id;  // the person the slot followed
    not_id[i] = sl.age < popt_.young_frames ? sl.not_id : -1;  // young_split_every: not the one beside
    any_not_id = any_not_id || not_id[i] >= 0;
  }
  const int first_new_id = ids_.next_id();
  MTC_TRY(ids_.update(obs_, nobs, time_s, ids, hint, any_not_id ? not_id : nullptr));
  if (trace_people())
    for (int i = 0; i < nobs; ++i)
      std::fprintf(stderr, "trace frame %d: slot %d (box %.0f %.0f %.0f %.0f, flag %.2f) followed id %d -> id %d%s\n",
                   frame_index, obs_slot_[i], obs_[i].xmin, obs_[i].ymin, obs_[i].xmax, obs_[i].ymax, obs_[i].score, hint[i], ids[i],
                   ids[i] >= first_new_id ? " (new)" : ids[i] != hint[i] ? " (re-identified)" : "");
  for (int i = 0; i < nobs; ++i) {
    Slot& sl = st_[size_t(obs_slot_[i])];
    if (sl.id >= 0 && ids[i] != sl.id) sl.restart = std::max(sl.restart, int(kRestartFit));  // someone else now
    sl.id = ids[i];
    if (sl.id < 0) sl.active = false;
  }
  // 5. hands belong to the person whose wrist is nearest, faces to the one whose nose is
  measure::Vec2 wrists[2 * kMaxPeopleSlots];
  float vis[2 * kMaxPeopleSlots];
  int who[kMaxPeopleSlots], np = 0;
  for (int s = 0; s < S; ++s) {
    const Slot& sl = st_[size_t(s)];
    if (!sl.active) continue;
    for (int side = 0; side < 2; ++side) {
      const measure::Keypoint& w = pf->fr[s].meas.body[side ? measure::kRightWrist : measure::kLeftWrist];
      wrists[2 * np + side] = {w.x, w.y};
      vis[2 * np + side] = w.conf;
    }
    who[np++] = s;
  }
  for (int p = 0; p < np; ++p) {
    for (int side = 0; side < 2; ++side) {
      measure::HandMeasurements& h = pf->fr[who[p]].meas.hand[side];
      if (!h.found) continue;
      const int owner = measure::wrist_owner({h.kp[0].x, h.kp[0].y}, wrists, vis, np, 1e9f, 0.f);
      if (owner != p) h = measure::HandMeasurements();
    }
  }
  // and the face to the person whose nose is nearest the face mesh's centre (wrist_owner with
  // each person's nose as both of their points)
  for (int p = 0; p < np; ++p) {
    const measure::Keypoint& nose = pf->fr[who[p]].meas.body[measure::kNose];
    wrists[2 * p] = wrists[2 * p + 1] = {nose.x, nose.y};
    vis[2 * p] = vis[2 * p + 1] = nose.conf;
  }
  for (int p = 0; p < np; ++p) {
    measure::Measurements& m = pf->fr[who[p]].meas;
    if (!m.face_found) continue;
    float fx = 0, fy = 0;
    for (int i = 0; i < measure::kFaceCount; ++i) fx += m.face[i].x, fy += m.face[i].y;
    const int owner = measure::wrist_owner({fx / measure::kFaceCount, fy / measure::kFaceCount}, wrists, vis, np, 1e9f, 0.f);
    if (owner != p) m.clear_face();
  }
  // 5b. optional rules for the limbs while people overlap (all off by default: docs/people.md,
  // "Where the mixed joints come from"): an elbow or wrist on the predicted keypoint of someone
  // hidden is theirs, rejected or held at its previous position moved with the hip centre
  // (PeopleOptions::hidden_claim, hold_claimed); arm landmarks BlazePose is unsure of and hands
  // that disagree with the person's seen wrist are dropped (unsure_limbs, hand_wrist_agree)
  if (popt_.hidden_claim > 0 && popt_.max_people > 1)
    for (int s = 0; s < S; ++s) {
      const Slot& sl = st_[size_t(s)];
      if (!sl.active) continue;
      for (int t = 0; t < ids_.track_count(); ++t) {
        const measure::IdTrack& tr = ids_.track(t);
        float hb[4], dx, dy;
        if (tr.visible || !unfollowed_track_box_(t, time_s, hb, &dx, &dy) || iou(sl.box, hb) <= 0) continue;
        measure::Vec2 claim[measure::kIdKeypoints];
        for (int k = 0; k < measure::kIdKeypoints; ++k) claim[k] = {tr.last.kp[k].x + dx, tr.last.kp[k].y + dy};
        if (!popt_.hold_claimed) {
          claimed_rejected_ += measure::reject_claimed_limbs(&pf->fr[s].meas, claim, tr.last.kp_vis, kMinLandmarkVis,
                                                             popt_.hidden_claim * (hb[3] - hb[1]));
          continue;
        }
        bool claimed[4] = {};
        if (!measure::claimed_limbs(pf->fr[s].meas, claim, tr.last.kp_vis, kMinLandmarkVis,
                                    popt_.hidden_claim * (hb[3] - hb[1]), claimed))
          continue;
        claimed[2] = claimed[2] || claimed[0];  // the wrist hangs from the elbow
        claimed[3] = claimed[3] || claimed[1];
        measure::Measurements& m = pf->fr[s].meas;
        const float hx = 0.5f * (m.body[measure::kLeftHip].x + m.body[measure::kRightHip].x);
        const float hy = 0.5f * (m.body[measure::kLeftHip].y + m.body[measure::kRightHip].y);
        const bool held = sl.held_frame == frame_index - 1;
        constexpr int kArm[4] = {measure::kLeftElbow, measure::kRightElbow, measure::kLeftWrist, measure::kRightWrist};
        for (int i = 0; i < 4; ++i) {
          if (!claimed[i]) continue;
          ++claimed_rejected_;
          measure::Keypoint& p = m.body[kArm[i]];
          if (held && sl.held[i].conf > 0) {
            p.x = sl.held[i].x + (hx - sl.held_hip[0]), p.y = sl.held[i].y + (hy - sl.held_hip[1]);
            p.conf = std::min(p.conf, sl.held[i].conf);
          } else {
            p.conf = 0;
          }
          if (i >= 2) {
            const int side = i - 2;
            for (int r : {measure::kLeftPinky, measure::kLeftIndex, measure::kLeftThumb}) m.body[r + side].conf = 0;
            m.hand[side] = measure::HandMeasurements();
          }
        }
      }
    }
  if (popt_.hidden_claim > 0 && popt_.hold_claimed && popt_.max_people > 1)
    for (int s = 0; s < S; ++s) {
      Slot& sl = st_[size_t(s)];
      if (!sl.active) continue;
      const measure::Measurements& m = pf->fr[s].meas;
      constexpr int kArm[4] = {measure::kLeftElbow, measure::kRightElbow, measure::kLeftWrist, measure::kRightWrist};
      for (int i = 0; i < 4; ++i) sl.held[i] = m.body[kArm[i]];
      sl.held_hip[0] = 0.5f * (m.body[measure::kLeftHip].x + m.body[measure::kRightHip].x);
      sl.held_hip[1] = 0.5f * (m.body[measure::kLeftHip].y + m.body[measure::kRightHip].y);
      sl.held_frame = sl.restart ? -10 : frame_index;
    }
  if ((popt_.unsure_limbs || popt_.hand_wrist_agree > 0) && popt_.max_people > 1)
    for (int s = 0; s < S; ++s) {
      const Slot& sl = st_[size_t(s)];
      if (!sl.active || !overlaps_someone_(s, time_s)) continue;
      measure::Measurements& m = pf->fr[s].meas;
      if (popt_.unsure_limbs)
        unsure_rejected_ += measure::reject_unsure_limbs(&m, popt_.unsure_limb_vis, popt_.unsure_legs);
      if (popt_.hand_wrist_agree > 0)
        hands_detached_ += measure::detach_disagreeing_hands(&m, kMinLandmarkVis, popt_.hand_wrist_agree * (sl.box[3] - sl.box[1]));
    }
  // 6. the people for stages 2-3 (back()): those too small or cut at the frame edge are followed
  // but not fitted
  int fit_slot[kMaxPeopleSlots], nfit = 0;
  for (int s = 0; s < S; ++s) {
    Slot& sl = st_[size_t(s)];
    if (!sl.active) continue;
    const measure::Keypoint* body = pf->fr[s].meas.body;
    // the person's height: the extent of all 33 landmarks, seen or not (the net places the unseen
    // ones too): a close-up whose visible landmarks are the face alone is not a small person
    float y0 = 1e30f, y1 = -1e30f;
    int visible = 0;
    for (int i = 0; i < kBodyCount; ++i) {
      y0 = std::min(y0, body[i].y), y1 = std::max(y1, body[i].y);
      visible += body[i].conf >= kMinLandmarkVis;
    }
    const float h = y1 - y0;
    const bool edge = sl.box[0] <= 1 || sl.box[1] <= 1 || sl.box[2] >= width_ - 1 || sl.box[3] >= height_ - 1;
    // cut by the frame edge, but with the face (nose, both eyes) and a shoulder in view: a
    // close-up, which the one-person path fits; fitted, as with --upper-body
    const bool head_and_shoulders =
        body[measure::kNose].conf >= kMinLandmarkVis && body[measure::kLeftEye].conf >= kMinLandmarkVis &&
        body[measure::kRightEye].conf >= kMinLandmarkVis &&
        (body[measure::kLeftShoulder].conf >= kMinLandmarkVis || body[measure::kRightShoulder].conf >= kMinLandmarkVis);
    if (h < popt_.min_person_px || (edge && !opt_.upper_body && !head_and_shoulders && 2 * visible < kBodyCount))
      continue;
    // young_hold_frames: a slot in its first frames beside someone else may be on two people
    if (sl.age <= popt_.young_hold_frames && np > 1) continue;
    fit_slot[nfit++] = s;
  }
  for (int i = 0; i < nfit; ++i) {
    const int s = fit_slot[i];
    Slot& sl = st_[size_t(s)];
    pf->fr[s].restart = sl.restart;
    sl.restart = 0;
    pf->slot[i] = s;
    pf->id[i] = sl.id;
    for (int c = 0; c < 4; ++c) pf->box[i][c] = sl.box[c];
  }
  pf->nfit = nfit;
  ++frames_;
  // 7. stage 2 per fitted person, here on the front side as for one person (Capture::front), side
  // by side on 2+ threads (single-threaded tasks; each person's fit reads only their own state)
  Status st2[kMaxPeopleSlots];
  auto fit_task = [&](int i) { st2[i] = slot_[pf->slot[i]]->fit(pf->frame, &pf->fr[pf->slot[i]]); };
  if (parallel_ && nfit > 1) {
    pool1_->parallel_for(nfit, fit_task);
  } else {
    for (int i = 0; i < nfit; ++i) fit_task(i);
  }
  for (int i = 0; i < nfit; ++i) MTC_TRY(st2[i]);
  return Status::Ok();
}

Status People::start_detections_(int frame_index, int nd, int* S) {
  for (int d = 0; d < nd; ++d) {
    bool followed = false;
    for (int s = 0; s < *S && !followed; ++s) {
      const Slot& sl = st_[size_t(s)];
      followed = sl.active && sl.age > 0 && on_person(dets_[d], sl.body, sl.box);
    }
    for (int e = 0; e < d && !followed; ++e)  // the same person as an earlier detection of this frame
      followed = measure::same_face(dets_[d], dets_[e]);
    if (followed && trace_people())
      std::fprintf(stderr, "trace frame %d: detection %d (score %.2f, box %.0f %.0f %.0f %.0f) on a person followed\n",
                   frame_index, d, dets_[d].score, dets_[d].xmin, dets_[d].ymin, dets_[d].xmax, dets_[d].ymax);
    if (followed) continue;
    int free_slot = -1;
    MTC_TRY(start_slot_(dets_[d].roi, frame_index, S, &free_slot));
    if (free_slot >= 0 && nstarted_ < kMaxPeopleSlots) started_[nstarted_++] = dets_[d];
    if (free_slot >= 0 && trace_people())
      std::fprintf(stderr, "trace frame %d: slot %d starts on detection %d (box %.0f %.0f %.0f %.0f)\n", frame_index,
                   free_slot, d, dets_[d].xmin, dets_[d].ymin, dets_[d].xmax, dets_[d].ymax);
  }
  return Status::Ok();
}

Status People::start_slot_(const measure::RotatedRect& roi, int frame_index, int* S, int* started) {
  *started = -1;
  int free_slot = -1;
  for (int s = 0; s < *S && free_slot < 0; ++s)
    if (!st_[size_t(s)].active) free_slot = s;
  if (free_slot < 0 && *S < popt_.max_people) {  // lazy_slots: one more
    MTC_TRY(add_slot_().prepend("frame " + std::to_string(frame_index)));
    free_slot = (*S)++;
  }
  if (free_slot < 0) {
    ++capped_;
    return Status::Ok();
  }
  Slot& sl = st_[size_t(free_slot)];
  sl.active = true;
  sl.id = -1;
  sl.age = 0;
  sl.restart = kRestartPerson;
  sl.not_id = -1;
  slot_[size_t(free_slot)]->seed_body_roi(roi);
  *started = free_slot;
  return Status::Ok();
}

namespace {

// Head and torso similarity of a MoveNet person P and a slot's body landmarks BODY (image px):
// the mean of exp(-d^2 / (2 (0.1 h)^2)) over the nose, eyes, ears, shoulders and hips both see
// (MoveNet score >= 0.3, landmark visibility >= kMinLandmarkVis), H the slot's landmark box
// height; 0 when they share fewer than 3.
float head_torso_similarity(const measure::MoveNetPerson& p, const measure::Keypoint* body, float h) {
  constexpr int kCoco[9] = {0, 1, 2, 3, 4, 5, 6, 11, 12};
  const float sigma = 0.1f * std::max(h, 1.f);
  float sum = 0;
  int n = 0;
  for (int k : kCoco) {
    const measure::Keypoint& b = body[kCocoFromBlazePose[k]];
    if (p.kp_score[k] < 0.3f || b.conf < kMinLandmarkVis) continue;
    const float dx = p.kp[k].x - b.x, dy = p.kp[k].y - b.y;
    sum += std::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma));
    ++n;
  }
  return n >= 3 ? sum / float(n) : 0.f;
}

// Face boxes A and B whose centres lie within the larger box's side of each other (along x and
// y): one person seen twice, by two detectors or two runs (a face found by the whole-frame
// detection and again, some pixels off, on a zoomed look).
bool near_face(const measure::PersonDetection& a, const measure::PersonDetection& b) {
  const float side = std::max(std::max(a.xmax - a.xmin, a.ymax - a.ymin), std::max(b.xmax - b.xmin, b.ymax - b.ymin));
  return std::fabs(0.5f * (a.xmin + a.xmax - b.xmin - b.xmax)) < side && std::fabs(0.5f * (a.ymin + a.ymax - b.ymin - b.ymax)) < side;
}

}  // namespace

Status People::split_young_(const ImageU8& frame, int frame_index, int* S, PeopleFront* pf) {
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = thread_cpu_ms();
  const int S0 = *S;
  for (int s = 0; s < S0; ++s) {
    const Slot& sl = st_[size_t(s)];
    // followed for 1 to young_split_frames - 1 frames (its box is of the last one), every young_split_every
    if (!sl.active || sl.age < 1 || sl.age >= std::min(popt_.young_frames, popt_.young_split_frames) ||
        (sl.age - 1) % popt_.young_split_every != 0)
      continue;
    const float w = sl.box[2] - sl.box[0], h = sl.box[3] - sl.box[1];
    const float side = popt_.young_split_grow * std::max(w, h);
    if (!(side > 1.f)) continue;
    const float x0 = 0.5f * (sl.box[0] + sl.box[2]) - 0.5f * side, y0 = 0.5f * (sl.box[1] + sl.box[3]) - 0.5f * side;
    measure::MoveNetPerson zm[measure::kMoveNetPeople];
    int nz = 0;
    MTC_TRY(slot_[0]->detect_movenet_square(frame, x0, y0, side, popt_.min_detection, zm, &nz)
                .prepend("frame " + std::to_string(frame_index)));
    ++split_runs_;
    if (nz < 2) continue;
    // the slot's own person: the MoveNet person whose head and torso lie nearest its landmarks
    float sim[measure::kMoveNetPeople];
    measure::PersonDetection zd[measure::kMoveNetPeople];
    int own = 0;
    for (int i = 0; i < nz; ++i) {
      sim[i] = head_torso_similarity(zm[i], sl.body, h);
      zd[i] = measure::detection_from_movenet(zm[i]);
      if (sim[i] > sim[own]) own = i;
    }
    if (trace_people()) {
      std::fprintf(stderr, "trace frame %d: slot %d (id %d, age %d, box %.0f %.0f %.0f %.0f) zoomed: %d people, own %d:", frame_index,
                   s, sl.id, sl.age, sl.box[0], sl.box[1], sl.box[2], sl.box[3], nz, own);
      for (int i = 0; i < nz; ++i)
        std::fprintf(stderr, " (score %.2f, similarity %.2f, face %.0f %.0f %.0f %.0f%s)", zm[i].score, sim[i], zd[i].xmin,
                     zd[i].ymin, zd[i].xmax, zd[i].ymax, i != own && measure::same_face(zd[i], zd[own]) ? ", same face" : "");
      std::fprintf(stderr, "\n");
    }
    // the people there besides the slot's: another face, on nobody else followed
    bool other[measure::kMoveNetPeople] = {};
    int nother = 0;
    for (int j = 0; j < nz; ++j) {
      if (j == own || measure::same_face(zd[j], zd[own])) continue;
      bool known = false;
      for (int q = 0; q < *S && !known; ++q) {
        const Slot& o = st_[size_t(q)];
        known = q != s && o.active && o.age > 0 && on_person(zd[j], o.body, o.box);
      }
      for (int e = 0; e < j && !known; ++e) known = other[e] && measure::same_face(zd[j], zd[e]);
      for (int e = 0; e < nstarted_ && !known; ++e) known = near_face(zd[j], started_[e]);  // a slot of this frame's
      other[j] = !known;
      nother += !known;
    }
    if (nother == 0) continue;
    // two people in the slot's square: the slot is on the one its landmarks lie nearest, when
    // they lie clearly nearer one (by young_split_margin); else on the one in front (MoveNet box
    // bottom lowest: nearer the camera on a ground plane), who hides the other and whom the
    // detection that started the slot most likely saw (docs/people.md "Identity switches")
    int second = -1;
    for (int j = 0; j < nz; ++j)
      if (other[j] && (second < 0 || sim[j] > sim[second])) second = j;
    if (popt_.young_split_margin >= 0 && sim[own] - sim[second] < popt_.young_split_margin) {
      int front = own;
      for (int j = 0; j < nz; ++j)
        if (other[j] && zm[j].ymax > zm[front].ymax) front = j;
      if (front != own) {
        other[front] = false;
        other[own] = true;
        own = front;
      }
    }
    if (popt_.young_split_reseed) slot_[size_t(s)]->seed_body_roi(zd[own].roi);
    if (trace_people())
      std::fprintf(stderr, "trace frame %d: slot %d split: keeps zoomed person %d%s (box %.0f %.0f %.0f %.0f, ROI %.0f %.0f %.0f x %.0f)\n",
                   frame_index, s, own, popt_.young_split_reseed ? " (ROI seeded from it)" : "", zm[own].xmin, zm[own].ymin,
                   zm[own].xmax, zm[own].ymax, zd[own].roi.cx, zd[own].roi.cy, zd[own].roi.w, zd[own].roi.h);
    for (int j = 0; j < nz; ++j) {
      if (!other[j]) continue;
      int slot = -1;
      MTC_TRY(start_slot_(zd[j].roi, frame_index, S, &slot));
      if (slot < 0) continue;
      if (popt_.young_split_not_id) st_[size_t(slot)].not_id = sl.id;
      if (nstarted_ < kMaxPeopleSlots) started_[nstarted_++] = zd[j];
      ++splits_;
      if (trace_people())
        std::fprintf(stderr, "trace frame %d: slot %d starts on zoomed person %d of slot %d (score %.2f, similarity %.2f)\n",
                     frame_index, slot, j, s, zm[j].score, sim[j]);
    }
  }
  pf->ms_detect += ms_since(t0);
  pf->cpu_detect += thread_cpu_ms() - c0;
  return Status::Ok();
}

int People::tile_grid(int width, int height, float tile_zoom, float* x0, float* y0, float* side) {
  *side = 0;
  if (!(tile_zoom > 1.f) || width < 1 || height < 1) return 0;
  const float T = std::min(float(std::max(width, height)) / tile_zoom, float(std::min(width, height)));
  // squares along a side of L px: one when it fits, else the fewest overlapping by T / 4 or more
  auto count = [T](int L) { return float(L) <= T ? 1 : int(std::ceil((float(L) - T) / (0.75f * T))) + 1; };
  const int rows = count(height), cols = count(width);
  if (rows * cols > kMaxTiles) return 0;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      x0[r * cols + c] = cols > 1 ? (float(width) - T) * float(c) / float(cols - 1) : 0.5f * (float(width) - T);
      y0[r * cols + c] = rows > 1 ? (float(height) - T) * float(r) / float(rows - 1) : 0.5f * (float(height) - T);
    }
  *side = T;
  return rows * cols;
}

Status People::detect_tiles_(const ImageU8& frame, int frame_index, int S, int count, int* nd) {
  const float T = tile_side_, m = popt_.tile_edge_margin * T;
  const bool keep_least_cut = popt_.tile_keep_least_cut && count >= ntiles_;
  int ncut = 0;
  for (int k = 0; k < std::min(count, ntiles_); ++k) {
    const int t = tile_next_;
    tile_next_ = (tile_next_ + 1) % ntiles_;
    const float X0 = tile_x0_[t], Y0 = tile_y0_[t];
    measure::MoveNetPerson zm[measure::kMoveNetPeople];
    int nz = 0;
    Status st = slot_[0]->detect_movenet_square(frame, X0, Y0, T, popt_.min_detection, zm, &nz);
    if (!st.ok()) return st.prepend("frame " + std::to_string(frame_index) + ": zoomed square");  // (no string built per frame)
    ++tile_runs_;
    // the square's sides that cut the frame (not the frame's own edges)
    const bool cut_l = X0 > 0.5f, cut_t = Y0 > 0.5f, cut_r = X0 + T < float(width_) - 0.5f,
               cut_b = Y0 + T < float(height_) - 0.5f;
    for (int i = 0; i < nz && *nd < measure::kMaxDetections; ++i) {
      const measure::MoveNetPerson& p = zm[i];
      const char* why = nullptr;
      const bool cut = (cut_l && p.xmin <= X0 + m) || (cut_t && p.ymin <= Y0 + m) || (cut_r && p.xmax >= X0 + T - m) ||
                       (cut_b && p.ymax >= Y0 + T - m);
      if (cut) why = "cut by the square";
      const measure::PersonDetection d = measure::detection_from_movenet(p);
      for (int q = 0; q < S && !why; ++q) {
        const Slot& sl = st_[size_t(q)];
        if (sl.active && sl.age > 0 && on_person(d, sl.body, sl.box)) why = "on a person followed";
      }
      for (int e = 0; e < *nd && !why; ++e)
        if (measure::same_face(d, dets_[e]) || near_face(d, dets_[e])) why = "found already";
      if (trace_people())
        std::fprintf(stderr, "trace frame %d: tile %d (%.0f %.0f side %.0f) person %d (score %.2f, box %.0f %.0f %.0f %.0f)%s%s\n",
                     frame_index, t, X0, Y0, T, i, p.score, p.xmin, p.ymin, p.xmax, p.ymax, why ? ": " : ": added", why ? why : "");
      if (cut && keep_least_cut && ncut < measure::kMaxDetections) {
        // only cut: how far the box lies inside the cutting sides (the least of them)
        float inside = 1e30f;
        if (cut_l) inside = std::min(inside, p.xmin - X0);
        if (cut_t) inside = std::min(inside, p.ymin - Y0);
        if (cut_r) inside = std::min(inside, X0 + T - p.xmax);
        if (cut_b) inside = std::min(inside, Y0 + T - p.ymax);
        bool other = false;  // on a person followed or found already: not a candidate
        for (int q = 0; q < S && !other; ++q) {
          const Slot& sl = st_[size_t(q)];
          other = sl.active && sl.age > 0 && on_person(d, sl.body, sl.box);
        }
        if (!other) {
          cut_[ncut] = d;
          cut_inside_[ncut++] = inside;
        }
      }
      if (why) continue;
      dets_[(*nd)++] = d;
      ++tile_detections_;
    }
  }
  // a person every square cut: the least cut of their detections (one per face), unless a square
  // or the frame's pass holds them whole
  for (int a = 0; a < ncut && *nd < measure::kMaxDetections; ++a) {
    bool best = true, known = false;
    for (int b = 0; b < ncut && best; ++b)
      if (b != a && (measure::same_face(cut_[a], cut_[b]) || near_face(cut_[a], cut_[b])))
        best = cut_inside_[a] > cut_inside_[b] || (cut_inside_[a] == cut_inside_[b] && a < b);
    for (int e = 0; e < *nd && best && !known; ++e) known = measure::same_face(cut_[a], dets_[e]) || near_face(cut_[a], dets_[e]);
    if (!best || known) continue;
    if (trace_people())
      std::fprintf(stderr, "trace frame %d: cut by every square, kept from the least cut (%.0f px inside; face %.0f %.0f %.0f %.0f)\n",
                   frame_index, cut_inside_[a], cut_[a].xmin, cut_[a].ymin, cut_[a].xmax, cut_[a].ymax);
    dets_[(*nd)++] = cut_[a];
    ++tile_detections_;
  }
  return Status::Ok();
}

bool People::overlaps_someone_(int s, double time_s) const {
  const int S = nslots_;
  const Slot& me = st_[size_t(s)];
  for (int b = 0; b < S; ++b)
    if (b != s && st_[size_t(b)].active && iou(me.box, st_[size_t(b)].box) > 0) return true;
  float hb[4], dx, dy;
  for (int t = 0; t < ids_.track_count() && popt_.limbs_hidden; ++t)
    if (unfollowed_track_box_(t, time_s, hb, &dx, &dy) && iou(me.box, hb) > 0) return true;
  return false;
}

bool People::unfollowed_track_box_(int t, double time_s, float hb[4], float* dx, float* dy) const {
  const measure::IdTrack& tr = ids_.track(t);
  const double dt = time_s - tr.last_seen_s;
  if (dt > popt_.identity.max_hidden_s) return false;
  for (int q = 0; q < nslots_; ++q)
    if (st_[size_t(q)].active && st_[size_t(q)].id == tr.id) return false;
  *dx = float(tr.vx * dt), *dy = float(tr.vy * dt);
  hb[0] = tr.last.xmin + *dx, hb[1] = tr.last.ymin + *dy, hb[2] = tr.last.xmax + *dx, hb[3] = tr.last.ymax + *dy;
  return true;
}

// MoveNet is loaded at init by the first slot with detector movenet or both, or on demand once a
// second person may be in view (movenet_on_demand: two people followed means it is loaded); with
// blazepose, or without MoveNet in the models, the rule has no MoveNet and does not run.
bool People::ensure_movenet_() { return slot_[0] && slot_[0]->movenet_loaded(); }

// movenet_limbs: with two followed people's landmark boxes overlapping, MoveNet's people of the
// frame (its detection of this frame, or a run now) are matched to the people followed and each
// person's limb landmarks on another MoveNet person's keypoints are rejected (measure/limbs.h).
Status People::reject_foreign_limbs_(const ImageU8& frame, int frame_index, double time_s, PeopleFront* pf) {
  const int S = nslots_;
  // two followed people's boxes overlapping, or a followed person's box and that of someone
  // hidden within max_hidden_s whom no slot follows (overlaps_someone_): the person in front takes
  // the limbs of the one coming out from behind them
  bool overlap = false;
  for (int s = 0; s < S && !overlap; ++s) overlap = st_[size_t(s)].active && overlaps_someone_(s, time_s);
  if (popt_.limbs_every_frame) overlap = true;
  if (!overlap || !ensure_movenet_()) return Status::Ok();
  ++limb_frames_;
  const double c0 = thread_cpu_ms();
  int nm = 0;
  if (detected_movenet_) {
    nm = slot_[0]->last_movenet(mn_);
  } else {
    MTC_TRY(slot_[0]->detect_movenet(frame, mn_, &nm).prepend("frame " + std::to_string(frame_index)));
    ++limb_movenet_runs_;
  }
  while (nm > 0 && mn_[nm - 1].score < popt_.limbs.min_person_score) --nm;  // most confident first
  const measure::Measurements* people[kMaxPeopleSlots];
  float height[kMaxPeopleSlots];
  int who[kMaxPeopleSlots], np = 0, match[kMaxPeopleSlots];
  for (int s = 0; s < S; ++s) {
    const Slot& sl = st_[size_t(s)];
    if (!sl.active) continue;
    people[np] = &pf->fr[s].meas;
    height[np] = sl.box[3] - sl.box[1];
    who[np++] = s;
  }
  measure::match_movenet(people, height, np, mn_, nm, popt_.limbs, match);
  for (int p = 0; p < np; ++p) mn_match_[who[p]] = match[p];
  for (int p = 0; p < np; ++p)
    limbs_rejected_ += measure::reject_foreign_limbs(&pf->fr[who[p]].meas, height[p], mn_, nm, match[p], popt_.limbs);
  limb_cpu_ms_ += thread_cpu_ms() - c0;
  return Status::Ok();
}

Status People::measure_person_(const ImageU8& frame, int frame_index, int s, int task, FrontResult* fr) {
  Capture& c = *slot_[size_t(s)];
  MTC_TRY(c.use_net_buffers(task_buf_[task]));
  if (!popt_.mask_others || popt_.max_people < 2) return c.measure(frame, frame_index, fr);
  // the others whose regions come within 0.75 of the body ROI's longer side of its centre
  const Slot& me = st_[size_t(s)];
  const measure::RotatedRect roi = c.frontend().next_body_roi();
  const float g = 0.75f * std::max(roi.w, roi.h);
  const float bx0 = roi.cx - g, bx1 = roi.cx + g, by0 = roi.cy - g, by1 = roi.cy + g;
  measure::PersonRegion others[kMaxPeopleSlots + measure::kMaxPeople];
  bool front[kMaxPeopleSlots + measure::kMaxPeople];
  int n = 0;
  auto near = [&](const measure::PersonRegion& r) { return r.n > 0 && r.x1 >= bx0 && r.x0 <= bx1 && r.y1 >= by0 && r.y0 <= by1; };
  for (int q = 0; q < nslots_; ++q) {
    const Slot& o = st_[size_t(q)];
    if (q == s || !o.active || !near(region_[q])) continue;
    others[n] = region_[q];
    front[n++] = me.age >= 1 && o.box[3] > me.box[3];  // feet lower in the image: nearer the camera
  }
  for (int h = 0; h < nhidden_; ++h)
    if (near(hidden_region_[h])) {
      others[n] = hidden_region_[h];
      front[n++] = false;
    }
  if (n == 0) return c.measure(frame, frame_index, fr);
  measure::grey_out_others(frame, region_[s], others, front, n, &masked_[task]);
  return c.measure(masked_[task], frame_index, fr);
}

Status People::back(const ImageU8& frame, PeopleFront& pf, PersonFrame* out, int* n) {
  *n = 0;
  // stage 3 person after person (one shared tracker), in slot order
  for (int i = 0; i < pf.nfit; ++i) {
    PersonFrame& o = out[*n];
    MTC_TRY(slot_[pf.slot[i]]->back(frame, pf.fr[pf.slot[i]], &o.r));
    if (!o.r.person) continue;
    o.person_id = pf.id[i];
    // Root speed per id: each person's Capture checks its own slot's fits (capture.h), but an id
    // handed from one slot to another (the identity step re-identifying someone) restarts the
    // slot's fit, and the check with it. An id whose pelvis moved faster than kMaxRootSpeed since
    // that id's previous frame is someone else, or a wrong fit: it is not written. back() reads
    // and writes only its own state here, so the pipelined order still equals the sequential one.
    if (opt_.video && !root_speed_.plausible(pf.frame, opt_.fps, o.person_id, o.r.joints3d[model::kPelvis])) {
      ++speed_rejected_;
      continue;
    }
    for (int c = 0; c < 4; ++c) o.box[c] = pf.box[i][c];
    ++*n;
  }
  std::sort(out, out + *n, [](const PersonFrame& a, const PersonFrame& b) { return a.person_id < b.person_id; });
  int ids[kMaxPeopleSlots];
  double pelvis[kMaxPeopleSlots][3];
  for (int i = 0; i < *n; ++i) {
    ids[i] = out[i].person_id;
    for (int a = 0; a < 3; ++a) pelvis[i][a] = out[i].r.joints3d[model::kPelvis][a];
  }
  root_speed_.commit(pf.frame, ids, pelvis, *n);
  return Status::Ok();
}

bool IdRootSpeed::plausible(int frame, double fps, int id, const double pelvis[3]) const {
  if (frame != frame_ + 1 || !(fps > 0)) return true;
  for (int q = 0; q < n_; ++q)
    if (id_[q] == id) {
      const double d = std::sqrt(std::pow(pelvis[0] - root_[q][0], 2) + std::pow(pelvis[1] - root_[q][1], 2) +
                                 std::pow(pelvis[2] - root_[q][2], 2));
      return !(d * fps > kMaxRootSpeed);
    }
  return true;
}

void IdRootSpeed::commit(int frame, const int* ids, const double (*pelvis)[3], int n) {
  frame_ = frame;
  n_ = std::min(n, kMaxPeopleSlots);
  for (int i = 0; i < n_; ++i) {
    id_[i] = ids[i];
    for (int a = 0; a < 3; ++a) root_[i][a] = pelvis[i][a];
  }
}

}  // namespace capture
}  // namespace mtc
