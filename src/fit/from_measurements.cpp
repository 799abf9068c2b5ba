// fit/from_measurements.cpp — see from_measurements.h.
#include "fit/from_measurements.h"

#include <algorithm>
#include <cmath>

#include "measure/landmarks.h"

namespace mtc {
namespace fit {

namespace {
// Where a skeleton keypoint comes from: body row, hand (side, row) or face row.
struct Src { int kind; int side; int row; };  // kind 0 body, 1 hand, 2 face, -1 none
constexpr int kBodyOf[25] = {0, 2, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28,
                             29, 30, 31, 32, measure::kMidHip, measure::kMidShoulder};
// Face points in skeleton order (left = the subject's left): brow inner/outer, eye inner/outer
// (left, right alternating), then nose tip, nose base, upper lip top, lower lip bottom.
constexpr int kFaceOf[12] = {336, 107, 300, 70, measure::kFaceLeftEyeInnerCorner,
                             measure::kFaceRightEyeInnerCorner, measure::kFaceLeftEyeOuterCorner,
                             measure::kFaceRightEyeOuterCorner, measure::kFaceNoseTip, 2,
                             measure::kFaceUpperLipTop, measure::kFaceLowerLipBottom};
Src source_of(int k) {
  if (k < 25) return Src{0, 0, kBodyOf[k]};
  if (k < kSkHandR) return Src{1, 0, k - kSkHandL};
  if (k < kSkFace) return Src{1, 1, k - kSkHandR};
  if (k < kSkNumKp) return Src{2, 0, kFaceOf[k - kSkFace]};
  return Src{-1, 0, 0};
}
}  // namespace

void frame_from_measurements(const measure::Measurements& m, const Layout& L, FitFrame* f,
                             double min_leg_confidence) {
  *f = FitFrame();
  for (int k = 0; k < L.num_keypoints && k < kSkNumKp; ++k) {
    const Src s = source_of(k);
    const measure::Keypoint* kp = nullptr;
    if (s.kind == 0 && m.body_found) kp = &m.body[s.row];
    if (s.kind == 1 && m.hand[s.side].found && s.row != 0) kp = &m.hand[s.side].kp[s.row];
    if (s.kind == 2 && m.face_found) kp = &m.face[s.row];
    if (!kp) continue;
    f->kp[k][0] = kp->x;
    f->kp[k][1] = kp->y;
    f->kp_conf[k] = std::max(0.0f, std::min(1.0f, kp->conf));
  }
  for (int p = 0; p < L.num_parts; ++p) {
    const Src a = source_of(L.parts[p].parent_kp), b = source_of(L.parts[p].child_kp);
    if (a.kind != b.kind || a.side != b.side || a.kind == 2 || a.kind < 0) continue;
    const measure::Point3 *wa, *wb;
    double ca, cb;
    if (a.kind == 0) {
      if (!m.body_found) continue;
      wa = &m.body_world[a.row];
      wb = &m.body_world[b.row];
      ca = m.body[a.row].conf;
      cb = m.body[b.row].conf;
    } else {
      const measure::HandMeasurements& h = m.hand[a.side];
      if (!h.found) continue;
      wa = &h.world[a.row];
      wb = &h.world[b.row];
      ca = h.kp[a.row].conf;
      cb = h.kp[b.row].conf;
    }
    const double v[3] = {double(wb->x) - wa->x, double(wb->y) - wa->y, double(wb->z) - wa->z};
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(n > 1e-3)) continue;
    for (int i = 0; i < 3; ++i) f->dir[p][i] = v[i] / n;
    f->dir_conf[p] = std::max(0.0, std::min(1.0, std::min(ca, cb)));
  }
  f->upper_body = m.body_found && m.body[25].conf < min_leg_confidence &&
                  m.body[26].conf < min_leg_confidence;
}

}  // namespace fit
}  // namespace mtc
