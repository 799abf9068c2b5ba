// measure/limbs.h — whose limb is it: BlazePose limb landmarks checked against MoveNet
// MultiPose's people while several people overlap (capture/people.h, docs/people.md "Per frame").
//
// A top-down landmark net sees one person's crop; where two people overlap, the front person's
// net (BlazePose) takes limbs of the person behind. MoveNet assigns its 17 COCO keypoints to
// each of its people itself (centre heatmap, per-person keypoint regression, snapping to the
// keypoint heatmaps: measure/movenet.h), so it knows whose wrist is whose. Two steps:
//   1. match_movenet: each followed person (BlazePose landmarks) is paired with the MoveNet person
//      whose head and torso keypoints (nose, eyes, ears, shoulders, hips) lie nearest to theirs
//      (similarity exp(-d^2 / (2 (0.1 h)^2)) averaged over the keypoints both see, h the
//      person's landmark box height; at least min_match; best pairs first, each at most once);
//   2. reject_foreign_limbs: a limb landmark (elbow, wrist, knee, ankle) of a matched person
//      that lies farther than far_own * h from the same keypoint of their own MoveNet person
//      (or their own is not seen) and within near_other * h of that keypoint of another MoveNet
//      person, nearer than to their own, is someone else's: its visibility goes to 0, and so do
//      the landmarks that hang from it (an elbow: the wrist and the hand; a wrist: the hand's
//      pinky, index and thumb rows and the hand measurements; a knee: the ankle and the foot; an
//      ankle: the heel and toe rows and the foot measurements); so are the hand measurements
//      whose own wrist (the hand net's) lies on another MoveNet person's wrist by the same
//      test. Stage 2 then fits that limb from its prior and the previous frame (a zero
//      visibility removes its 2D and orientation terms, fit/from_measurements.h).
// Measured on the synthetic scenes of tools/people_eval it removes 1-2 % of the mixed joints
// (docs/people.md "Limbs checked against MoveNet"): MoveNet rarely sees the person behind.
// Frames and units: image px throughout (landmarks and MoveNet people alike).
#pragma once
#include "measure/measurements.h"
#include "measure/movenet.h"

namespace mtc {
namespace measure {

constexpr int kMaxMatchPeople = 8;  // people match_movenet takes (capture::kMaxPeopleSlots)

struct LimbOptions {
  float min_person_score = 0.2f;  // MoveNet people from this person score on take part (the caller keeps them)
  float min_kp_score = 0.3f;      // a MoveNet keypoint counts as seen from this score on
  float min_vis = 0.5f;       // a BlazePose landmark counts as seen from this visibility on (matching)
  float min_match = 0.3f;     // least head-and-torso similarity of a person and their MoveNet person
  float far_own = 0.08f;      // a limb landmark this far (of the person's height) from their own keypoint...
  float near_other = 0.08f;   // ...and this near another MoveNet person's is theirs
};

// MATCH[p] = the MoveNet person (index into MN) of person P (landmarks PEOPLE[p], landmark box
// height HEIGHT[p], px), or -1. NP people (those beyond kMaxMatchPeople stay unmatched), NM
// MoveNet people (those beyond kMoveNetPeople are not used).
void match_movenet(const Measurements* const* people, const float* height, int np, const MoveNetPerson* mn,
                   int nm, const LimbOptions& opt, int* match);

// Step 2 on person M (height H px) with their MoveNet person OWN (index into MN; -1: nothing is
// rejected); the others are every other MoveNet person in MN. Returns how many limb landmarks
// and hands were rejected (those hanging from a rejected landmark not counted).
int reject_foreign_limbs(Measurements* m, float h, const MoveNetPerson* mn, int nm, int own, const LimbOptions& opt);

// While a person overlaps someone else, an arm landmark that BlazePose itself is unsure of (an
// elbow or wrist under MIN_VIS) is the net's guess for a limb it cannot see, and where another
// person stands that guess often lies on their arm: it is rejected as reject_foreign_limbs
// rejects (visibility 0, with the wrist, the hand rows and the hand measurements hanging from
// it), so that stage 2 holds the arm from its prior and the previous frame. LEGS: the knees and
// ankles too. Returns how many landmarks were rejected (those hanging from one not counted).
int reject_unsure_limbs(Measurements* m, float min_vis, bool legs);

// A hand is this person's only when the body's own wrist on that side is seen (>= MIN_VIS) and
// the hand net's wrist lies within MAX_DIST px of it; else the hand measurements are cleared
// (the fingers then keep their prior and previous-frame pose). Returns the hands cleared.
int detach_disagreeing_hands(Measurements* m, float min_vis, float max_dist);

// An elbow or wrist landmark of M lying within MAX_DIST px of CLAIM[k] (image px; K_VIS[k] >= MIN_VIS
// to count; COCO-17 order, as PersonObservation::kp: 7, 8 elbows, 9, 10 wrists), either side, is
// someone else's: rejected as reject_foreign_limbs rejects. Returns the landmarks rejected.
int reject_claimed_limbs(Measurements* m, const Vec2* claim, const float* k_vis, float min_vis, float max_dist);
// The test alone: CLAIMED[i] (i: left elbow, right elbow, left wrist, right wrist) set to true where
// the landmark is claimed (left as it is elsewhere). Returns how many are.
int claimed_limbs(const Measurements& m, const Vec2* claim, const float* k_vis, float min_vis, float max_dist,
                  bool* claimed);

}  // namespace measure
}  // namespace mtc
