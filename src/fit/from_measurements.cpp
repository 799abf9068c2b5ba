// fit/from_measurements.cpp — see from_measurements.h.
#include "fit/from_measurements.h"

#include <algorithm>
#include <cmath>

#include "measure/landmarks.h"

namespace mtc {
namespace fit {

namespace {
struct Src { int kind; int side; int row; };  // Layout::meas_*: 0 body, 1 hand, 2 face, -1 none
}  // namespace

void frame_from_measurements(const measure::Measurements& m, const Layout& L, FitFrame* f,
                             double min_leg_confidence) {
  *f = FitFrame();
  auto source_of = [&](int k) { return Src{L.meas_kind[k], L.meas_side[k], L.meas_row[k]}; };
  int kp_of_body[measure::kBodyKpCount];  // the layout keypoint measured by each body row
  for (int& v : kp_of_body) v = -1;
  for (int k = 0; k < L.num_keypoints; ++k)
    if (L.meas_kind[k] == 0 && L.meas_row[k] < measure::kBodyKpCount) kp_of_body[L.meas_row[k]] = k;
  for (int k = 0; k < L.num_keypoints; ++k) {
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
  // A leg counts as seen when its knee and ankle are confident and its heel and toe lie inside
  // the frame (the body net also places confident-looking legs below the frame's edge). Unseen
  // legs lose their terms; with both unseen the frame is upper-body input (Section 4.5).
  bool leg_seen[2];
  for (int side = 0; side < 2; ++side) {
    const int knee = 25 + side, ankle = 27 + side, heel = 29 + side, toe = 31 + side;
    auto inside = [&](int r) {
      return m.body[r].x >= 0 && m.body[r].y >= 0 && m.body[r].x < m.width && m.body[r].y < m.height;
    };
    leg_seen[side] = m.body_found && m.body[knee].conf >= min_leg_confidence &&
                     m.body[ankle].conf >= min_leg_confidence && inside(heel) && inside(toe);
    if (leg_seen[side]) continue;
    const int sk[4] = {kp_of_body[knee], kp_of_body[ankle], kp_of_body[heel], kp_of_body[toe]};
    for (int k : sk)
      if (k >= 0) f->kp_conf[k] = 0;
    for (int p = 0; p < L.num_parts; ++p)
      for (int k : sk)
        if (k >= 0 && (L.parts[p].parent_kp == k || L.parts[p].child_kp == k)) f->dir_conf[p] = 0;
  }
  f->upper_body = m.body_found && !leg_seen[0] && !leg_seen[1];
}

void orientations_to_gravity(const double g[3], FitFrame* f) {
  // axis ŷ × g = (g_z, 0, −g_x), angle acos(g_y); Rodrigues' formula on each direction
  double ax[3] = {g[2], 0, -g[0]};
  const double an = std::sqrt(ax[0] * ax[0] + ax[2] * ax[2]);
  if (!(an > 1e-12)) return;  // g = ŷ: nothing to turn (g = −ŷ, a camera upside down, is left as it is)
  for (double& v : ax) v /= an;
  const double c = std::max(-1.0, std::min(1.0, g[1])), s = std::sqrt(1 - c * c);
  for (int p = 0; p < kMaxParts; ++p) {
    double* d = f->dir[p];
    const double kd = ax[0] * d[0] + ax[2] * d[2];
    const double cr[3] = {ax[1] * d[2] - ax[2] * d[1], ax[2] * d[0] - ax[0] * d[2], ax[0] * d[1] - ax[1] * d[0]};
    for (int i = 0; i < 3; ++i) d[i] = d[i] * c + cr[i] * s + ax[i] * kd * (1 - c);
  }
}

}  // namespace fit
}  // namespace mtc
