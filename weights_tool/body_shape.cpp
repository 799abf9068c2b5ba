// weights_tool/body_shape.cpp — build-body step 4: the rest mesh made sex-neutral, then 13
// hand-designed displacement fields (12 of one standard deviation of adult variation, and the
// sex axis), Gram–Schmidt under the mesh-edge (Dirichlet) inner product in priority order, each
// rescaled so one unit keeps its named measurement's change.
#include <algorithm>

#include "body_builder.h"

namespace wt {
namespace body {

// Displacement from stretching bones: bone b moves its distal part by delta_b * dir_b; vertices
// skinned to b move in proportion to their position along the bone.
VectorXd BodyBuilder::stretch(const std::vector<std::pair<int, Vector3d>>& bones) const {
  VectorXd d = VectorXd::Zero(3 * V);
  for (int i = 0; i < V; ++i) {
    Vector3d acc = Vector3d::Zero();
    for (int j = 0; j < M::kNumJoints; ++j) {
      const double w = wfull[i][j];
      if (w == 0) continue;
      for (auto& b : bones) {
        const int bj = b.first;
        // The distal part: every descendant of the bone's joint (for the pelvis only the spine
        // above it, so the legs stay).
        const int root = bj == M::kPelvis ? M::kSpine1 : bj;
        if (j == bj) {
          const Vector3d e = bone_end(bj) - J[bj];
          const double L2 = e.squaredNorm();
          const double t = L2 > 1e-12 ? std::min(1.0, std::max(0.0, (m.v[i] - J[bj]).dot(e) / L2)) : 0;
          acc += w * t * b.second;
        } else if (in_subtree(j, root)) {
          acc += w * b.second;
        }
      }
    }
    d.segment<3>(3 * i) = acc;
  }
  return d;
}

VectorXd BodyBuilder::radial(const std::vector<int>& joints, double frac, bool horizontal) const {
  VectorXd d = VectorXd::Zero(3 * V);
  for (int i = 0; i < V; ++i) {
    Vector3d acc = Vector3d::Zero();
    for (int j : joints) {
      const double w = wfull[i][j];
      if (w == 0) continue;
      const Vector3d a = J[j], b = bone_end(j);
      Vector3d e = b - a;
      if (horizontal) e = Vector3d(0, 1, 0);
      const double L2 = e.squaredNorm();
      const double t = L2 > 1e-12 ? (m.v[i] - a).dot(e) / L2 : 0;
      Vector3d r = m.v[i] - (a + (horizontal ? t : std::min(1.0, std::max(0.0, t))) * e);
      if (horizontal) r.y() = 0;
      acc += w * frac * r;
    }
    d.segment<3>(3 * i) = acc;
  }
  return d;
}

VectorXd BodyBuilder::scale_about(const std::vector<int>& joints, int center, double frac) const {
  VectorXd d = VectorXd::Zero(3 * V);
  for (int i = 0; i < V; ++i) {
    double w = 0;
    for (int j : joints) w += wfull[i][j];
    d.segment<3>(3 * i) = w * frac * (m.v[i] - J[center]);
  }
  return d;
}

std::vector<int> BodyBuilder::hand_joints(int s) const {
  std::vector<int> r{M::wrist_joint(M::Side(s))};
  for (int k = 0; k < 20; ++k) r.push_back((s == 0 ? M::kHandL : M::kHandR) + k);
  return r;
}

// The breasts of the rest mesh as a forward displacement field (metres, +z): how far each
// front-chest vertex stands ahead of a flat chest wall. The wall at height y is the sternum's
// front (the midline, |x| < 1.5 cm) curving back laterally by kWallCurve·x² (the chest wall's
// curvature, read off the rest mesh above and below the breasts); the field is windowed to the
// torso's front between the spine2 and neck heights and to |x| < 15 cm, the arms excluded by
// their skinning weights. Where the surface stands ahead of that wall, a membrane fill (below)
// gives the flat chest; the field is smoothed by 4 rounds of neighbour averaging so it has no kink.
// Subtracting the field leaves a flat (male) chest; chest_peak_v / sternum_v mark its measurement.
VectorXd BodyBuilder::chest_bulge() {
  constexpr double kWallCurve = 1.6;  // 1/m: the wall 1.6 cm behind the sternum at x = 10 cm
  constexpr int kSmoothRounds = 4, kFillRounds = 400;
  const double ylo = J[M::kSpine2].y(), yhi = J[M::kNeck].y(), zfront = J[M::kSpine3].z();
  // Sternum profile: per 5 mm band of height, the foremost midline vertex.
  const int nb = std::max(1, int(std::ceil((yhi - ylo) / 0.005)) + 1);
  std::vector<double> zst(nb, -1e9);
  for (int i = 0; i < V; ++i) {
    const Vector3d& p = m.v[i];
    if (std::fabs(p.x()) > 0.015 || p.y() < ylo || p.y() > yhi || p.z() < zfront) continue;
    const int b = std::min(nb - 1, int((p.y() - ylo) / 0.005));
    zst[b] = std::max(zst[b], p.z());
  }
  if (std::all_of(zst.begin(), zst.end(), [](double z) { return z < -1e8; })) zst.assign(nb, zfront);
  for (int b = 0; b < nb; ++b)  // fill empty bands from the nearest filled ones
    if (zst[b] < -1e8) {
      int lo = b, hi = b;
      while (lo >= 0 && zst[lo] < -1e8) --lo;
      while (hi < nb && zst[hi] < -1e8) ++hi;
      zst[b] = lo < 0 ? zst[hi] : hi >= nb ? zst[lo] : 0.5 * (zst[lo] + zst[hi]);
    }
  auto sternum_z = [&](double y) {
    if (nb < 2) return zst[0];
    const double f = std::min(double(nb - 1), std::max(0.0, (y - ylo) / 0.005 - 0.5));
    const int b = std::min(nb - 2, int(f));
    return zst[b] + (f - b) * (zst[b + 1] - zst[b]);
  };
  std::vector<double> h(V, 0.0);
  for (int i = 0; i < V; ++i) {
    const Vector3d& p = m.v[i];
    if (p.y() < ylo - 0.03 || p.y() > yhi + 0.03 || p.z() < zfront) continue;
    double arm = wfull[i][M::kHead] + wfull[i][M::kNeck];
    for (int j = 0; j < M::kNumJoints; ++j)
      if (in_subtree(j, M::kShoulderL) || in_subtree(j, M::kShoulderR)) arm += wfull[i][j];
    const double win = smoothstep(ylo - 0.03, ylo, p.y()) * (1 - smoothstep(yhi, yhi + 0.03, p.y())) *
                       (1 - smoothstep(0.10, 0.15, std::fabs(p.x()))) * smoothstep(zfront, zfront + 0.04, p.z()) *
                       std::max(0.0, 1 - arm);
    h[i] = win * std::max(0.0, p.z() - (sternum_z(p.y()) - kWallCurve * p.x() * p.x()));
  }
  // The flat chest inside the region the wall marks (h > 0.5 mm): the membrane (harmonic) fill of
  // the front coordinate z from the region's border, Gauss–Seidel in vertex order. It follows the
  // surface, so the breast's underside, which overhangs the fold below it, flattens without a
  // step; the field is the rest mesh's z ahead of that fill.
  {
    std::vector<double> z(V);
    std::vector<char> in(V, 0);
    for (int i = 0; i < V; ++i) z[i] = m.v[i].z(), in[i] = h[i] > 5e-4;
    for (int it = 0; it < kFillRounds; ++it)
      for (int i = 0; i < V; ++i) {
        if (!in[i] || m.adj[i].empty()) continue;
        double s = 0;
        for (auto& e : m.adj[i]) s += z[e.first];
        z[i] = s / double(m.adj[i].size());
      }
    for (int i = 0; i < V; ++i) h[i] = in[i] ? m.v[i].z() - z[i] : 0.0;
  }
  for (int it = 0; it < kSmoothRounds; ++it) {
    std::vector<double> n(V);
    for (int i = 0; i < V; ++i) {
      double s = 0;
      for (auto& e : m.adj[i]) s += h[e.first];
      n[i] = m.adj[i].empty() ? h[i] : 0.5 * h[i] + 0.5 * s / double(m.adj[i].size());
    }
    h.swap(n);
  }
  VectorXd d = VectorXd::Zero(3 * V);
  for (int i = 0; i < V; ++i) d[3 * i + 2] = h[i];
  // Measurement points: each side's most displaced vertex, and the sternum vertex at their height.
  for (int s = 0; s < 2; ++s) {
    int best = -1;
    for (int i = 0; i < V; ++i)
      if ((s == 0) == (m.v[i].x() > 0) && (best < 0 || h[i] > h[best])) best = i;
    chest_peak_v[s] = best;
  }
  const double yp = 0.5 * (m.v[chest_peak_v[0]].y() + m.v[chest_peak_v[1]].y());
  sternum_v = -1;
  for (int i = 0; i < V; ++i)
    if (std::fabs(m.v[i].x()) < 0.015 && std::fabs(m.v[i].y() - yp) < 0.02 && m.v[i].z() > zfront &&
        (sternum_v < 0 || m.v[i].z() > m.v[sternum_v].z()))
      sternum_v = i;
  if (sternum_v < 0) sternum_v = chest_peak_v[0];  // no midline vertex there: the measurement reads 0
  LOG("chest: bulge %.4f m (left) %.4f m (right) at y %.3f, x %+.3f / %+.3f; sternum vertex %d z %.3f\n", h[chest_peak_v[0]],
      h[chest_peak_v[1]], yp, m.v[chest_peak_v[0]].x(), m.v[chest_peak_v[1]].x(), sternum_v, m.v[sternum_v].z());
  return d;
}

void BodyBuilder::build_shape() {
  // The rest mesh made sex-neutral: the MakeHuman base mesh carries a woman's chest, so half of
  // its breast field is taken off before any basis is built (rest_chest_share); the sex basis
  // below adds the other half back at φ_sex = +1 and takes it off at φ_sex = −1 (a flat chest).
  // Joints follow their vertex sets (J = R_J x).
  const VectorXd bulge = chest_bulge();
  double jgap = 0;
  for (int j = 0; j < M::kNumJoints; ++j) jgap = std::max(jgap, (jset[j].pos(m) - J[j]).norm());
  for (int i = 0; i < V; ++i) m.v[i] -= rest_chest_share * Vector3d(bulge.segment<3>(3 * i));
  for (int j = 0; j < M::kNumJoints; ++j) J[j] = jset[j].pos(m);
  LOG("rest mesh: %.2f of the chest field removed; joints were %.2e m from their vertex sets\n", rest_chest_share, jgap);
  std::vector<VectorXd> raw;
  auto add = [&](const char* name, VectorXd d) {
    shape_names.push_back(name);
    raw.push_back(std::move(d));
  };
  {  // stature: vertical stretch about the floor (y = 0), 4.2% (~7 cm). Vertical only: breadths
     // have their own bases, and in the edge inner product a vertical stretch is orthogonal to
     // the horizontal girth fields, so those keep their meaning after Gram–Schmidt.
    VectorXd d = VectorXd::Zero(3 * V);
    for (int i = 0; i < V; ++i) d[3 * i + 1] = 0.042 * m.v[i].y();
    add("stature", d);
  }
  const Vector3d X(1, 0, 0);
  auto along = [&](int j, double frac) { return std::make_pair(j, Vector3d(frac * (bone_end(j) - J[j]))); };
  add("leg_length", stretch({along(M::kHipL, 0.04), along(M::kKneeL, 0.04), along(M::kHipR, 0.04), along(M::kKneeR, 0.04)}));
  add("arm_length", stretch({along(M::kShoulderL, 0.045), along(M::kElbowL, 0.045), along(M::kShoulderR, 0.045), along(M::kElbowR, 0.045)}));
  add("torso_length", stretch({along(M::kPelvis, 0.06), along(M::kSpine1, 0.06), along(M::kSpine2, 0.06), along(M::kSpine3, 0.06)}));
  {  // shoulder width: each arm moves out by 0.6 cm, the upper chest widens with it, fading to
     // zero at the midline (so the two halves never cross) and below the chest
    VectorXd d = VectorXd::Zero(3 * V);
    const double xs = 0.5 * (J[M::kShoulderL].x() - J[M::kShoulderR].x());
    for (int i = 0; i < V; ++i) {
      const Vector3d& p = m.v[i];
      const int arm = p.x() >= 0 ? M::kShoulderL : M::kShoulderR;
      double a = 0, hn = wfull[i][M::kHead] + wfull[i][M::kNeck];
      for (int j = 0; j < M::kNumJoints; ++j)
        if (in_subtree(j, arm)) a += wfull[i][j];
      const double chest = smoothstep(0, xs, std::fabs(p.x())) * smoothstep(J[M::kSpine2].y(), J[M::kSpine3].y(), p.y());
      // The field is odd in x: it must vanish at the midline (the arm weights diffuse that far).
      const double f = (a + (1 - a) * (1 - hn) * chest) * smoothstep(0, 0.5 * xs, std::fabs(p.x()));
      d[3 * i] = (p.x() >= 0 ? 0.006 : -0.006) * f;
    }
    add("shoulder_width", d);
  }
  {  // hip width: pelvis-skinned vertices spread laterally, legs translated
    VectorXd d = stretch({{M::kPelvis, Vector3d::Zero()}});
    const double hx = std::fabs(J[M::kHipL].x());
    for (int i = 0; i < V; ++i) {
      double legw = 0;
      for (int j : {M::kHipL, M::kKneeL, M::kAnkleL, M::kToeL}) legw += wfull[i][j];
      double legwr = 0;
      for (int j : {M::kHipR, M::kKneeR, M::kAnkleR, M::kToeR}) legwr += wfull[i][j];
      const double torso = wfull[i][M::kPelvis] + wfull[i][M::kSpine1];
      const double fx = std::min(1.0, std::max(-1.0, m.v[i].x() / hx));
      d[3 * i] = 0.009 * (legw - legwr + torso * fx * (wfull[i][M::kPelvis] / std::max(1e-9, torso)));
    }
    add("hip_width", d);
  }
  add("torso_girth", radial({M::kPelvis, M::kSpine1, M::kSpine2, M::kSpine3}, 0.08, true));
  add("limb_girth", radial({M::kShoulderL, M::kElbowL, M::kShoulderR, M::kElbowR, M::kHipL, M::kKneeL, M::kHipR, M::kKneeR}, 0.08, false));
  add("head_size", scale_about({M::kHead}, M::kHead, 0.035));
  {
    VectorXd d = scale_about(hand_joints(0), M::kWristL, 0.04) + scale_about(hand_joints(1), M::kWristR, 0.04);
    add("hand_size", d);
  }
  add("foot_size", scale_about({M::kAnkleL, M::kToeL}, M::kAnkleL, 0.04) + scale_about({M::kAnkleR, M::kToeR}, M::kAnkleR, 0.04));
  add("neck_length", stretch({along(M::kNeck, 0.05)}));
  // sex (+1 female, −1 male; the rest mesh halfway): the breasts (half the rest mesh's original
  // chest field per unit), shoulders 2 cm narrower and hips 0.75 cm wider per unit (about half the
  // adult men–women differences in biacromial and hip breadth, through the raw shoulder and hip
  // fields above). The one basis left out of Gram–Schmidt: it is a correlated direction by
  // design (a man's broad shoulders and his flat chest go together), and the 12 others keep
  // exactly their meaning.
  add("sex", kSexChestPerUnit * bulge - (0.020 / 0.0115) * raw[4] + (0.0075 / 0.0125) * raw[5]);
  // Gram–Schmidt in the order above (stature first: each basis keeps what the earlier ones do
  // not explain), then each orthogonal direction rescaled so that one unit changes its own
  // named measurement (measure_shape) by as much as the raw 1-SD field did. The bases are
  // mutually orthogonal in shape_dot (edge-difference inner product) and φ ~ N(0, I) keeps each
  // measurement's SD.
  // Gram–Schmidt over the first K − 1 in order; sex (the last) is kept as built.
  const int K = int(raw.size());
  std::vector<int> order;
  for (int k = 0; k < K; ++k) order.push_back(k);
  VectorXd x0(3 * V);
  for (int i = 0; i < V; ++i) x0.segment<3>(3 * i) = m.v[i];
  std::vector<double> base(K);
  for (int k = 0; k < K; ++k) base[k] = measure_shape(k, x0);
  shape.assign(K, VectorXd());
  for (int n = 0; n < K; ++n) {
    const int k = order[n];
    VectorXd q = raw[k];
    for (int pass = 0; pass < 2 && k != K - 1; ++pass)  // twice: re-orthogonalisation against rounding
      for (int a = 0; a < n; ++a) {
        const VectorXd& e = shape[order[a]];
        q -= (shape_dot(e, q) / shape_dot(e, e)) * e;
      }
    const double want = measure_shape(k, x0 + raw[k]) - base[k];
    const double got = measure_shape(k, x0 + q) - base[k];
    const double sc = std::fabs(got) > 1e-9 * std::fabs(want) ? want / got : 1.0;
    shape[k] = sc * q;
    LOG("shape %-15s raw: %+.4f m on its measurement, orthogonalised: %+.4f m (scale %.3f), cos(raw, basis) %.3f\n",
        shape_names[k].c_str(), want, got, sc, shape_dot(raw[k], q) / std::sqrt(shape_dot(raw[k], raw[k]) * shape_dot(q, q)));
  }
}

double BodyBuilder::shape_dot(const VectorXd& d1, const VectorXd& d2) {
  if (tri_edges.empty()) {
    for (const auto& t : m.tri)
      for (int k = 0; k < 3; ++k) tri_edges.push_back({std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3])});
    std::sort(tri_edges.begin(), tri_edges.end());
    tri_edges.erase(std::unique(tri_edges.begin(), tri_edges.end()), tri_edges.end());
  }
  double s = 0;
  for (auto& e : tri_edges)
    s += (d1.segment<3>(3 * e.first) - d1.segment<3>(3 * e.second)).dot(d2.segment<3>(3 * e.first) - d2.segment<3>(3 * e.second));
  return s;
}

// The measurement each shape basis is named after (metres), on a full position vector X [3V]
// (joints through the regressor R_J, so shape moves them). Index k follows build_shape's order.
Vector3d BodyBuilder::joint_at(const VectorXd& x, int j) const {
  Vector3d c = Vector3d::Zero();
  for (auto& e : jset[j].w) c += e.second * x.segment<3>(3 * e.first);
  return c;
}

double BodyBuilder::measure_shape(int k, const VectorXd& x) const {
  auto P = [&](int i) { return Vector3d(x.segment<3>(3 * i)); };
  auto jd = [&](int a, int b) { return (joint_at(x, a) - joint_at(x, b)).norm(); };
  auto ring_r = [&](int j) {  // mean distance of a joint's ring vertices to the joint
    const Vector3d c = joint_at(x, j);
    double r = 0;
    for (auto& e : jset[j].w) r += (P(e.first) - c).norm();
    return r / double(jset[j].w.size());
  };
  switch (k) {
    case 0: {  // stature: head top above the lower heel vertex
      return P(head_top_v).y() - 0.5 * (P(heel_v[0][0]).y() + P(heel_v[1][0]).y());
    }
    case 1: return 0.5 * (jd(M::kHipL, M::kKneeL) + jd(M::kKneeL, M::kAnkleL) + jd(M::kHipR, M::kKneeR) + jd(M::kKneeR, M::kAnkleR));
    case 2: return 0.5 * (jd(M::kShoulderL, M::kElbowL) + jd(M::kElbowL, M::kWristL) + jd(M::kShoulderR, M::kElbowR) + jd(M::kElbowR, M::kWristR));
    case 3: return joint_at(x, M::kNeck).y() - joint_at(x, M::kPelvis).y();
    case 4: return jd(M::kShoulderL, M::kShoulderR);
    case 5: return jd(M::kHipL, M::kHipR);
    case 6: {
      const Vector3d c = joint_at(x, M::kSpine1);
      double r = 0;
      for (int i : girth_set) r += Eigen::Vector2d(P(i).x() - c.x(), P(i).z() - c.z()).norm();
      return r / double(girth_set.size());
    }
    case 7: return 0.25 * (ring_r(M::kKneeL) + ring_r(M::kKneeR) + ring_r(M::kElbowL) + ring_r(M::kElbowR));
    case 8: return P(head_top_v).y() - (lm_bary[152][0] * P(lm_tri[152][0]) + lm_bary[152][1] * P(lm_tri[152][1]) + lm_bary[152][2] * P(lm_tri[152][2])).y();
    case 9: return 0.5 * (jd(M::kWristL, M::hand_joint(M::kLeft, M::kMiddle, 3)) + jd(M::kWristR, M::hand_joint(M::kRight, M::kMiddle, 3)));
    case 10: return 0.5 * ((P(heel_v[0][0]) - P(toe_tip_v[0])).norm() + (P(heel_v[1][0]) - P(toe_tip_v[1])).norm());
    case 11: return joint_at(x, M::kHead).y() - joint_at(x, M::kNeck).y();
    case 12: return 0.5 * (P(chest_peak_v[0]).z() + P(chest_peak_v[1]).z()) - P(sternum_v).z();  // chest projection
    default: return 0;
  }
}

}  // namespace body
}  // namespace wt
