// weights_tool/body_skeleton.cpp — build-body step 2: the 62 joints (Adam layout) placed from
// the geometry of the A-pose mesh, each the centroid of a vertex set that is also its row of the
// joint regressor R_J (build_body.cpp describes the sets), and the skeleton's bone topology.
#include <algorithm>
#include <functional>
#include <queue>

#include "body_builder.h"

namespace wt {
namespace body {

Status BodyBuilder::place_joints() {
  // Crotch: the lowest vertex near the mid-sagittal plane above the knees.
  crotch_y = 1e9;
  for (auto& p : m.v)
    if (std::fabs(p.x()) < 0.012 && p.y() > 0.3 * H) crotch_y = std::min(crotch_y, p.y());
  LOG("crotch y=%.4f\n", crotch_y);
  const double tx = 0.125 * H;  // torso half-width bound used to exclude the arms from slabs
  // Spine: pelvis, spine1..3 (heights from the crotch), neck base, head.
  const double y_pelvis = crotch_y + 0.085 * H;
  const double y_sp1 = y_pelvis + 0.065 * H, y_sp2 = y_sp1 + 0.065 * H, y_sp3 = y_sp2 + 0.05 * H;
  const double y_neck = 0.845 * H, y_head = 0.905 * H;
  jset[M::kPelvis] = torso_slab(m, y_pelvis, 0.015, -tx, tx, 0.3);
  jset[M::kSpine1] = torso_slab(m, y_sp1, 0.015, -tx, tx, 0.5);
  jset[M::kSpine2] = torso_slab(m, y_sp2, 0.015, -tx, tx, 0.5);
  jset[M::kSpine3] = torso_slab(m, y_sp3, 0.015, -tx, tx, 0.5);
  jset[M::kNeck] = torso_slab(m, y_neck, 0.012, -0.05 * H, 0.05 * H, 0.3);
  jset[M::kHead] = torso_slab(m, y_head, 0.012, -0.06 * H, 0.06 * H, 0.2);
  for (int s = 0; s < 2; ++s) {
    const double sx = s == 0 ? 1 : -1;
    auto side = [&](double lo, double hi) { return std::make_pair(sx > 0 ? lo : -hi, sx > 0 ? hi : -lo); };
    auto hp = side(0.012 * H, 0.11 * H);
    jset[s == 0 ? M::kHipL : M::kHipR] = torso_slab(m, crotch_y + 0.045 * H, 0.015, hp.first, hp.second, 0.0);
    auto cp = side(0.015 * H, 0.07 * H);
    jset[s == 0 ? M::kCollarL : M::kCollarR] = torso_slab(m, y_neck - 0.025 * H, 0.015, cp.first, cp.second, 0.3);
  }
  for (int j : {M::kPelvis, M::kSpine1, M::kSpine2, M::kSpine3, M::kNeck, M::kHead, M::kHipL, M::kHipR, M::kCollarL, M::kCollarR})
    J[j] = jset[j].pos(m);
  // Legs: ankle ring (horizontal slab above the foot), knee ring on the hip->ankle axis.
  for (int s = 0; s < 2; ++s) {
    const double sx = s == 0 ? 1 : -1;
    const int hip = s == 0 ? M::kHipL : M::kHipR, knee = s == 0 ? M::kKneeL : M::kKneeR;
    const int ankle = s == 0 ? M::kAnkleL : M::kAnkleR, toe = s == 0 ? M::kToeL : M::kToeR;
    auto leg = [&](int i) { return sx * m.v[i].x() > 0.01 && m.v[i].y() < crotch_y; };
    // Foot extremes: toe tip (max z) and heel (min z) among the low foot vertices.
    int tip = -1, heel = -1;
    for (int i = 0; i < V; ++i) {
      if (!leg(i) || m.v[i].y() > 0.03 * H) continue;
      if (tip < 0 || m.v[i].z() > m.v[tip].z()) tip = i;
      if (heel < 0 || m.v[i].z() < m.v[heel].z()) heel = i;
    }
    if (tip < 0) return Status::Error("build-body: no foot vertices found");
    toe_tip_v[s] = tip;
    toe_tip[s] = m.v[tip];
    // Second heel vertex: the lowest-z vertex on the other side of the heel's x.
    int heel2 = -1;
    for (int i = 0; i < V; ++i) {
      if (!leg(i) || m.v[i].y() > 0.03 * H || i == heel) continue;
      if ((m.v[i] - m.v[heel]).norm() > 0.03) continue;
      if ((m.v[i].x() - m.v[heel].x()) * sx > -0.004) continue;  // medial of the first
      if (heel2 < 0 || m.v[i].z() < m.v[heel2].z()) heel2 = i;
    }
    if (heel2 < 0) heel2 = heel;
    heel_v[s][0] = heel;
    heel_v[s][1] = heel2;
    const double foot_x = m.v[heel].x();
    // Ankle: slab at 0.055 H within the shank column (behind the instep).
    const double zlo = m.v[heel].z(), zhi = m.v[heel].z() + 0.45 * (m.v[tip].z() - m.v[heel].z());
    VSet a;
    for (int i = 0; i < V; ++i)
      if (leg(i) && std::fabs(m.v[i].y() - 0.055 * H) < 0.006 && m.v[i].z() < zhi && m.v[i].z() > zlo - 0.05 &&
          std::fabs(m.v[i].x() - foot_x) < 0.08)
        a.push_back(i);
    jset[ankle] = uniform(a);
    J[ankle] = jset[ankle].pos(m);
    // Knee: ring perpendicular to hip->ankle at 0.285 H.
    Vector3d axis = (J[ankle] - J[hip]).normalized();
    Vector3d p = J[hip] + axis * ((J[hip].y() - 0.285 * H) / -axis.y());
    VSet k;
    for (int it = 0; it < 3; ++it) {
      k = ring(m, p, axis, 0.008, 0.09, leg);
      p = centroid(m, k);
    }
    jset[knee] = uniform(k);
    J[knee] = p;
    // Toe (ball of the foot): ring perpendicular to the foot axis at 73% heel->tip.
    const Vector3d fa = Vector3d(0, 0, 1);
    const double zb = m.v[heel].z() + 0.73 * (m.v[tip].z() - m.v[heel].z());
    VSet t = ring(m, Vector3d(m.v[tip].x(), 0.02, zb), fa, 0.006, 0.07,
                  [&](int i) { return leg(i) && m.v[i].y() < 0.06 * H; });
    jset[toe] = uniform(t);
    J[toe] = jset[toe].pos(m);
  }
  // Arms: principal axis of the arm vertices between the torso and the hand.
  for (int s = 0; s < 2; ++s) {
    const double sx = s == 0 ? 1 : -1;
    VSet armv;
    for (int i = 0; i < V; ++i)
      if (sx * m.v[i].x() > 0.145 * H && sx * m.v[i].x() < 0.24 * H && m.v[i].y() > crotch_y) armv.push_back(i);
    Vector3d mean;
    Vector3d d = principal_axis(m, armv, &mean);
    if (sx * d.x() < 0) d = -d;
    arm_dir[s] = d;
    int end = -1;
    for (int i = 0; i < V; ++i)
      if (sx * m.v[i].x() > 0.15 * H && (end < 0 || (m.v[i] - mean).dot(d) > (m.v[end] - mean).dot(d))) end = i;
    hand_end[s] = m.v[end];
    auto arm = [&](int i) { return sx * m.v[i].x() > 0.04 * H && m.v[i].y() > crotch_y - 0.05; };
    // Shoulder: on the arm axis where |x| = 0.106 H.
    const double ts = (sx * 0.106 * H - mean.x()) / d.x();
    Vector3d ps = mean + ts * d;
    const double te = (hand_end[s] - mean).dot(d);
    Vector3d pw = mean + (te - 0.108 * H) * d;
    VSet rs, rw, re;
    for (int it = 0; it < 3; ++it) {
      rs = ring(m, ps, d, 0.015, 0.05 * H, arm);
      ps = centroid(m, rs);
      rw = ring(m, pw, d, 0.005, 0.03 * H, arm);
      pw = centroid(m, rw);
    }
    Vector3d pe = ps + 0.555 * (pw - ps);
    for (int it = 0; it < 3; ++it) {
      re = ring(m, pe, (pw - ps).normalized(), 0.008, 0.04 * H, arm);
      pe = centroid(m, re);
    }
    const int sh = s == 0 ? M::kShoulderL : M::kShoulderR, el = s == 0 ? M::kElbowL : M::kElbowR;
    const int wr = s == 0 ? M::kWristL : M::kWristR;
    jset[sh] = uniform(rs);
    jset[el] = uniform(re);
    jset[wr] = uniform(rw);
    J[sh] = ps;
    J[el] = pe;
    J[wr] = pw;
    MTC_TRY(place_hand(s, rw));
  }
  // Head top: the highest vertex.
  int top = 0;
  for (int i = 0; i < V; ++i)
    if (m.v[i].y() > m.v[top].y()) top = i;
  head_top = m.v[top];
  head_top_v = top;
  for (int i = 0; i < V; ++i)  // torso slab at spine1 height for the girth measurement
    if (std::fabs(m.v[i].y() - J[M::kSpine1].y()) < 0.01 && std::fabs(m.v[i].x()) < 0.125 * H) girth_set.push_back(i);
  for (int j = 0; j < M::kNumJoints; ++j) {
    if (jset[j].w.empty()) return Status::Errorf("build-body: joint %s has an empty vertex set", M::kJointNames[j]);
    LOG("joint %-12s %8.4f %8.4f %8.4f  (%zu vertices)\n", M::kJointNames[j], J[j].x(), J[j].y(), J[j].z(), jset[j].w.size());
  }
  return Status::Ok();
}

Status BodyBuilder::place_hand(int s, const VSet& wrist_ring) {
  const Vector3d d = arm_dir[s];
  const Vector3d w = J[s == 0 ? M::kWristL : M::kWristR];
  if (hand_of.empty()) {
    hand_of.assign(V, -1);
    finger_of.assign(V, -1);
  }
  const double sx = s == 0 ? 1 : -1;
  for (int i = 0; i < V; ++i)
    if (sx * m.v[i].x() > 0.1 * H && (m.v[i] - w).dot(d) > 0 && (m.v[i] - w).norm() < 0.15 * H) hand_of[i] = s;
  // Geodesic distance from the wrist ring over hand vertices.
  std::vector<double>& g = geo[s];
  g.assign(V, 1e9);
  using QE = std::pair<double, int>;
  std::priority_queue<QE, std::vector<QE>, std::greater<QE>> q;
  for (int i : wrist_ring) {
    g[i] = 0;
    q.push({0.0, i});
  }
  while (!q.empty()) {
    auto [dist, i] = q.top();
    q.pop();
    if (dist > g[i]) continue;
    for (auto& e : m.adj[i]) {
      if (hand_of[e.first] != s && std::find(wrist_ring.begin(), wrist_ring.end(), e.first) == wrist_ring.end()) continue;
      const double nd = dist + e.second;
      if (nd < g[e.first]) {
        g[e.first] = nd;
        q.push({nd, e.first});
      }
    }
  }
  // Component of {g > level} containing vertex seed.
  auto component = [&](int seed, double level) {
    VSet comp;
    std::vector<char> in(V, 0);
    std::vector<int> st{seed};
    in[seed] = 1;
    while (!st.empty()) {
      int i = st.back();
      st.pop_back();
      comp.push_back(i);
      for (auto& e : m.adj[i])
        if (!in[e.first] && hand_of[e.first] == s && g[e.first] > level) {
          in[e.first] = 1;
          st.push_back(e.first);
        }
    }
    std::sort(comp.begin(), comp.end());
    return comp;
  };
  // Five fingertips: local maxima of g over their 2-ring, the five farthest that are more than
  // 1.2 cm apart.
  std::vector<std::pair<double, int>> cand;
  for (int i = 0; i < V; ++i) {
    if (hand_of[i] != s || g[i] > 1e8) continue;
    bool mx = true;
    for (auto& e : m.adj[i]) {
      if (g[e.first] > g[i] && g[e.first] < 1e8) mx = false;
      for (auto& e2 : m.adj[e.first])
        if (g[e2.first] > g[i] && g[e2.first] < 1e8) mx = false;
    }
    if (mx) cand.push_back({-g[i], i});
  }
  std::sort(cand.begin(), cand.end());
  std::vector<int> tips;
  for (auto& c : cand) {
    bool near = false;
    for (int t : tips)
      if ((m.v[t] - m.v[c.second]).norm() < 0.012) near = true;
    if (!near) tips.push_back(c.second);
    if (tips.size() == 5) break;
  }
  if (tips.size() < 5) return Status::Error("build-body: fewer than 5 fingertips found");
  // Web level of each tip: lower the level until its component holds another tip.
  double web[5];
  for (int f = 0; f < 5; ++f) {
    double lev = g[tips[f]] - 0.03;
    for (; lev > 0.005; lev -= 0.002) {
      VSet c = component(tips[f], lev);
      bool other = false;
      for (int u = 0; u < 5; ++u)
        if (u != f && std::binary_search(c.begin(), c.end(), tips[u])) other = true;
      if (other) break;
    }
    web[f] = lev + 0.002;
  }
  // Identify fingers: the thumb has the deepest web (it separates nearest the wrist); the
  // others in order of distance from the thumb tip (index nearest).
  int order[5] = {0, 1, 2, 3, 4};
  int thumb = 0;
  for (int f = 1; f < 5; ++f)
    if (web[f] < web[thumb]) thumb = f;
  // The others as a chain of nearest tips starting from the thumb: index, middle, ring, pinky.
  order[0] = thumb;
  {
    std::vector<char> used(5, 0);
    used[thumb] = 1;
    for (int k = 1; k < 5; ++k) {
      int best = -1;
      for (int f = 0; f < 5; ++f)
        if (!used[f] && (best < 0 || (m.v[tips[f]] - m.v[tips[order[k - 1]]]).norm() <
                                         (m.v[tips[best]] - m.v[tips[order[k - 1]]]).norm()))
          best = f;
      used[best] = 1;
      order[k] = best;
    }
  }
  for (int f = 0; f < 5; ++f)
    LOG("hand %d tip %d: vertex %d (%.3f %.3f %.3f) geodesic %.4f web %.4f\n", s, f, tips[f], m.v[tips[f]].x(),
        m.v[tips[f]].y(), m.v[tips[f]].z(), g[tips[f]], web[f]);
  for (int fi = 0; fi < 5; ++fi) {
    const int f = order[fi];
    const int tip = tips[f];
    const double gt = g[tip], gw = web[f];
    VSet fcomp = component(tip, gw);
    for (int i : fcomp) finger_of[i] = fi;
    auto band = [&](double level, double half, const Vector3d* near, double rad) {
      VSet b;
      for (int i = 0; i < V; ++i) {
        if (hand_of[i] != s || std::fabs(g[i] - level) > half) continue;
        if (near && (m.v[i] - *near).norm() > rad) continue;
        if (!near && finger_of[i] != fi) continue;
        b.push_back(i);
      }
      return b;
    };
    double lv[4];
    if (fi == 0) {  // thumb: CMC, MCP, IP, tip at fractions of the wrist->tip geodesic
      lv[0] = 0.25 * gt;
      lv[1] = 0.55 * gt;
      lv[2] = 0.78 * gt;
      lv[3] = gt - 0.004;
    } else {
      const double Lf = (gt - gw) / 0.82;
      lv[0] = gw - 0.18 * Lf;
      lv[1] = lv[0] + 0.45 * Lf;
      lv[2] = lv[0] + 0.75 * Lf;
      lv[3] = gt - 0.004;
    }
    Vector3d pos[4];
    VSet sets[4];
    // Distal joints first (inside the finger component), then extrapolate the finger axis
    // proximally to pick palm vertices for the joints below the web.
    for (int k = 3; k >= 0; --k) {
      const bool inside = lv[k] > gw + 0.003;
      if (k == 3) {
        for (int i : fcomp)
          if (g[i] > lv[3]) sets[3].push_back(i);
      } else if (inside) {
        sets[k] = band(lv[k], 0.0035, nullptr, 0);
      } else {
        const Vector3d ax = (pos[k + 1] - pos[std::min(3, k + 2)]).normalized();
        const double step = lv[k + 1] - lv[k];
        Vector3d guess = pos[k + 1] + ax * step;
        const double rad = fi == 0 ? 0.022 : 0.011;
        for (int it = 0; it < 2; ++it) {
          sets[k] = band(lv[k], 0.005, &guess, rad);
          if (!sets[k].empty()) guess = centroid(m, sets[k]);
        }
      }
      if (sets[k].empty()) return Status::Errorf("build-body: empty vertex set for finger %d joint %d (side %d)", fi, k, s);
      pos[k] = centroid(m, sets[k]);
    }
    for (int k = 0; k < 4; ++k) {
      const int j = M::hand_joint(M::Side(s), M::Finger(fi), k);
      jset[j] = uniform(sets[k]);
      J[j] = pos[k];
    }
  }
  return Status::Ok();
}

int BodyBuilder::child_of(int j) const {  // the child that ends joint j's bone (-1 for leaves)
  switch (j) {
    case M::kPelvis: return M::kSpine1;
    case M::kSpine3: return M::kNeck;
    case M::kWristL: return M::hand_joint(M::kLeft, M::kMiddle, 0);
    case M::kWristR: return M::hand_joint(M::kRight, M::kMiddle, 0);
    default: break;
  }
  for (int c = 0; c < M::kNumJoints; ++c)
    if (M::kJointParents[c] == j) return c;
  return -1;
}

Vector3d BodyBuilder::bone_end(int j) const {
  const int c = child_of(j);
  if (c >= 0) return J[c];
  if (j == M::kHead) return head_top;
  if (j == M::kToeL) return toe_tip[0];
  if (j == M::kToeR) return toe_tip[1];
  return J[j];  // fingertips: a point
}

int BodyBuilder::side_of_joint(int j) {
  static const int L[] = {M::kHipL, M::kKneeL, M::kAnkleL, M::kToeL, M::kCollarL, M::kShoulderL, M::kElbowL, M::kWristL};
  static const int R[] = {M::kHipR, M::kKneeR, M::kAnkleR, M::kToeR, M::kCollarR, M::kShoulderR, M::kElbowR, M::kWristR};
  for (int a : L) if (a == j) return 0;
  for (int a : R) if (a == j) return 1;
  if (j >= M::kHandL && j < M::kHandR) return 0;
  if (j >= M::kHandR) return 1;
  return -1;
}

// Subtree test: is k in the subtree of j (inclusive)?
bool BodyBuilder::in_subtree(int k, int j) {
  for (int a = k; a >= 0; a = M::kJointParents[a])
    if (a == j) return true;
  return false;
}

}  // namespace body
}  // namespace wt
