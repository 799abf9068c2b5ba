// weights_tool/body_mesh.cpp — build-body step 1: the MakeHuman base mesh (quads split into
// triangles (a,b,c)+(a,c,d), per-corner UVs kept, edge adjacency with lengths), and the
// vertex-set geometry the skeleton and shape steps measure with (body_builder.h).
#include <algorithm>
#include <cstring>
#include <map>

#include "body_builder.h"

namespace wt {
namespace body {

bool g_verbose = false;

Vector3d centroid(const Mesh& m, const VSet& s) {
  Vector3d c = Vector3d::Zero();
  for (int i : s) c += m.v[i];
  return s.empty() ? c : Vector3d(c / double(s.size()));
}

WSet uniform(const VSet& s) {
  WSet r;
  for (int i : s) r.w.push_back({i, 1.0 / double(s.size())});
  return r;
}

WSet torso_slab(const Mesh& m, double y, double h, double xlo, double xhi, double back_blend) {
  // The slab's four extreme vertices (min/max x, min/max z): their mean is the centre of the
  // slab's bounding box, insensitive to uneven vertex density; BACK_BLEND moves weight from the
  // front vertex to the back one (the spine lies dorsally).
  int e[4] = {-1, -1, -1, -1};  // xmin, xmax, zmin (back), zmax (front)
  for (int i = 0; i < int(m.v.size()); ++i) {
    const Vector3d& p = m.v[i];
    if (std::fabs(p.y() - y) >= h || p.x() <= xlo || p.x() >= xhi) continue;
    if (e[0] < 0 || p.x() < m.v[e[0]].x()) e[0] = i;
    if (e[1] < 0 || p.x() > m.v[e[1]].x()) e[1] = i;
  }
  if (e[0] < 0) return WSet();
  // Front/back extremes within a strip around the slab's mid x (so they lie on its mid line).
  const double xc = 0.5 * (m.v[e[0]].x() + m.v[e[1]].x());
  for (int i = 0; i < int(m.v.size()); ++i) {
    const Vector3d& p = m.v[i];
    if (std::fabs(p.y() - y) >= h || std::fabs(p.x() - xc) > 0.012) continue;
    if (e[2] < 0 || p.z() < m.v[e[2]].z()) e[2] = i;
    if (e[3] < 0 || p.z() > m.v[e[3]].z()) e[3] = i;
  }
  if (e[2] < 0) return WSet();
  WSet r;
  std::map<int, double> acc;
  acc[e[0]] += 0.25;
  acc[e[1]] += 0.25;
  acc[e[2]] += 0.25 + 0.25 * back_blend;
  acc[e[3]] += 0.25 - 0.25 * back_blend;
  for (auto& q : acc)
    if (q.second > 0) r.w.push_back(q);
  return r;
}

Vector3d principal_axis(const Mesh& m, const VSet& s, Vector3d* mean) {
  *mean = centroid(m, s);
  Matrix3d C = Matrix3d::Zero();
  for (int i : s) C += (m.v[i] - *mean) * (m.v[i] - *mean).transpose();
  Eigen::SelfAdjointEigenSolver<Matrix3d> es(C);
  return es.eigenvectors().col(2);
}

Status BodyBuilder::load_mesh(const std::string& zae) {
  std::vector<uint8_t> z, dae;
  MTC_TRY(wt::read_file_bytes(zae, &z));
  MTC_TRY(wt::zip_extract(z, zae, "human.dae", &dae));
  wt::ColladaMesh cm;
  MTC_TRY(wt::collada_read_mesh(std::string(dae.begin(), dae.end()), zae + ":human.dae", "human-baseMesh", &cm));
  V = int(cm.positions.size() / 3);
  if (V != 13380) return Status::Errorf("%s: base mesh has %d vertices, expected 13380 (MakeHuman hm08)", zae.c_str(), V);
  m.v.resize(V);
  for (int i = 0; i < V; ++i) m.v[i] = Vector3d(cm.positions[3 * i], cm.positions[3 * i + 1], cm.positions[3 * i + 2]);
  m.uv = cm.uvs;
  size_t c = 0;
  for (int32_t n : cm.face_vcount) {
    for (int k = 1; k + 1 < n; ++k) {
      m.tri.push_back({cm.corner_vertex[c], cm.corner_vertex[c + k], cm.corner_vertex[c + k + 1]});
      m.tri_uv.push_back({cm.corner_uv[c], cm.corner_uv[c + k], cm.corner_uv[c + k + 1]});
    }
    c += size_t(n);
  }
  m.adj.assign(V, {});
  std::vector<std::vector<int>> seen(V);
  c = 0;
  for (int32_t n : cm.face_vcount) {
    for (int k = 0; k < n; ++k) {
      const int a = cm.corner_vertex[c + k], b = cm.corner_vertex[c + (k + 1) % n];
      const int lo = std::min(a, b), hi = std::max(a, b);
      if (std::find(seen[lo].begin(), seen[lo].end(), hi) != seen[lo].end()) continue;
      seen[lo].push_back(hi);
      const double d = (m.v[a] - m.v[b]).norm();
      m.adj[a].push_back({b, d});
      m.adj[b].push_back({a, d});
    }
    c += size_t(n);
  }
  for (auto& a : m.adj) std::sort(a.begin(), a.end());
  H = 0;
  for (auto& p : m.v) H = std::max(H, p.y());
  LOG("mesh: %d vertices, %zu triangles, %zu uvs, H=%.4f\n", V, m.tri.size(), m.uv.size() / 2, H);
  return Status::Ok();
}

}  // namespace body
}  // namespace wt
