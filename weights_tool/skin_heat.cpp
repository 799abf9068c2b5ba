// weights_tool/skin_heat.cpp — bone-heat skinning weights (see skin_heat.h for the equation).
#include "skin_heat.h"

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include <algorithm>
#include <cmath>

using Eigen::Vector3d;

namespace wt {
namespace {

// ------------------------------------------------------------- triangle BVH for segment tests
struct Bvh {
  struct Node {
    Vector3d lo, hi;
    int left = -1, right = -1, first = 0, count = 0;  // leaf when count > 0
  };
  const std::vector<Vector3d>* v = nullptr;
  const std::vector<std::array<int, 3>>* t = nullptr;
  std::vector<int> order;
  std::vector<Node> nodes;
  std::vector<Vector3d> cen;

  void build(const std::vector<Vector3d>& verts, const std::vector<std::array<int, 3>>& tris) {
    v = &verts;
    t = &tris;
    order.resize(tris.size());
    cen.resize(tris.size());
    for (size_t i = 0; i < tris.size(); ++i) {
      order[i] = int(i);
      cen[i] = (verts[tris[i][0]] + verts[tris[i][1]] + verts[tris[i][2]]) / 3.0;
    }
    nodes.reserve(2 * tris.size());
    build_(0, int(tris.size()));
  }
  int build_(int first, int count) {
    Node n;
    n.lo = Vector3d::Constant(1e30);
    n.hi = Vector3d::Constant(-1e30);
    for (int k = first; k < first + count; ++k)
      for (int c = 0; c < 3; ++c) {
        n.lo = n.lo.cwiseMin((*v)[(*t)[order[k]][c]]);
        n.hi = n.hi.cwiseMax((*v)[(*t)[order[k]][c]]);
      }
    const int id = int(nodes.size());
    nodes.push_back(n);
    if (count <= 4) {
      nodes[id].first = first;
      nodes[id].count = count;
      return id;
    }
    int axis = 0;
    const Vector3d ext = n.hi - n.lo;
    if (ext.y() > ext[axis]) axis = 1;
    if (ext.z() > ext[axis]) axis = 2;
    const int mid = first + count / 2;
    // Median split by centroid; ties broken by triangle index so the tree is deterministic.
    std::nth_element(order.begin() + first, order.begin() + mid, order.begin() + first + count, [&](int a, int b) {
      return cen[a][axis] < cen[b][axis] || (cen[a][axis] == cen[b][axis] && a < b);
    });
    const int l = build_(first, mid - first);
    const int r = build_(mid, first + count - mid);
    nodes[id].left = l;
    nodes[id].right = r;
    return id;
  }
  static bool seg_box(const Vector3d& p, const Vector3d& d, const Vector3d& lo, const Vector3d& hi) {
    double t0 = 0, t1 = 1;
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(d[a]) < 1e-15) {
        if (p[a] < lo[a] || p[a] > hi[a]) return false;
        continue;
      }
      double u = (lo[a] - p[a]) / d[a], w = (hi[a] - p[a]) / d[a];
      if (u > w) std::swap(u, w);
      t0 = std::max(t0, u);
      t1 = std::min(t1, w);
      if (t0 > t1) return false;
    }
    return true;
  }
  // Does the segment p + s d, s in (0, 1), cross a triangle that does not touch vertex SKIP?
  bool blocked(const Vector3d& p, const Vector3d& d, int skip) const {
    int stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const Node& n = nodes[stack[--sp]];
      if (!seg_box(p, d, n.lo, n.hi)) continue;
      if (n.count > 0) {
        for (int k = n.first; k < n.first + n.count; ++k) {
          const auto& tr = (*t)[order[k]];
          if (tr[0] == skip || tr[1] == skip || tr[2] == skip) continue;
          if (seg_tri(p, d, (*v)[tr[0]], (*v)[tr[1]], (*v)[tr[2]])) return true;
        }
      } else {
        stack[sp++] = n.left;
        stack[sp++] = n.right;
      }
    }
    return false;
  }
  static bool seg_tri(const Vector3d& p, const Vector3d& d, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
    // Möller–Trumbore, hit parameter s in (1e-6, 1).
    const Vector3d e1 = b - a, e2 = c - a;
    const Vector3d h = d.cross(e2);
    const double det = e1.dot(h);
    if (std::fabs(det) < 1e-18) return false;
    const double f = 1.0 / det;
    const Vector3d q = p - a;
    const double u = f * q.dot(h);
    if (u < 0 || u > 1) return false;
    const Vector3d r = q.cross(e1);
    const double w = f * d.dot(r);
    if (w < 0 || u + w > 1) return false;
    const double s = f * e2.dot(r);
    return s > 1e-6 && s < 1.0;
  }
};

Vector3d closest_on_segment(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
  const Vector3d ab = b - a;
  const double L2 = ab.squaredNorm();
  double s = L2 > 1e-18 ? (p - a).dot(ab) / L2 : 0;
  s = std::min(1.0, std::max(0.0, s));
  return a + s * ab;
}

}  // namespace

mtc::Status bone_heat_weights(const std::vector<Vector3d>& verts, const std::vector<std::array<int, 3>>& tris,
                              const std::vector<HeatBone>& bones, int num_joints,
                              const std::function<bool(int, int)>& allowed, std::vector<std::vector<double>>* W,
                              HeatStats* stats) {
  const int V = int(verts.size());
  *stats = HeatStats();
  stats->no_visible_by_joint.assign(num_joints, 0);
  Bvh bvh;
  bvh.build(verts, tris);
  // 1. Nearest visible allowed bone per vertex -> p (per joint) and H.
  std::vector<double> H(V, 0.0);
  std::vector<std::vector<std::pair<int, double>>> P(V);  // (joint, share)
  std::vector<std::pair<double, int>> cand;
  for (int i = 0; i < V; ++i) {
    cand.clear();
    for (int b = 0; b < int(bones.size()); ++b)
      if (allowed(i, bones[b].joint))
        cand.push_back({(closest_on_segment(verts[i], bones[b].a, bones[b].b) - verts[i]).norm(), b});
    if (cand.empty()) return mtc::Status::Errorf("bone heat: vertex %d may not be bound to any bone", i);
    std::sort(cand.begin(), cand.end());
    double best = -1;
    std::vector<int> hits;
    for (auto& c : cand) {
      if (best >= 0 && c.first > best * 1.0001 + 1e-9) break;
      const Vector3d q = closest_on_segment(verts[i], bones[c.second].a, bones[c.second].b);
      if (!bvh.blocked(verts[i], q - verts[i], i)) {
        if (best < 0) best = c.first;
        hits.push_back(bones[c.second].joint);
      }
    }
    if (hits.empty()) {  // nothing visible (a fold): the nearest allowed bone
      ++stats->no_visible;
      ++stats->no_visible_by_joint[bones[cand[0].second].joint];
      best = cand[0].first;
      hits.push_back(bones[cand[0].second].joint);
    }
    std::sort(hits.begin(), hits.end());
    hits.erase(std::unique(hits.begin(), hits.end()), hits.end());
    const double d = std::max(best, 1e-3);
    H[i] = 1.0 / (d * d);  // c = 1
    for (int j : hits) P[i].push_back({j, 1.0 / double(hits.size())});
  }
  // 2. Cotangent stiffness L and lumped mass M.
  std::vector<double> mass(V, 0.0);
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(tris.size() * 12);
  std::vector<double> diag(V, 0.0);
  // Accumulate per-edge weights first so clamping applies to the summed cotangent.
  std::vector<std::vector<std::pair<int, double>>> ew(V);
  auto add_edge = [&](int a, int b, double w) {
    if (a > b) std::swap(a, b);
    for (auto& e : ew[a])
      if (e.first == b) { e.second += w; return; }
    ew[a].push_back({b, w});
  };
  for (const auto& t : tris) {
    const Vector3d& a = verts[t[0]];
    const Vector3d& b = verts[t[1]];
    const Vector3d& c = verts[t[2]];
    const double area = 0.5 * (b - a).cross(c - a).norm();
    for (int k = 0; k < 3; ++k) mass[t[k]] += area / 3.0;
    for (int k = 0; k < 3; ++k) {  // the corner k is opposite the edge (k+1, k+2)
      const Vector3d& o = verts[t[k]];
      const Vector3d u = verts[t[(k + 1) % 3]] - o, w = verts[t[(k + 2) % 3]] - o;
      const double cr = u.cross(w).norm();
      const double cot = cr > 1e-18 ? u.dot(w) / cr : 0.0;
      add_edge(t[(k + 1) % 3], t[(k + 2) % 3], 0.5 * cot);
    }
  }
  for (int a = 0; a < V; ++a) {
    for (auto& e : ew[a]) {
      double w = e.second;
      if (w <= 0) {
        ++stats->nonpositive_cot;
        w = 1e-6;  // keep the graph connected, no negative off-diagonals
      }
      trip.push_back({a, e.first, -w});
      trip.push_back({e.first, a, -w});
      diag[a] += w;
      diag[e.first] += w;
    }
  }
  for (int i = 0; i < V; ++i) trip.push_back({i, i, diag[i] + mass[i] * H[i] + 1e-12});
  Eigen::SparseMatrix<double> A(V, V);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  solver.compute(A);
  if (solver.info() != Eigen::Success) return mtc::Status::Error("bone heat: factorisation of L + MH failed");
  // 3. One solve per joint that is anyone's nearest bone.
  W->assign(V, std::vector<double>(num_joints, 0.0));
  Eigen::VectorXd rhs(V), x(V);
  for (int j = 0; j < num_joints; ++j) {
    rhs.setZero();
    bool any = false;
    for (int i = 0; i < V; ++i)
      for (auto& e : P[i])
        if (e.first == j) { rhs[i] = mass[i] * H[i] * e.second; any = true; }
    if (!any) continue;
    x = solver.solve(rhs);
    for (int i = 0; i < V; ++i) (*W)[i][j] = std::max(0.0, x[i]);
  }
  // 4. Restrictions, renormalisation.
  for (int i = 0; i < V; ++i) {
    double tot = 0;
    for (int j = 0; j < num_joints; ++j) {
      if (!allowed(i, j)) (*W)[i][j] = 0;
      tot += (*W)[i][j];
    }
    if (tot <= 1e-12) {  // fully cut off: its own nearest bone
      for (auto& e : P[i]) (*W)[i][e.first] = e.second;
      continue;
    }
    for (double& w : (*W)[i]) w /= tot;
  }
  return mtc::Status::Ok();
}

}  // namespace wt
