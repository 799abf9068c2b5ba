// weights_tool/body_face.cpp — build-body step 5: the MediaPipe canonical face registered onto
// the head (similarity ICP, each landmark snapped to a barycentric point of a head triangle), and
// the 18 expression bases placed from the registered landmarks.
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // false positives inside Eigen's products
#endif
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include <algorithm>

#include "body_builder.h"

namespace wt {
namespace body {

Status BodyBuilder::register_face(const wt::FaceModel& fm) {
  std::vector<Vector3d> c(468);
  for (int i = 0; i < 468; ++i) c[i] = 0.01 * Vector3d(fm.xyzuv[5 * i], fm.xyzuv[5 * i + 1], fm.xyzuv[5 * i + 2]);
  // Head vertices in front of the head joint.
  VSet head;
  for (int i = 0; i < V; ++i)
    if (m.v[i].y() > J[M::kNeck].y() + 0.02 && std::fabs(m.v[i].x()) < 0.1 && m.v[i].z() > J[M::kHead].z() - 0.02)
      head.push_back(i);
  int nose = head[0];
  for (int i : head)
    if (m.v[i].z() > m.v[nose].z()) nose = i;
  // Initial similarity: scale from face width (landmarks 234-454) vs the head's width at the
  // nose level; translation puts landmark 4 (nose tip) on the nose vertex.
  double hw = 0;
  for (int i : head)
    if (std::fabs(m.v[i].y() - m.v[nose].y()) < 0.01) hw = std::max(hw, std::fabs(m.v[i].x()));
  double s = 2 * hw / (c[454] - c[234]).norm();
  Matrix3d R = Matrix3d::Identity();
  Vector3d t = m.v[nose] - s * c[4];
  LOG("face init scale %.4f, nose vertex %d\n", s, nose);
  // ICP: closest head vertex for each landmark, Umeyama similarity, 30 iterations.
  for (int it = 0; it < 30; ++it) {
    MatrixXd src(3, 468), dst(3, 468);
    for (int i = 0; i < 468; ++i) {
      const Vector3d p = s * R * c[i] + t;
      int best = head[0];
      double bd = 1e9;
      for (int v : head) {
        const double dd = (m.v[v] - p).squaredNorm();
        if (dd < bd) { bd = dd; best = v; }
      }
      src.col(i) = c[i];
      dst.col(i) = m.v[best];
    }
    const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
    const double sc = std::cbrt(T.topLeftCorner<3, 3>().determinant());
    R = T.topLeftCorner<3, 3>() / sc;
    s = sc;
    t = T.topRightCorner<3, 1>();
  }
  LOG("face registered: scale %.5f\n", s);
  // Snap each landmark to its closest point on a head triangle.
  std::vector<char> is_head(V, 0);
  for (int v : head) is_head[v] = 1;
  std::vector<int> htri;
  for (int k = 0; k < int(m.tri.size()); ++k)
    if (is_head[m.tri[k][0]] && is_head[m.tri[k][1]] && is_head[m.tri[k][2]]) htri.push_back(k);
  lm_tri.resize(468);
  lm_bary.resize(468);
  lm_pos.resize(468);
  double err = 0;
  for (int i = 0; i < 468; ++i) {
    const Vector3d p = s * R * c[i] + t;
    double bd = 1e9;
    for (int k : htri) {
      const Vector3d a = m.v[m.tri[k][0]], b = m.v[m.tri[k][1]], cc = m.v[m.tri[k][2]];
      Vector3d bc = closest_bary(p, a, b, cc);
      const Vector3d q = bc[0] * a + bc[1] * b + bc[2] * cc;
      const double dd = (q - p).squaredNorm();
      if (dd < bd) {
        bd = dd;
        lm_tri[i] = m.tri[k];
        lm_bary[i] = bc;
        lm_pos[i] = q;
      }
    }
    err += std::sqrt(bd);
  }
  LOG("face landmarks: mean distance to the head surface %.2f mm\n", 1000 * err / 468);
  return Status::Ok();
}

Vector3d BodyBuilder::closest_bary(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  // Ericson, Real-Time Collision Detection 5.1.5.
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) { const double v = d1 / (d1 - d3); return {1 - v, v, 0}; }
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) { const double w = d2 / (d2 - d6); return {1 - w, 0, w}; }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double den = 1.0 / (va + vb + vc);
  const double v = vb * den, w = vc * den;
  return {1 - v - w, v, w};
}

// The jaw-open share of every face-region vertex (see build_expr); SLOT maps vertex -> index in
// expr_verts or -1.
std::vector<double> BodyBuilder::jaw_share(const std::vector<int>& slot, const Vector3d& hinge) const {
  const int F = int(expr_verts.size());
  std::vector<double> fixed(F, -1.0);
  auto pin = [&](int lm, double val) {  // the landmark's dominant triangle vertex
    int best = 0;
    for (int a = 1; a < 3; ++a)
      if (lm_bary[lm][a] > lm_bary[lm][best]) best = a;
    const int sl = slot[lm_tri[lm][best]];
    if (sl >= 0) fixed[sl] = val;
  };
  for (int f = 0; f < F; ++f) {
    const int i = expr_verts[f];
    bool rim = false;
    for (auto& e : m.adj[i])
      if (slot[e.first] < 0) rim = true;
    if (rim || m.v[i].z() < hinge.z() || m.v[i].y() > lm_pos[2].y()) fixed[f] = 0;  // rim, behind, above the nose base
  }
  for (int lm : {185, 40, 39, 37, 0, 267, 269, 270, 409, 1, 2, 98, 327, 50, 280, 205, 425}) pin(lm, 0.0);
  for (int lm : {146, 91, 181, 84, 17, 314, 405, 321, 375, 18, 200, 199, 175, 152, 148, 377}) pin(lm, 1.0);
  std::vector<int> idx(F, -1);
  int n = 0;
  for (int f = 0; f < F; ++f)
    if (fixed[f] < 0) idx[f] = n++;
  std::vector<Eigen::Triplet<double>> tr;
  VectorXd rhs = VectorXd::Zero(n);
  for (int f = 0; f < F; ++f) {
    if (idx[f] < 0) continue;
    const int i = expr_verts[f];
    double deg = 0;
    for (auto& e : m.adj[i]) {
      const int g = slot[e.first];
      if (g < 0) continue;
      deg += 1;
      if (idx[g] >= 0) tr.push_back({idx[f], idx[g], -1.0});
      else rhs[idx[f]] += fixed[g];
    }
    tr.push_back({idx[f], idx[f], deg});
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(tr.begin(), tr.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  const VectorXd x = solver.solve(rhs);
  std::vector<double> w(F);
  for (int f = 0; f < F; ++f) w[f] = idx[f] < 0 ? fixed[f] : std::min(1.0, std::max(0.0, x[idx[f]]));
  return w;
}

void BodyBuilder::build_expr() {
  // Face region: vertices with any head weight, above the neck joint.
  std::vector<int> slot(V, -1);
  for (int i = 0; i < V; ++i)
    if (wfull[i][M::kHead] > 0.0 && m.v[i].y() > J[M::kNeck].y()) {
      slot[i] = int(expr_verts.size());
      expr_verts.push_back(i);
    }
  const int F = int(expr_verts.size());
  auto L = [&](int k) { return lm_pos[k]; };
  auto bump = [&](const Vector3d& c, double r, const Vector3d& disp) {
    VectorXd d = VectorXd::Zero(3 * F);
    for (int f = 0; f < F; ++f) {
      const Vector3d& p = m.v[expr_verts[f]];
      const double g = std::exp(-(p - c).squaredNorm() / (2 * r * r));
      if (g > 1e-3 && p.z() > J[M::kHead].z()) d.segment<3>(3 * f) = g * disp;
    }
    return d;
  };
  auto add = [&](const char* name, VectorXd d) {
    expr_names.push_back(name);
    expr.push_back(std::move(d));
  };
  const Vector3d mouth_c = 0.5 * (L(13) + L(14));
  const double face_h = (L(10) - L(152)).norm();  // forehead-chin, ~0.18 m
  const double u = face_h / 0.18;                   // unit scale
  {  // jaw open: the lower face rotates about the jaw hinge (below the ears) by 0.35 rad, with
     // a per-vertex share w = the harmonic field over the face region (graph Laplacian, L w = 0)
     // that is 1 on the lower lip's outer contour and the chin, 0 on the upper lip's outer
     // contour, the nose, the cheekbones, everything behind the hinge and the region's rim.
     // The mesh has a mouth cavity joined to both lips, so the lips part along the mouth line
     // and the field fades smoothly into cheeks and neck.
    VectorXd d = VectorXd::Zero(3 * F);
    const Vector3d hinge(0, L(234).y() - 0.01 * u, 0.5 * (L(234).z() + L(454).z()));
    const double ang = 0.35;
    const Matrix3d Rx = Eigen::AngleAxisd(ang, Vector3d(1, 0, 0)).toRotationMatrix();
    const std::vector<double> w = jaw_share(slot, hinge);
    for (int f = 0; f < F; ++f) {
      const Vector3d& p = m.v[expr_verts[f]];
      d.segment<3>(3 * f) = w[f] * (Rx * (p - hinge) + hinge - p);
    }
    add("jaw_open", d);
  }
  const Vector3d up(0, 1, 0), back(0, 0, -1);
  const Vector3d lat_l(1, 0, 0), lat_r(-1, 0, 0);
  add("smile_l", bump(L(291), 0.012 * u, u * (0.006 * up + 0.003 * lat_l + 0.002 * back)));
  add("smile_r", bump(L(61), 0.012 * u, u * (0.006 * up + 0.003 * lat_r + 0.002 * back)));
  add("frown_l", bump(L(291), 0.012 * u, u * (-0.005 * up)));
  add("frown_r", bump(L(61), 0.012 * u, u * (-0.005 * up)));
  add("stretch_l", bump(L(291), 0.012 * u, u * 0.006 * lat_l));
  add("stretch_r", bump(L(61), 0.012 * u, u * 0.006 * lat_r));
  {  // pucker: lips toward the mouth centre and forward
    VectorXd d = VectorXd::Zero(3 * F);
    const double r = 0.016 * u;
    for (int f = 0; f < F; ++f) {
      const Vector3d& p = m.v[expr_verts[f]];
      const double g = std::exp(-(p - mouth_c).squaredNorm() / (2 * r * r));
      if (g > 1e-3 && p.z() > J[M::kHead].z())
        d.segment<3>(3 * f) = g * Vector3d(-0.35 * (p.x() - mouth_c.x()), 0, 0.006 * u);
    }
    add("pucker", d);
  }
  add("upper_lip_raise", bump(L(0), 0.009 * u, u * 0.004 * up));
  add("lower_lip_depress", bump(L(17), 0.009 * u, u * -0.004 * up));
  const Vector3d brow_l = 0.5 * (L(282) + L(334)), brow_r = 0.5 * (L(52) + L(105));
  add("brow_up_l", bump(brow_l, 0.016 * u, u * 0.007 * up));
  add("brow_up_r", bump(brow_r, 0.016 * u, u * 0.007 * up));
  add("brow_down_l", bump(brow_l, 0.014 * u, u * (-0.005 * up + 0.002 * lat_r)));
  add("brow_down_r", bump(brow_r, 0.014 * u, u * (-0.005 * up + 0.002 * lat_l)));
  for (int s = 0; s < 2; ++s) {  // eye closed: the upper lid comes down to the lid line
    const int a = s == 0 ? 263 : 33, b = s == 0 ? 362 : 133, top = s == 0 ? 386 : 159, bot = s == 0 ? 374 : 145;
    const Vector3d c = 0.25 * (L(a) + L(b) + L(top) + L(bot));
    const double ew = (L(a) - L(b)).norm();
    const double open = L(top).y() - L(bot).y();
    VectorXd d = VectorXd::Zero(3 * F);
    for (int f = 0; f < F; ++f) {
      const Vector3d& p = m.v[expr_verts[f]];
      if (p.z() < J[M::kHead].z()) continue;
      const double rx = (p.x() - c.x()) / (0.6 * ew);
      const double ry = (p.y() - c.y()) / (1.6 * std::max(open, 0.004 * u));
      const double g = std::exp(-2 * rx * rx) * (p.y() > c.y() - 0.1 * open ? std::exp(-0.5 * ry * ry) : 0);
      const double dy = -(p.y() - (c.y() - 0.35 * open));
      if (g > 1e-3 && dy < 0) d.segment<3>(3 * f) = g * Vector3d(0, std::max(dy, -1.2 * open), 0);
    }
    add(s == 0 ? "eye_close_l" : "eye_close_r", d);
  }
  const Vector3d hc = J[M::kHead];
  add("cheek_puff_l", bump(L(425), 0.02 * u, u * 0.005 * Vector3d(L(425) - hc).normalized()));
  add("cheek_puff_r", bump(L(205), 0.02 * u, u * 0.005 * Vector3d(L(205) - hc).normalized()));
}

}  // namespace body
}  // namespace wt
