// measure/identity.cpp — see identity.h.
#include "measure/identity.h"

#include <algorithm>
#include <cmath>

#include "core/small_sort.h"

namespace mtc {
namespace measure {

namespace {

// COCO keypoint evaluation constants sigma_i (cocoeval.py's kpt_oks_sigmas), COCO-17 order.
constexpr float kCocoSigma[kIdKeypoints] = {0.026f, 0.025f, 0.025f, 0.035f, 0.035f, 0.079f, 0.079f, 0.072f, 0.072f,
                                            0.062f, 0.062f, 0.107f, 0.107f, 0.087f, 0.087f, 0.089f, 0.089f};
constexpr float kMinKeypointVis = 0.3f;  // a keypoint counts as seen from this visibility on
constexpr double kMaxPredictS = 1.0;     // a hidden track's predicted position stops moving after this
constexpr int kMaxObservations = kMaxPeople * 4;
constexpr int kHistGrid = 24;            // samples per side of a region
constexpr float kMinRegionInside = 0.1f; // fraction of a region's samples inside the image to measure it

float area(const PersonObservation& o) {
  return std::max(0.f, o.xmax - o.xmin) * std::max(0.f, o.ymax - o.ymin);
}
Vec2 centre(const PersonObservation& o) { return {0.5f * (o.xmin + o.xmax), 0.5f * (o.ymin + o.ymax)}; }

// How far the person moved from A to B: the mean motion of the shoulders and hips both see (the
// box centre of the landmarks jumps with every arm swing: 17 to 470 px/s between two frames of a
// steady walker), the box centre's when they share none.
Vec2 motion(const PersonObservation& a, const PersonObservation& b) {
  static const int kTorso[4] = {kCocoLeftShoulder, kCocoRightShoulder, kCocoLeftHip, kCocoRightHip};
  float x = 0, y = 0;
  int n = 0;
  for (int k : kTorso)
    if (a.kp_vis[k] >= kMinKeypointVis && b.kp_vis[k] >= kMinKeypointVis)
      x += b.kp[k].x - a.kp[k].x, y += b.kp[k].y - a.kp[k].y, ++n;
  if (n) return {x / n, y / n};
  const Vec2 ca = centre(a), cb = centre(b);
  return {cb.x - ca.x, cb.y - ca.y};
}

// O moved by (DX, DY): box and keypoints.
PersonObservation shifted(const PersonObservation& o, float dx, float dy) {
  PersonObservation s = o;
  s.xmin += dx;
  s.xmax += dx;
  s.ymin += dy;
  s.ymax += dy;
  for (int i = 0; i < kIdKeypoints; ++i) {
    s.kp[i].x += dx;
    s.kp[i].y += dy;
  }
  return s;
}

bool measured(const float* h) {
  float s = 0;
  for (int i = 0; i < kHistBins; ++i) s += h[i];
  return s > 0;
}

// Minimum-cost assignment of a K x K cost matrix (Hungarian method with row/column potentials,
// O(K^3)). ROW_OF_COL[j] = the row assigned to column j. K <= kMaxObservations.
void hungarian(const float cost[][kMaxObservations], int k, int* row_of_col) {
  // 1-based arrays as in the method's usual statement; index 0 is the virtual column.
  double u[kMaxObservations + 1] = {}, v[kMaxObservations + 1] = {}, minv[kMaxObservations + 1];
  int p[kMaxObservations + 1] = {}, way[kMaxObservations + 1] = {};
  bool used[kMaxObservations + 1];
  for (int i = 1; i <= k; ++i) {
    p[0] = i;
    int j0 = 0;
    for (int j = 0; j <= k; ++j) {
      minv[j] = 1e300;
      used[j] = false;
    }
    do {
      used[j0] = true;
      const int i0 = p[j0];
      double delta = 1e300;
      int j1 = 0;
      for (int j = 1; j <= k; ++j) {
        if (used[j]) continue;
        const double cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= k; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0);
  }
  for (int j = 1; j <= k; ++j) row_of_col[j - 1] = p[j] - 1;
}

}  // namespace

float box_iou(const PersonObservation& a, const PersonObservation& b) {
  const float ix = std::min(a.xmax, b.xmax) - std::max(a.xmin, b.xmin);
  const float iy = std::min(a.ymax, b.ymax) - std::max(a.ymin, b.ymin);
  if (ix <= 0 || iy <= 0) return 0.f;
  const float inter = ix * iy, uni = area(a) + area(b) - inter;
  return uni > 0 ? inter / uni : 0.f;
}

float keypoint_similarity(const PersonObservation& a, const PersonObservation& b) {
  const float s2 = std::max(area(b), 1.f);
  float sum = 0;
  int n = 0;
  for (int i = 0; i < kIdKeypoints; ++i) {
    if (a.kp_vis[i] < kMinKeypointVis || b.kp_vis[i] < kMinKeypointVis) continue;
    const float dx = a.kp[i].x - b.kp[i].x, dy = a.kp[i].y - b.kp[i].y;
    const float k = 2.f * kCocoSigma[i];
    sum += std::exp(-(dx * dx + dy * dy) / (2.f * s2 * k * k));
    ++n;
  }
  return n ? sum / n : 0.f;
}

float histogram_similarity(const float* a, const float* b) {
  float sa = 0, sb = 0, bc = 0;
  for (int i = 0; i < kHistBins; ++i) {
    sa += a[i];
    sb += b[i];
    bc += std::sqrt(std::max(0.f, a[i]) * std::max(0.f, b[i]));
  }
  if (sa <= 0 || sb <= 0) return 0.f;
  return std::min(1.f, bc / std::sqrt(sa * sb));
}

float appearance_similarity(const PersonObservation& a, const PersonObservation& b, float neutral) {
  float sum = 0;
  int n = 0;
  for (int r = 0; r < kIdRegions; ++r) {
    if (!measured(a.hist[r]) || !measured(b.hist[r])) continue;
    sum += histogram_similarity(a.hist[r], b.hist[r]);
    ++n;
  }
  return n ? sum / n : neutral;
}

namespace {

// Histogram of IMG over the quadrilateral Q (corners in order: top-left, top-right, bottom-right,
// bottom-left in the region's own axes) restricted to the parameter ranges [U0,U1] x [V0,V1].
void region_histogram(const ImageU8& img, const Vec2 q[4], float u0, float u1, float v0, float v1, float* h) {
  for (int i = 0; i < kHistBins; ++i) h[i] = 0;
  if (img.channels() != 3 || img.width() <= 0 || img.height() <= 0) return;
  int inside = 0;
  for (int gy = 0; gy < kHistGrid; ++gy) {
    const float v = v0 + (v1 - v0) * (gy + 0.5f) / kHistGrid;
    for (int gx = 0; gx < kHistGrid; ++gx) {
      const float u = u0 + (u1 - u0) * (gx + 0.5f) / kHistGrid;
      // bilinear point of the quadrilateral
      const float x = (1 - v) * ((1 - u) * q[0].x + u * q[1].x) + v * ((1 - u) * q[3].x + u * q[2].x);
      const float y = (1 - v) * ((1 - u) * q[0].y + u * q[1].y) + v * ((1 - u) * q[3].y + u * q[2].y);
      if (!(x >= 0 && y >= 0 && x < img.width() && y < img.height())) continue;
      const uint8_t* p = img.row(int(y)) + 3 * int(x);
      h[(p[0] >> 6) * 16 + (p[1] >> 6) * 4 + (p[2] >> 6)] += 1.f;
      ++inside;
    }
  }
  if (inside < kMinRegionInside * kHistGrid * kHistGrid) {
    for (int i = 0; i < kHistBins; ++i) h[i] = 0;
    return;
  }
  for (int i = 0; i < kHistBins; ++i) h[i] /= float(inside);
}

}  // namespace

void person_histograms(const ImageU8& img, PersonObservation* o) {
  const bool torso_kp = o->kp_vis[kCocoLeftShoulder] >= kMinKeypointVis &&
                        o->kp_vis[kCocoRightShoulder] >= kMinKeypointVis && o->kp_vis[kCocoLeftHip] >= kMinKeypointVis &&
                        o->kp_vis[kCocoRightHip] >= kMinKeypointVis;
  const bool legs_kp = torso_kp && o->kp_vis[kCocoLeftAnkle] >= kMinKeypointVis &&
                       o->kp_vis[kCocoRightAnkle] >= kMinKeypointVis;
  if (torso_kp) {
    const Vec2 q[4] = {o->kp[kCocoLeftShoulder], o->kp[kCocoRightShoulder], o->kp[kCocoRightHip], o->kp[kCocoLeftHip]};
    region_histogram(img, q, 0.2f, 0.8f, 0.2f, 0.8f, o->hist[kIdTorso]);
  }
  if (legs_kp) {
    const Vec2 q[4] = {o->kp[kCocoLeftHip], o->kp[kCocoRightHip], o->kp[kCocoRightAnkle], o->kp[kCocoLeftAnkle]};
    region_histogram(img, q, 0.1f, 0.9f, 0.1f, 0.9f, o->hist[kIdLegs]);
  }
  if (!torso_kp || !legs_kp) {
    const float w = o->xmax - o->xmin;
    const Vec2 q[4] = {{o->xmin + w / 3, o->ymin}, {o->xmax - w / 3, o->ymin}, {o->xmax - w / 3, o->ymax},
                       {o->xmin + w / 3, o->ymax}};
    if (!torso_kp) region_histogram(img, q, 0.f, 1.f, 0.2f, 0.5f, o->hist[kIdTorso]);
    if (!legs_kp) region_histogram(img, q, 0.f, 1.f, 0.55f, 0.9f, o->hist[kIdLegs]);
  }
}

namespace {
float box_area(const float* b) { return std::max(0.f, b[2] - b[0]) * std::max(0.f, b[3] - b[1]); }
float box_iou4(const float* a, const float* b) {
  const float ix = std::min(a[2], b[2]) - std::max(a[0], b[0]), iy = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (ix <= 0 || iy <= 0) return 0.f;
  const float inter = ix * iy, uni = box_area(a) + box_area(b) - inter;
  return uni > 0 ? inter / uni : 0.f;
}
// intersection of A and B over the smaller one's area
float box_contained(const float* a, const float* b) {
  const float ix = std::min(a[2], b[2]) - std::max(a[0], b[0]), iy = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  if (ix <= 0 || iy <= 0) return 0.f;
  const float small = std::min(box_area(a), box_area(b));
  return small > 0 ? ix * iy / small : 0.f;
}
}  // namespace

bool spans_two_boxes(int a, const float (*boxes)[4], const bool* active, int n, float max_iou, float max_contained) {
  if (a < 0 || a >= n || !active[a]) return false;
  const float* A = boxes[a];
  for (int i = 0; i < n; ++i) {
    if (i == a || !active[i] || box_area(boxes[i]) >= box_area(A) || box_contained(A, boxes[i]) <= max_contained) continue;
    for (int j = i + 1; j < n; ++j) {
      if (j == a || !active[j] || box_area(boxes[j]) >= box_area(A) || box_contained(A, boxes[j]) <= max_contained) continue;
      if (box_iou4(boxes[i], boxes[j]) <= max_iou && box_contained(boxes[i], boxes[j]) <= max_contained) return true;
    }
  }
  return false;
}

int wrist_owner(Vec2 wrist, const Vec2* wrists, const float* vis, int n, float max_dist, float min_vis) {
  int best = -1;
  float best_d2 = max_dist * max_dist;
  for (int w = 0; w < 2 * n; ++w) {
    if (vis[w] < min_vis) continue;
    const float dx = wrists[w].x - wrist.x, dy = wrists[w].y - wrist.y, d2 = dx * dx + dy * dy;
    if (d2 <= best_d2) {
      // ties go to the lower person index (deterministic)
      if (d2 < best_d2 || best < 0) best = w / 2;
      best_d2 = d2;
    }
  }
  return best;
}

void IdentityTracker::reset() {
  for (int i = 0; i < kMaxPeople; ++i) tracks_[i] = IdTrack();
  count_ = 0;
}

Status IdentityTracker::update(const PersonObservation* obs, int n, double time_s, int* ids, const int* hint,
                               const int* not_id) {
  if (n < 0 || n > kMaxObservations)
    return Status::Errorf("identity: %d observations in one frame, at most %d", n, kMaxObservations);
  for (int i = 0; i < n; ++i) ids[i] = -1;
  // 1. forget the tracks hidden too long (stable order)
  int kept = 0;
  for (int t = 0; t < count_; ++t) {
    if (time_s - tracks_[t].last_seen_s > opt_.max_hidden_s) continue;
    if (kept != t) tracks_[kept] = tracks_[t];
    ++kept;
  }
  for (int t = kept; t < count_; ++t) tracks_[t] = IdTrack();
  count_ = kept;

  // 2. scores of the gated pairs; costs for the assignment
  static_assert(kMaxObservations >= kMaxPeople, "assignment size");
  constexpr float kNoMatch = 1000.f;  // cost of a pair that may not match (and of padding)
  float cost[kMaxObservations][kMaxObservations];
  const int k = std::max(count_, n);
  const float wsum = opt_.w_iou + opt_.w_oks + opt_.w_app;
  for (int t = 0; t < k; ++t)
    for (int o = 0; o < k; ++o) cost[t][o] = kNoMatch;
  for (int t = 0; t < count_; ++t) {
    const IdTrack& tr = tracks_[t];
    const double dt = std::min(std::max(0.0, time_s - tr.last_seen_s), kMaxPredictS);
    const PersonObservation pred = shifted(tr.last, float(tr.vx * dt), float(tr.vy * dt));
    for (int o = 0; o < n; ++o) {
      if (not_id && not_id[o] >= 0 && not_id[o] == tr.id) continue;
      const float iou = box_iou(pred, obs[o]);
      const float oks = keypoint_similarity(pred, obs[o]);
      const float app = appearance_similarity(pred, obs[o]);
      const Vec2 cp = centre(pred), cl = centre(tr.last), co = centre(obs[o]);
      // re-identification distance: to the predicted or the last seen position, whichever is
      // nearer (a velocity measured over a frame or two may point the prediction astray)
      const float dist = std::min(std::hypot(cp.x - co.x, cp.y - co.y), std::hypot(cl.x - co.x, cl.y - co.y));
      const float hgt = std::max(1.f, obs[o].ymax - obs[o].ymin);
      const bool gate = iou >= opt_.min_iou || oks >= opt_.min_oks ||
                        (app >= opt_.min_reid_appearance && dist <= opt_.reid_radius * hgt);
      if (!gate) continue;
      const bool hinted = hint && hint[o] >= 0 && hint[o] == tr.id;
      const float score = (opt_.w_iou * iou + opt_.w_oks * oks + opt_.w_app * app) / wsum + (hinted ? opt_.w_hint : 0.f);
      // size consistency (header): a person keeps their image height from frame to frame;
      // someone at another depth who takes their place does not. Two pairs are ranked by it but
      // not dropped for it: the one the hint names (the slot's ROI followed that person, and its
      // landmark box's height jumps with the landmarks seen: a player's box in basketball1.png,
      // 299 to 239 px from one frame to the next) and a hidden track's (a person found again by
      // a fresh detection, whose first landmark box differs from their last by more than a
      // tracked frame's: vtest.avi's pedestrians, 60 px tall, got new ids)
      float size = 1.f;
      if (opt_.size_sigma > 0) {
        const float r = std::log(std::max(1.f, obs[o].ymax - obs[o].ymin) / std::max(1.f, tr.last.ymax - tr.last.ymin));
        size = std::exp(-r * r / (2 * opt_.size_sigma * opt_.size_sigma));
      }
      const float sized = score * size;
      const bool may_drop = !hinted && tr.visible;
      if ((may_drop ? sized : score) >= opt_.min_score) cost[t][o] = 1.f - sized;
    }
  }
  // Matching cascade: the tracks seen in the previous update first, then the hidden ones for
  // the observations left (a person who has just gone behind another must not take the front
  // person's observation from that person's own track, however near the hidden one's prediction).
  int track_of_obs[kMaxObservations];
  for (int o = 0; o < kMaxObservations; ++o) track_of_obs[o] = -1;
  bool obs_matched[kMaxObservations] = {};
  bool track_matched[kMaxPeople] = {};
  if (k > 0) {
    float stage[kMaxObservations][kMaxObservations];
    int row_of_col[kMaxObservations];
    for (int pass = 0; pass < 2; ++pass) {
      for (int t = 0; t < k; ++t)
        for (int o = 0; o < k; ++o) {
          const bool in_pass = t < count_ && tracks_[t].visible == (pass == 0) && o < n && track_of_obs[o] < 0;
          stage[t][o] = in_pass ? cost[t][o] : kNoMatch;
        }
      hungarian(stage, k, row_of_col);
      for (int o = 0; o < n; ++o) {
        const int t = row_of_col[o];
        if (track_of_obs[o] < 0 && t >= 0 && t < count_ && stage[t][o] < kNoMatch) track_of_obs[o] = t;
      }
    }
  }

  // 3. matched pairs update their track
  for (int o = 0; o < n; ++o) {
    const int t = track_of_obs[o];
    if (t < 0 || t >= count_ || cost[t][o] >= kNoMatch) continue;
    IdTrack& tr = tracks_[t];
    const double dt = time_s - tr.last_seen_s;
    const Vec2 d = motion(tr.last, obs[o]);
    if (dt > 0) {
      const float vx = float(d.x / dt), vy = float(d.y / dt);
      const float a = tr.hits <= 1 ? 1.f : opt_.velocity_smoothing;
      tr.vx = a * vx + (1 - a) * tr.vx;
      tr.vy = a * vy + (1 - a) * tr.vy;
      // at most max_speed box heights per second (a walker covers about 0.8, a sprinter 5; the
      // first frames of a person, whose box goes from the detector's to the landmarks', can
      // measure ten times that)
      const float vmax = opt_.max_speed * std::max(1.f, obs[o].ymax - obs[o].ymin), v = std::hypot(tr.vx, tr.vy);
      if (v > vmax) tr.vx *= vmax / v, tr.vy *= vmax / v;
    }
    float model[kIdRegions][kHistBins];
    for (int r = 0; r < kIdRegions; ++r)
      for (int b = 0; b < kHistBins; ++b) model[r][b] = tr.last.hist[r][b];
    tr.last = obs[o];
    for (int r = 0; r < kIdRegions; ++r) {
      if (!measured(model[r])) continue;  // the new histogram (or none) as it is
      if (!measured(obs[o].hist[r])) {
        for (int b = 0; b < kHistBins; ++b) tr.last.hist[r][b] = model[r][b];
        continue;
      }
      const float a = opt_.appearance_smoothing;
      for (int b = 0; b < kHistBins; ++b) tr.last.hist[r][b] = a * obs[o].hist[r][b] + (1 - a) * model[r][b];
    }
    tr.last_seen_s = time_s;
    ++tr.hits;
    ids[o] = tr.id;
    obs_matched[o] = true;
    track_matched[t] = true;
  }
  for (int t = 0; t < count_; ++t) tracks_[t].visible = track_matched[t];

  // 4. new people, most confident first (ties: lower index)
  int order[kMaxObservations];
  int m = 0;
  for (int o = 0; o < n; ++o)
    if (!obs_matched[o]) order[m++] = o;
  small_stable_sort(order, order + m, [&](int a, int b) { return obs[a].score > obs[b].score; });
  for (int q = 0; q < m; ++q) {
    const int o = order[q];
    int slot = -1;
    if (count_ < kMaxPeople) {
      slot = count_++;
    } else {  // full: the track hidden longest gives way
      for (int t = 0; t < count_; ++t)
        if (!tracks_[t].visible && (slot < 0 || tracks_[t].last_seen_s < tracks_[slot].last_seen_s)) slot = t;
      if (slot < 0) continue;  // every track is visible: this observation is not followed
    }
    IdTrack& tr = tracks_[slot];
    tr = IdTrack();
    tr.id = next_id_++;
    tr.last = obs[o];
    tr.last_seen_s = time_s;
    tr.hits = 1;
    tr.visible = true;
    ids[o] = tr.id;
  }
  return Status::Ok();
}

void person_region(const Vec2* kp, const float* vis, float height, PersonRegion* out) {
  PersonRegion& R = *out;
  R = PersonRegion();
  const float h = std::max(1.f, height);
  auto seen = [&](int k) { return vis[k] >= kMinKeypointVis; };
  auto add = [&](float ax, float ay, float bx, float by, float r) {
    if (R.n >= kRegionSegments) return;
    R.ax[R.n] = ax, R.ay[R.n] = ay, R.bx[R.n] = bx, R.by[R.n] = by, R.r[R.n] = r;
    if (R.n == 0) R.x0 = R.x1 = ax, R.y0 = R.y1 = ay;
    R.x0 = std::min({R.x0, ax - r, bx - r}), R.x1 = std::max({R.x1, ax + r, bx + r});
    R.y0 = std::min({R.y0, ay - r, by - r}), R.y1 = std::max({R.y1, ay + r, by + r});
    ++R.n;
  };
  auto seg = [&](int a, int b, float r) {
    if (seen(a) && seen(b)) add(kp[a].x, kp[a].y, kp[b].x, kp[b].y, r * h);
  };
  constexpr int kLS = 5, kRS = 6, kLE = 7, kRE = 8, kLW = 9, kRW = 10, kLH = 11, kRH = 12, kLK = 13, kRK = 14, kLA = 15,
                kRA = 16;
  static const int kTorso[6][2] = {{kLS, kRS}, {kLH, kRH}, {kLS, kLH}, {kRS, kRH}, {kLS, kRH}, {kRS, kLH}};
  static const int kLimbs[8][2] = {{kLS, kLE}, {kLE, kLW}, {kRS, kRE}, {kRE, kRW},
                                   {kLH, kLK}, {kLK, kLA}, {kRH, kRK}, {kRK, kRA}};
  for (const auto& p : kTorso) seg(p[0], p[1], 0.08f);
  for (const auto& p : kLimbs) seg(p[0], p[1], 0.05f);
  for (int a : {kLA, kRA})
    if (seen(a)) add(kp[a].x, kp[a].y, kp[a].x, kp[a].y + 0.06f * h, 0.05f * h);
  if (seen(kCocoNose)) {
    add(kp[kCocoNose].x, kp[kCocoNose].y, kp[kCocoNose].x, kp[kCocoNose].y, 0.1f * h);
    if (seen(kLS) && seen(kRS))
      add(kp[kCocoNose].x, kp[kCocoNose].y, 0.5f * (kp[kLS].x + kp[kRS].x), 0.5f * (kp[kLS].y + kp[kRS].y), 0.06f * h);
  }
}

bool in_region(const PersonRegion& R, float x, float y) {
  if (R.n == 0 || x < R.x0 || x > R.x1 || y < R.y0 || y > R.y1) return false;
  for (int i = 0; i < R.n; ++i) {
    const float dx = R.bx[i] - R.ax[i], dy = R.by[i] - R.ay[i], l2 = dx * dx + dy * dy;
    float t = l2 > 0 ? ((x - R.ax[i]) * dx + (y - R.ay[i]) * dy) / l2 : 0.f;
    t = std::min(1.f, std::max(0.f, t));
    const float ex = R.ax[i] + t * dx - x, ey = R.ay[i] + t * dy - y;
    if (ex * ex + ey * ey <= R.r[i] * R.r[i]) return true;
  }
  return false;
}

void grey_out_others(const ImageU8& src, const PersonRegion& own, const PersonRegion* others,
                     const bool* others_in_front, int n, ImageU8* dst) {
  const int W = src.width(), H = src.height(), C = src.channels();
  dst->reset(W, H, C);
  std::copy(src.data(), src.data() + src.size(), dst->data());
  for (int i = 0; i < n; ++i) {
    const PersonRegion& R = others[i];
    if (R.n == 0) continue;
    auto clamp = [](float v, int hi) { return int(std::min(float(hi), std::max(0.f, v))); };  // also for far-off boxes
    const int x0 = clamp(std::floor(R.x0), W - 1), x1 = clamp(std::ceil(R.x1), W - 1);
    const int y0 = clamp(std::floor(R.y0), H - 1), y1 = clamp(std::ceil(R.y1), H - 1);
    if (!(R.x1 >= 0 && R.y1 >= 0 && R.x0 <= W && R.y0 <= H)) continue;  // off the frame (or not a number)
    for (int y = y0; y <= y1; ++y) {
      uint8_t* row = dst->row(y);
      for (int x = x0; x <= x1; ++x) {
        const float px = x + 0.5f, py = y + 0.5f;
        if (!in_region(R, px, py) || (!others_in_front[i] && in_region(own, px, py))) continue;
        for (int c = 0; c < C; ++c) row[C * x + c] = 128;
      }
    }
  }
}

}  // namespace measure
}  // namespace mtc
