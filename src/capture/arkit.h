// capture/arkit.h — ARKit-style expression weights (the 52 blendshape names of ARKit's
// ARFaceAnchor, which VRM "perfect sync" avatars and Live Link Face use) from the fitted σ.
//
// Each ARKit weight is w_a = clamp(Σ_k M_ak σ_k, 0, 1) over the model's named expression bases
// (model/body_model.h; docs/model.md: a basis at σ = 1 is its full expression). Left/Right are
// the person's own, as in ARKit. Driven (the rest stay 0):
//   eyeBlinkLeft/Right      eye_close_l/r         jawOpen              jaw_open
//   mouthSmileLeft/Right    smile_l/r             mouthFrownLeft/Right frown_l/r
//   mouthStretchLeft/Right  stretch_l/r           mouthPucker          pucker
//   mouthUpperUpLeft/Right  upper_lip_raise       mouthLowerDownLeft/Right lower_lip_depress
//   browDownLeft/Right      brow_down_l/r         browOuterUpLeft/Right brow_up_l/r
//   browInnerUp             ½(brow_up_l + brow_up_r)   cheekPuff      ½(cheek_puff_l + cheek_puff_r)
// As glTF morph targets (arkit_targets) a weight's target is its basis; a basis shared by a
// Left/Right pair is split in halves so both at weight 1 give the basis once; browInnerUp has no
// target of its own (the two brow_up bases carry the brows) and is a stream-only value.
#pragma once
#include <string>
#include <vector>

namespace mtc {
namespace capture {

constexpr int kArkitCount = 52;
extern const char* const kArkitNames[kArkitCount];

struct ArkitMap {
  int src[kArkitCount][2];    // expression index or −1
  float gain[kArkitCount][2];
  bool driven(int a) const { return src[a][0] >= 0; }
};

// From the model's expression names (unknown names are ignored).
void build_arkit_map(const std::vector<std::string>& expr_names, ArkitMap* map);
// W[kArkitCount] from SIGMA[N]. No allocation.
void arkit_weights(const ArkitMap& map, const double* sigma, int n, float* w);
// glTF targets: for each driven name with a target, its index A and its delta
// Σ_k gain·E_k (gain halved for a shared basis, as above). DELTAS[k] = E_k (V x 3).
void arkit_targets(const ArkitMap& map, const std::vector<std::vector<float>>& deltas, std::vector<int>* names,
                   std::vector<std::vector<float>>* target_deltas);

}  // namespace capture
}  // namespace mtc
