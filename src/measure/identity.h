// measure/identity.h — who is who across frames: the people seen in a frame (boxes, keypoints,
// colour histograms) matched to the people of earlier frames, so that each keeps one id.
//
// Matching (IdentityTracker::update): every pair (track, observation) that passes a gate gets a
// score in [0, 1],
//   score = (w_iou * IoU(predicted box, box) + w_oks * OKS(predicted keypoints, keypoints)
//            + w_app * appearance) / (w_iou + w_oks + w_app),
// where the prediction moves the track's last box and keypoints by its centre velocity over the
// time since it was last seen, OKS is the COCO keypoint similarity (per-keypoint constants of
// COCO's evaluation, scale s^2 = box area), and appearance is the mean Bhattacharyya coefficient
// of the torso and leg colour histograms. The score is then multiplied by the size consistency
// exp(-ln(h_obs / h_track)^2 / (2 size_sigma^2)) of the box heights (the observation's, the
// track's last): someone at another depth taking a person's place is as much taller or shorter
// as the depths differ (25 % at 4 and 5 m), while a person keeps their height from frame to
// frame (the pair of the hint, below, and a hidden track's pairs are ranked by the product but
// not dropped for it). The
// assignment maximising the summed score over gated pairs is found exactly (Hungarian method),
// first between the tracks seen in the previous update and the observations, then between the
// hidden tracks and the observations left (a matching cascade: someone who has just gone behind
// another person cannot take that person's observation); a pair scoring under min_score stays
// unmatched. The velocity is that of the shoulders and hips (the box centre when the two
// observations share none of them).
// Gate: IoU >= min_iou, or OKS >= min_oks, or (after a gap, re-identification) appearance >=
// min_reid_appearance with the centres at most reid_radius box heights apart (the observation's
// centre from the predicted or the last seen one, whichever is nearer). Velocities are clamped to
// max_speed box heights per second.
// Ids: a new observation gets the next id of a counter that starts at 0 and is never reset
// within a run (reset() keeps it), so an id is never reused. A track unseen for more than
// max_hidden_s is forgotten; seen again within it, it keeps its id.
// Capacity: kMaxPeople tracks (visible and hidden). When full, a new observation replaces the
// track hidden longest, or gets id -1 (not followed) when every track is visible.
// Frames and units: image px (x right, y down), seconds. No allocation after construction.
#pragma once
#include "core/image.h"
#include "core/status.h"
#include "measure/geometry.h"

namespace mtc {
namespace measure {

constexpr int kMaxPeople = 16;     // tracks held at once
constexpr int kIdKeypoints = 17;   // COCO order: nose, eyes, ears, shoulders, elbows, wrists, hips, knees, ankles
constexpr int kHistBins = 64;      // 4 x 4 x 4 RGB bins per region
enum IdRegion { kIdTorso = 0, kIdLegs = 1, kIdRegions = 2 };

// COCO-17 keypoint indices used below.
enum CocoKeypoint {
  kCocoNose = 0, kCocoLeftShoulder = 5, kCocoRightShoulder = 6, kCocoLeftWrist = 9, kCocoRightWrist = 10,
  kCocoLeftHip = 11, kCocoRightHip = 12, kCocoLeftAnkle = 15, kCocoRightAnkle = 16
};

struct PersonObservation {
  float xmin = 0, ymin = 0, xmax = 0, ymax = 0;  // box, image px
  float score = 0;                               // detector confidence
  Vec2 kp[kIdKeypoints];                         // image px, COCO order
  float kp_vis[kIdKeypoints] = {};               // [0, 1]; 0 = not seen
  // Colour histograms (sum 1 each; all zero = not measured), person_histograms() fills them.
  float hist[kIdRegions][kHistBins] = {};
};

struct IdentityOptions {
  double max_hidden_s = 2.0;        // a track unseen longer than this is forgotten
  float w_iou = 1.f, w_oks = 1.f, w_app = 1.f;
  float min_iou = 0.05f;            // gate (see header)
  float min_oks = 0.1f;
  float min_reid_appearance = 0.8f;
  float reid_radius = 1.5f;         // box heights (of the observation)
  float min_score = 0.2f;           // a gated pair scoring under this stays unmatched
  float velocity_smoothing = 0.5f;  // weight of the newest velocity in its running mean
  float max_speed = 2.f;            // box heights per second the velocity is clamped to
  float appearance_smoothing = 0.3f;  // weight of the newest histogram in the track's model
  float w_hint = 0.2f;              // added to the score of the pair (an observation, the track it continues)
  // The score is multiplied by exp(-ln(h_obs / h_track)^2 / (2 size_sigma^2)), h = box heights
  // (observation, track's last): a pair whose heights differ by 10 % keeps 0.64 of its score, by
  // 20 % 0.19. <= 0: not used
  float size_sigma = 0.1f;
};

// Per-track state (read-only to callers, for overlays and tests).
struct IdTrack {
  int id = -1;
  PersonObservation last;    // last matched observation
  double last_seen_s = 0;
  float vx = 0, vy = 0;      // box-centre velocity, px/s
  int hits = 0;              // frames matched
  bool visible = false;      // matched in the last update
};

class IdentityTracker {
 public:
  explicit IdentityTracker(const IdentityOptions& opt = IdentityOptions()) : opt_(opt) {}
  // Forgets every track; ids keep counting up (never reused within a run).
  void reset();
  // Matches the N observations of the frame at TIME_S (seconds, non-decreasing) to the tracks;
  // IDS[i] receives observation i's id (-1: not followed, capacity). N <= kMaxPeople * 4.
  // HINT (optional): HINT[i] = the id observation i's source followed in the previous frame (a
  // person's ROI tracked from frame to frame), -1 none; that pair's score gets w_hint more, so
  // the tracker's own continuity counts as evidence (it still loses to a clearly better pair).
  // NOT_ID (optional): NOT_ID[i] = an id observation i is known not to be (-1 none): that pair is
  // never made (a person found beside the one a slot follows, capture/people.h young_split_every).
  Status update(const PersonObservation* obs, int n, double time_s, int* ids, const int* hint = nullptr,
                const int* not_id = nullptr);
  int track_count() const { return count_; }
  const IdTrack& track(int i) const { return tracks_[i]; }
  int next_id() const { return next_id_; }

 private:
  IdentityOptions opt_;
  IdTrack tracks_[kMaxPeople];
  int count_ = 0;
  int next_id_ = 0;
};

// IoU of two boxes (0 when either is empty).
float box_iou(const PersonObservation& a, const PersonObservation& b);
// COCO object keypoint similarity over the keypoints both see (0 when none): mean of
// exp(-d_i^2 / (2 s^2 k_i^2)), s^2 = area of B's box, k_i = 2 sigma_i of COCO's evaluation.
float keypoint_similarity(const PersonObservation& a, const PersonObservation& b);
// Bhattacharyya coefficient of two histograms of kHistBins (1 = identical; 0 when either is empty).
float histogram_similarity(const float* a, const float* b);
// Mean over the regions both have measured; NEUTRAL when none.
float appearance_similarity(const PersonObservation& a, const PersonObservation& b, float neutral = 0.5f);

// Fills O's torso and leg histograms from IMG (RGB8): torso = the quadrilateral hull of the
// shoulders and hips shrunk to its middle 60 %, legs = hips to ankles, each sampled on a grid of
// at most 24 x 24 points. Without those keypoints, the upper and lower halves of the box's middle
// third. A region outside the image stays unmeasured (all zero). No allocation.
void person_histograms(const ImageU8& img, PersonObservation* o);

// True when box A of the N boxes BOXES (xmin, ymin, xmax, ymax; image px; ACTIVE[i]: box i is
// in use) spans two people: two other active boxes, each smaller than A and lying more than
// MAX_CONTAINED of its area inside A, are not one person themselves (IoU <= MAX_IOU and neither
// more than MAX_CONTAINED inside the other). A slot whose ROI has slid over two people side by
// side keeps a box around both; the detections of the two each start a slot inside it.
bool spans_two_boxes(int a, const float (*boxes)[4], const bool* active, int n, float max_iou, float max_contained);

// The person with a wrist (either side) nearest to WRIST, or -1 when no wrist seen at least
// MIN_VIS lies within MAX_DIST px. WRISTS[2 * p + side] and VIS[2 * p + side] (side 0 left, 1
// right) for the N people. A hand found from person p's wrist is attached to p only when
// wrist_owner(hand's wrist, ...) == p: a hand nearer someone else's wrist is theirs.
int wrist_owner(Vec2 wrist, const Vec2* wrists, const float* vis, int n, float max_dist, float min_vis = 0.1f);

// A person's extent in the image, for keeping one person's pixels out of another's crops:
// capsules (segments with a radius) along the COCO skeleton, image px. person_region() builds it
// from COCO-17 keypoints KP seen at least 0.3 (VIS) of a person HEIGHT px tall (their landmark
// box): the torso (shoulders, hips and both diagonals) at radius 0.08 HEIGHT, the arms and legs
// at 0.05 (the ankles' to 0.06 HEIGHT below them, for the feet), the head a disc of 0.1 HEIGHT
// around the nose joined to the shoulders' middle. An empty region (n = 0) contains nothing.
constexpr int kRegionSegments = 20;
struct PersonRegion {
  int n = 0;
  float ax[kRegionSegments], ay[kRegionSegments], bx[kRegionSegments], by[kRegionSegments], r[kRegionSegments];
  float x0 = 0, y0 = 0, x1 = -1, y1 = -1;  // bounding box of the capsules
};
void person_region(const Vec2* kp, const float* vis, float height, PersonRegion* out);
bool in_region(const PersonRegion& r, float x, float y);
// DST = SRC (RGB8; DST reset to its size: reserve it at start-up) with the pixels of other people
// greyed (128): a pixel inside OTHERS[i] is greyed when it lies outside OWN, or when
// OTHERS_IN_FRONT[i] (that person hides this one there). No allocation once DST is reserved.
void grey_out_others(const ImageU8& src, const PersonRegion& own, const PersonRegion* others,
                     const bool* others_in_front, int n, ImageU8* dst);

}  // namespace measure
}  // namespace mtc
