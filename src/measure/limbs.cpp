// measure/limbs.cpp — see limbs.h.
#include "measure/limbs.h"

#include <cmath>

#include "measure/landmarks.h"

namespace mtc {
namespace measure {

namespace {

// Head and torso: COCO index (MoveNet) and BlazePose landmark (measure/landmarks.h).
constexpr int kTorsoCoco[9] = {0, 1, 2, 3, 4, 5, 6, 11, 12};
constexpr int kTorsoBlaze[9] = {kNose, kLeftEye, kRightEye, kLeftEar, kRightEar, kLeftShoulder, kRightShoulder,
                                kLeftHip, kRightHip};

// Limbs, root first: COCO elbow, wrist, knee, ankle (left, right) and their BlazePose landmarks.
constexpr int kLimbCoco[8] = {7, 8, 9, 10, 13, 14, 15, 16};
constexpr int kLimbBlaze[8] = {kLeftElbow, kRightElbow, kLeftWrist, kRightWrist,
                               kLeftKnee,  kRightKnee,  kLeftAnkle, kRightAnkle};

float similarity(const Measurements& m, float h, const MoveNetPerson& q, const LimbOptions& opt) {
  const float s = 0.1f * std::fmax(h, 1.f);
  float sum = 0;
  int n = 0;
  for (int i = 0; i < 9; ++i) {
    const Keypoint& p = m.body[kTorsoBlaze[i]];
    if (p.conf < opt.min_vis || q.kp_score[kTorsoCoco[i]] < opt.min_kp_score) continue;
    const float dx = p.x - q.kp[kTorsoCoco[i]].x, dy = p.y - q.kp[kTorsoCoco[i]].y;
    sum += std::exp(-(dx * dx + dy * dy) / (2 * s * s));
    ++n;
  }
  return n >= 2 ? sum / float(n) : 0.f;
}

// Visibility 0 for landmark B, the landmarks hanging from it and their hand / foot measurements.
void reject(Measurements* m, int b) {
  m->body[b].conf = 0;
  const int side = (b == kLeftElbow || b == kLeftWrist || b == kLeftKnee || b == kLeftAnkle) ? 0 : 1;
  if (b == kLeftElbow || b == kRightElbow) reject(m, side ? kRightWrist : kLeftWrist);
  if (b == kLeftKnee || b == kRightKnee) reject(m, side ? kRightAnkle : kLeftAnkle);
  if (b == kLeftWrist || b == kRightWrist) {
    for (int r : {kLeftPinky, kLeftIndex, kLeftThumb}) m->body[r + side].conf = 0;
    m->hand[side] = HandMeasurements();
  }
  if (b == kLeftAnkle || b == kRightAnkle) {
    for (int r : {kLeftHeel, kLeftFootIndex}) m->body[r + side].conf = 0;
    m->foot[side].heel.conf = m->foot[side].toe.conf = 0;
  }
}

}  // namespace

void match_movenet(const Measurements* const* people, const float* height, int np, const MoveNetPerson* mn,
                   int nm, const LimbOptions& opt, int* match) {
  float sim[kMaxMatchPeople][kMoveNetPeople] = {};
  for (int p = 0; p < np; ++p) match[p] = -1;
  np = np < kMaxMatchPeople ? np : kMaxMatchPeople;  // people beyond these stay unmatched
  nm = nm < kMoveNetPeople ? nm : kMoveNetPeople;
  for (int p = 0; p < np; ++p)
    for (int q = 0; q < nm; ++q) sim[p][q] = similarity(*people[p], height[p], mn[q], opt);
  bool used[kMoveNetPeople] = {};
  for (;;) {  // best pair first (ties: lower person, then lower MoveNet index)
    int bp = -1, bq = -1;
    float best = opt.min_match;
    for (int p = 0; p < np; ++p) {
      if (match[p] >= 0) continue;
      for (int q = 0; q < nm; ++q)
        if (!used[q] && sim[p][q] >= best && (bp < 0 || sim[p][q] > best)) best = sim[p][q], bp = p, bq = q;
    }
    if (bp < 0) break;
    match[bp] = bq;
    used[bq] = true;
  }
}

// P (image px) lies on another MoveNet person's COCO keypoint K (within near_other * H, nearer
// than to the own person's) and far from the own person's (beyond far_own * H, or the own
// keypoint unsure)
static bool on_other_keypoint(const Keypoint& p, int k, float h, const MoveNetPerson* mn, int nm, int own,
                              const LimbOptions& opt) {
  float d_own = 1e30f, d_other = 1e30f;
  if (mn[own].kp_score[k] >= opt.min_kp_score) d_own = std::hypot(p.x - mn[own].kp[k].x, p.y - mn[own].kp[k].y);
  for (int q = 0; q < nm; ++q)
    if (q != own && mn[q].kp_score[k] >= opt.min_kp_score)
      d_other = std::fmin(d_other, std::hypot(p.x - mn[q].kp[k].x, p.y - mn[q].kp[k].y));
  return d_other < opt.near_other * h && d_other < d_own && d_own > opt.far_own * h;
}

int reject_foreign_limbs(Measurements* m, float h, const MoveNetPerson* mn, int nm, int own, const LimbOptions& opt) {
  if (own < 0 || own >= nm) return 0;
  int rejected = 0;
  for (int i = 0; i < 8; ++i) {
    const int k = kLimbCoco[i], b = kLimbBlaze[i];
    const Keypoint& p = m->body[b];
    if (p.conf <= 0) continue;  // rejected with its parent, or never seen
    if (on_other_keypoint(p, k, h, mn, nm, own, opt)) {
      reject(m, b);
      ++rejected;
    }
  }
  // a hand whose own wrist (the hand net's) lies on another MoveNet person's wrist
  for (int side = 0; side < 2; ++side) {
    HandMeasurements& hm = m->hand[side];
    if (!hm.found) continue;
    const int k = side ? 10 : 9;
    if (on_other_keypoint(hm.kp[0], k, h, mn, nm, own, opt)) {
      hm = HandMeasurements();
      ++rejected;
    }
  }
  return rejected;
}

int reject_unsure_limbs(Measurements* m, float min_vis, bool legs) {
  int rejected = 0;
  for (int i = 0; i < (legs ? 8 : 4); ++i) {
    const int b = kLimbBlaze[i];
    const Keypoint& p = m->body[b];
    if (p.conf <= 0 || p.conf >= min_vis) continue;  // rejected with its parent, never seen, or sure
    reject(m, b);
    ++rejected;
  }
  return rejected;
}

int claimed_limbs(const Measurements& m, const Vec2* claim, const float* k_vis, float min_vis, float max_dist,
                  bool* claimed) {
  int n = 0;
  for (int i = 0; i < 4; ++i) {  // the elbows, then the wrists
    const Keypoint& p = m.body[kLimbBlaze[i]];
    if (p.conf <= 0) continue;
    bool c = false;
    for (int k = i < 2 ? 7 : 9; k <= (i < 2 ? 8 : 10); ++k)
      c = c || (k_vis[k] >= min_vis && std::hypot(p.x - claim[k].x, p.y - claim[k].y) <= max_dist);
    if (c) claimed[i] = true, ++n;
  }
  return n;
}

int reject_claimed_limbs(Measurements* m, const Vec2* claim, const float* k_vis, float min_vis, float max_dist) {
  bool claimed[4] = {};
  claimed_limbs(*m, claim, k_vis, min_vis, max_dist, claimed);
  int rejected = 0;
  for (int i = 0; i < 4; ++i)
    if (claimed[i] && m->body[kLimbBlaze[i]].conf > 0) reject(m, kLimbBlaze[i]), ++rejected;
  return rejected;
}

int detach_disagreeing_hands(Measurements* m, float min_vis, float max_dist) {
  int cleared = 0;
  for (int side = 0; side < 2; ++side) {
    HandMeasurements& hm = m->hand[side];
    if (!hm.found) continue;
    const Keypoint& w = m->body[side ? kRightWrist : kLeftWrist];
    if (w.conf >= min_vis && std::hypot(hm.kp[0].x - w.x, hm.kp[0].y - w.y) <= max_dist) continue;
    hm = HandMeasurements();
    ++cleared;
  }
  return cleared;
}

}  // namespace measure
}  // namespace mtc
