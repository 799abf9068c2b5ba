// weights_tool/body_skinning.cpp — build-body step 3: bone-heat skinning weights
// (weights_tool/skin_heat.h) restricted by region, the face faded onto the head, arm weights
// faded off the torso flank, then the 4 largest kept and normalised.
#include <algorithm>
#include <functional>
#include <queue>

#include "body_builder.h"

namespace wt {
namespace body {

// Bone segments for the heat solve: every joint's bone (joint -> child), plus the pelvis's
// segments to the hips, the chest's to the collars and the wrist's to every finger base, so
// the hip, chest and palm regions each have their own nearest bone.
std::vector<wt::HeatBone> BodyBuilder::heat_bones() const {
  std::vector<wt::HeatBone> b;
  for (int j = 0; j < M::kNumJoints; ++j) {
    if (j >= M::kHandL && child_of(j) < 0) continue;  // fingertips carry no bone
    // Bones that end on the surface (head top, toe tips) stop short of it, inside the body.
    const bool to_surface = j == M::kHead || j == M::kToeL || j == M::kToeR;
    b.push_back({j, J[j], to_surface ? Vector3d(J[j] + 0.8 * (bone_end(j) - J[j])) : bone_end(j)});
  }
  for (int hp : {M::kHipL, M::kHipR}) b.push_back({M::kPelvis, J[M::kPelvis], J[hp]});
  for (int c : {M::kCollarL, M::kCollarR}) b.push_back({M::kSpine3, J[M::kSpine3], J[c]});
  for (int s = 0; s < 2; ++s)
    for (int f = 0; f < 5; ++f)
      b.push_back({M::wrist_joint(M::Side(s)), J[M::wrist_joint(M::Side(s))], J[M::hand_joint(M::Side(s), M::Finger(f), 0)]});
  return b;
}

// Region rules for the heat weights (only hands, face and skull: the surface diffusion
// and the visibility test already keep legs, arms and torso apart).
bool BodyBuilder::allowed_heat(int i, int j) const {
  const Vector3d& p = m.v[i];
  const int js = side_of_joint(j);
  const bool is_hand = j >= M::kHandL;
  const int hs = hand_of[i];
  if (hs >= 0) {  // hand vertex: its wrist or that hand's finger bones; fingers: own bones only
    if (j == M::wrist_joint(M::Side(hs))) return finger_of[i] < 0;
    if (!is_hand || js != hs) return false;
    const int f = (j - (hs == 0 ? M::kHandL : M::kHandR)) / 4;
    if (finger_of[i] >= 0) return f == finger_of[i];
    return true;
  }
  if (is_hand) return false;
  // No hard left/right cut: where a collar or hip field reaches the midline it must fade
  // smoothly into the other side's (a cut tears the shoulder-width basis at the sternum).
  const bool headneck = j == M::kHead || j == M::kNeck;
  if (p.y() > J[M::kHead].y() - 0.01) return headneck;  // the skull (the face: face_on_head())
  return true;
}

// The face (in front of the head joint, |x| < 10 cm) belongs to the head: every other joint's
// weight fades out from 2 cm below the chin landmark to 1 cm above it (smoothstep, so no seam
// on the throat), then each vertex is renormalised.
void BodyBuilder::face_on_head() {
  const double chin = lm_pos[152].y();
  // First the whole lower head (jaw line and sides, in front of 5 cm behind the head joint):
  // only head and neck remain above the chin, faded in over the 3 cm below it.
  for (int i = 0; i < V; ++i) {
    const Vector3d& p = m.v[i];
    if (p.z() < J[M::kHead].z() - 0.05 || hand_of[i] >= 0) continue;
    const double f = 1 - smoothstep(chin - 0.03, chin, p.y());
    if (f >= 1) continue;
    double tot = 0;
    for (int j = 0; j < M::kNumJoints; ++j) {
      if (j != M::kHead && j != M::kNeck) wfull[i][j] *= f;
      tot += wfull[i][j];
    }
    if (tot <= 1e-12) {
      wfull[i][M::kHead] = 1;
      tot = 1;
    }
    for (double& w : wfull[i]) w /= tot;
  }
  for (int i = 0; i < V; ++i) {
    const Vector3d& p = m.v[i];
    if (p.z() < J[M::kHead].z() - 0.01 || std::fabs(p.x()) > 0.1) continue;
    const double f = 1 - smoothstep(chin - 0.02, chin + 0.01, p.y());
    if (f >= 1) continue;
    double tot = 0;
    for (int j = 0; j < M::kNumJoints; ++j) {
      if (j != M::kHead) wfull[i][j] *= f;
      tot += wfull[i][j];
    }
    if (tot <= 1e-12) {
      wfull[i][M::kHead] = 1;
      tot = 1;
    }
    for (double& w : wfull[i]) w /= tot;
  }
}

// The torso's flank below the armpit lies close to the hanging upper arm, and bone heat leaks
// some arm weight onto it (a dent when the arm swings). Such a vertex is near the wrist in
// space but far from it over the surface (the path climbs to the armpit and back down): with
// ratio = geodesic(wrist ring -> vertex) / |vertex - wrist|, arm vertices have ratio ~1, the
// flank > 1.4 (denominator floored at 0.2 m). The arm-chain weights (shoulder and below) fade out smoothly with that ratio
// (1 - smoothstep(1.15, 1.45)), continuous over the mesh; then each vertex is renormalised.
void BodyBuilder::fade_arm_weights_on_torso() {
  for (int s = 0; s < 2; ++s) {
    const int wr = M::wrist_joint(M::Side(s)), sh = s == 0 ? M::kShoulderL : M::kShoulderR;
    std::vector<double> g(V, 1e9);
    using QE = std::pair<double, int>;
    std::priority_queue<QE, std::vector<QE>, std::greater<QE>> q;
    for (auto& e : jset[wr].w) {
      g[e.first] = (m.v[e.first] - J[wr]).norm();
      q.push({g[e.first], e.first});
    }
    while (!q.empty()) {
      auto [d, i] = q.top();
      q.pop();
      if (d > g[i]) continue;
      for (auto& e : m.adj[i])
        if (d + e.second < g[e.first]) {
          g[e.first] = d + e.second;
          q.push({g[e.first], e.first});
        }
    }
    int faded = 0;
    for (int i = 0; i < V; ++i) {
      if (hand_of[i] >= 0) continue;
      // The denominator is floored at 0.2 m: near the wrist the ratio of two small numbers means
      // nothing (and the forearm must keep its arm weights).
      const double ratio = g[i] / std::max(0.2, (m.v[i] - J[wr]).norm());
      const double f = 1 - smoothstep(1.15, 1.45, ratio);
      double arm = 0;
      for (int j = 0; j < M::kNumJoints; ++j)
        if (in_subtree(j, sh)) arm += wfull[i][j];
      if (f >= 1 || arm == 0) continue;
      double tot = 0;
      for (int j = 0; j < M::kNumJoints; ++j) {
        if (in_subtree(j, sh)) wfull[i][j] *= f;
        tot += wfull[i][j];
      }
      if (tot <= 1e-12) {  // nothing else: give it to the chest
        wfull[i][M::kSpine3] = 1;
        tot = 1;
      }
      for (double& w : wfull[i]) w /= tot;
      ++faded;
    }
    LOG("arm weights faded on %d torso vertices (side %d)\n", faded, s);
  }
}

Status BodyBuilder::skin() {
  // Bone heat (weights_tool/skin_heat.h): smooth fields diffused over the surface.
  MTC_TRY(wt::bone_heat_weights(m.v, m.tri, heat_bones(), M::kNumJoints,
                                [this](int i, int j) { return allowed_heat(i, j); }, &wfull, &heat_stats));
  LOG("bone heat: %d vertices saw no bone, %d edges with clamped cotangent\n", heat_stats.no_visible,
      heat_stats.nonpositive_cot);
  fade_arm_weights_on_torso();
  face_on_head();
  for (int j = 0; j < M::kNumJoints; ++j)
    if (heat_stats.no_visible_by_joint[j]) LOG("  no visible bone, nearest %s: %d\n", M::kJointNames[j], heat_stats.no_visible_by_joint[j]);
  skin_j.assign(V, {0, 0, 0, 0});
  skin_w.assign(V, {0, 0, 0, 0});
  for (int i = 0; i < V; ++i) {
    std::vector<std::pair<double, int>> o;
    for (int j = 0; j < M::kNumJoints; ++j)
      if (wfull[i][j] > 0) o.push_back({-wfull[i][j], j});
    std::sort(o.begin(), o.end());
    double tot = 0;
    for (int k = 0; k < 4 && k < int(o.size()); ++k) tot -= o[k].first;
    for (int k = 0; k < 4; ++k) {
      if (k < int(o.size()) && -o[k].first / tot > 1e-4) {
        skin_j[i][k] = o[k].second;
        skin_w[i][k] = -o[k].first / tot;
      } else {
        skin_j[i][k] = skin_j[i][0];
        skin_w[i][k] = 0;
      }
    }
    double t2 = skin_w[i][0] + skin_w[i][1] + skin_w[i][2] + skin_w[i][3];
    for (double& w : skin_w[i]) w /= t2;
    std::fill(wfull[i].begin(), wfull[i].end(), 0.0);
    for (int k = 0; k < 4; ++k) wfull[i][skin_j[i][k]] += skin_w[i][k];
  }
  return Status::Ok();
}

}  // namespace body
}  // namespace wt
