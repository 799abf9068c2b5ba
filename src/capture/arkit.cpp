// capture/arkit.cpp — see arkit.h.
#include "capture/arkit.h"

#include <cstring>

namespace mtc {
namespace capture {

const char* const kArkitNames[kArkitCount] = {
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel",
    "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft",
    "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight",
    "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft",
    "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft",
    "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut"};

namespace {
struct Rule {
  const char* arkit;
  const char* e0;
  float g0;
  const char* e1;
  float g1;
};
const Rule kRules[] = {
    {"eyeBlinkLeft", "eye_close_l", 1, nullptr, 0},       {"eyeBlinkRight", "eye_close_r", 1, nullptr, 0},
    {"jawOpen", "jaw_open", 1, nullptr, 0},               {"mouthPucker", "pucker", 1, nullptr, 0},
    {"mouthSmileLeft", "smile_l", 1, nullptr, 0},         {"mouthSmileRight", "smile_r", 1, nullptr, 0},
    {"mouthFrownLeft", "frown_l", 1, nullptr, 0},         {"mouthFrownRight", "frown_r", 1, nullptr, 0},
    {"mouthStretchLeft", "stretch_l", 1, nullptr, 0},     {"mouthStretchRight", "stretch_r", 1, nullptr, 0},
    {"mouthUpperUpLeft", "upper_lip_raise", 1, nullptr, 0}, {"mouthUpperUpRight", "upper_lip_raise", 1, nullptr, 0},
    {"mouthLowerDownLeft", "lower_lip_depress", 1, nullptr, 0},
    {"mouthLowerDownRight", "lower_lip_depress", 1, nullptr, 0},
    {"browDownLeft", "brow_down_l", 1, nullptr, 0},       {"browDownRight", "brow_down_r", 1, nullptr, 0},
    {"browOuterUpLeft", "brow_up_l", 1, nullptr, 0},      {"browOuterUpRight", "brow_up_r", 1, nullptr, 0},
    {"browInnerUp", "brow_up_l", 0.5f, "brow_up_r", 0.5f}, {"cheekPuff", "cheek_puff_l", 0.5f, "cheek_puff_r", 0.5f},
};

int find(const std::vector<std::string>& names, const char* n) {
  if (!n) return -1;
  for (size_t k = 0; k < names.size(); ++k)
    if (names[k] == n) return int(k);
  return -1;
}
}  // namespace

void build_arkit_map(const std::vector<std::string>& expr_names, ArkitMap* map) {
  for (int a = 0; a < kArkitCount; ++a) {
    map->src[a][0] = map->src[a][1] = -1;
    map->gain[a][0] = map->gain[a][1] = 0;
  }
  for (const Rule& r : kRules) {
    int a = -1;
    for (int q = 0; q < kArkitCount; ++q)
      if (std::strcmp(kArkitNames[q], r.arkit) == 0) a = q;
    const int k0 = find(expr_names, r.e0), k1 = find(expr_names, r.e1);
    if (a < 0 || k0 < 0) continue;
    map->src[a][0] = k0;
    map->gain[a][0] = r.g0;
    if (k1 >= 0) {
      map->src[a][1] = k1;
      map->gain[a][1] = r.g1;
    }
  }
}

void arkit_weights(const ArkitMap& map, const double* sigma, int n, float* w) {
  for (int a = 0; a < kArkitCount; ++a) {
    double v = 0;
    for (int i = 0; i < 2; ++i)
      if (map.src[a][i] >= 0 && map.src[a][i] < n) v += map.gain[a][i] * sigma[map.src[a][i]];
    w[a] = float(v < 0 ? 0 : (v > 1 ? 1 : v));
  }
}

void arkit_targets(const ArkitMap& map, const std::vector<std::vector<float>>& deltas, std::vector<int>* names,
                   std::vector<std::vector<float>>* target_deltas) {
  names->clear();
  target_deltas->clear();
  const int browInner = 43;
  for (int a = 0; a < kArkitCount; ++a) {
    if (!map.driven(a) || a == browInner) continue;
    const int k0 = map.src[a][0];
    if (k0 >= int(deltas.size())) continue;
    // a basis shared with another driven name (the Left/Right pairs of one basis): halves
    int uses = 0;
    for (int b = 0; b < kArkitCount; ++b)
      if (b != browInner && map.src[b][0] == k0 && map.src[b][1] < 0) ++uses;
    std::vector<float> d(deltas[size_t(k0)].size(), 0.f);
    for (int i = 0; i < 2; ++i) {
      const int k = map.src[a][i];
      if (k < 0 || k >= int(deltas.size())) continue;
      // cheekPuff: both halves at gain 1 (its weight is their mean)
      const float g = map.src[a][1] >= 0 ? 1.f : 1.f / float(uses > 0 ? uses : 1);
      for (size_t v = 0; v < d.size(); ++v) d[v] += g * deltas[size_t(k)][v];
    }
    names->push_back(a);
    target_deltas->push_back(std::move(d));
  }
}

}  // namespace capture
}  // namespace mtc
