// capture/export_mesh.cpp — the mesh of the outputs (ExportMesh, capture/outputs.h): the body
// model's skinned mesh, or the skeleton model's proxy of one octahedron per bone, posed for the
// OBJ and overlay outputs and in the rest pose for the glTF.
#include <cmath>
#include <map>
#include <utility>

#include "capture/outputs.h"

namespace mtc {
namespace capture {
Status ExportMesh::init(const Capture& cap) {
  cap_ = &cap;
  body_ = cap.body_model();
  if (body_) return ev_.init(body_);
  // the skeleton's rest joints (θ = 0, t = 0: camera axes, pelvis at 0) carry the proxy mesh
  double psi[fit::kMaxParams] = {};
  rest_joints_.assign(kJoints * 3, 0.0);
  skel_src_.joints(psi, rest_joints_.data());
  build_proxy_();
  return Status::Ok();
}

void ExportMesh::build_proxy_() {
  // Skeleton model only. Per bone (parent p -> joint j) an octahedron, tips at both joints, a
  // square ring at 20 % of the bone of radius 12 % of its length (4 mm .. 4 cm), skinned to p;
  // the head one more above the neck->head bone. UV u = bone / bones, v along the bone.
  proxy_rest_.clear();
  proxy_joint_.clear();
  proxy_tris_.clear();
  proxy_uv_.clear();
  const int bones = kJoints;
  int b = 0;
  auto add_bone = [&](const double* a, const double* c, int joint) {
    double d[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (len < 1e-6) return;
    for (double& v : d) v /= len;
    double h[3] = {1, 0, 0};
    if (std::fabs(d[0]) > 0.8) h[0] = 0, h[1] = 1;
    double u[3] = {d[1] * h[2] - d[2] * h[1], d[2] * h[0] - d[0] * h[2], d[0] * h[1] - d[1] * h[0]};
    const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (double& v : u) v /= un;
    const double w[3] = {d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]};
    double r = 0.12 * len;
    r = r < 0.004 ? 0.004 : (r > 0.04 ? 0.04 : r);
    const int32_t v0 = int32_t(proxy_rest_.size() / 3);
    const float tu = (b + 0.5f) / float(bones);
    auto vert = [&](double x, double y, double z, float tv) {
      proxy_rest_.push_back(x);
      proxy_rest_.push_back(y);
      proxy_rest_.push_back(z);
      proxy_uv_.push_back(tu);
      proxy_uv_.push_back(tv);
      proxy_joint_.push_back(joint);
    };
    vert(a[0], a[1], a[2], 0.f);
    const double s = 0.2 * len;
    for (int k = 0; k < 4; ++k) {
      const double cs = k == 0 ? 1 : (k == 2 ? -1 : 0), sn = k == 1 ? 1 : (k == 3 ? -1 : 0);
      vert(a[0] + s * d[0] + r * (cs * u[0] + sn * w[0]), a[1] + s * d[1] + r * (cs * u[1] + sn * w[1]),
           a[2] + s * d[2] + r * (cs * u[2] + sn * w[2]), 0.2f);
    }
    vert(c[0], c[1], c[2], 1.f);
    for (int k = 0; k < 4; ++k) {
      const int32_t r0 = v0 + 1 + k, r1 = v0 + 1 + (k + 1) % 4;
      const int32_t t[6] = {v0, r1, r0, v0 + 5, r0, r1};
      proxy_tris_.insert(proxy_tris_.end(), t, t + 6);
    }
    ++b;
  };
  for (int j = 1; j < kJoints; ++j) add_bone(&rest_joints_[3 * kJointParents[j]], &rest_joints_[3 * j], kJointParents[j]);
  const double* n = &rest_joints_[3 * 12];
  const double* h = &rest_joints_[3 * 15];
  const double d[3] = {h[0] - n[0], h[1] - n[1], h[2] - n[2]};
  const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  const double top[3] = {h[0] + 0.2 * d[0] / len, h[1] + 0.2 * d[1] / len, h[2] + 0.2 * d[2] / len};
  add_bone(h, top, 15);
}

int ExportMesh::vertex_count() const { return body_ ? body_->num_vertices() : int(proxy_rest_.size() / 3); }
const int32_t* ExportMesh::triangles() const { return body_ ? body_->triangles() : proxy_tris_.data(); }
int ExportMesh::triangle_count() const { return body_ ? body_->num_triangles() : int(proxy_tris_.size() / 3); }

void ExportMesh::pose(const FrameResult& r, double* out) {
  if (body_) {  // LBS of the body model (model/body_model.h)
    for (int j = 0; j < kJoints; ++j)
      for (int a = 0; a < 3; ++a) params_.theta[j][a] = r.theta[j][a];
    for (int k = 0; k < r.num_shape; ++k) params_.phi[k] = r.phi[k];
    for (int k = 0; k < r.num_expr; ++k) params_.sigma[k] = r.sigma[k];
    for (int a = 0; a < 3; ++a) params_.t[a] = r.t[a];
    ev_.vertices(params_, out, nullptr, 0, nullptr);
    return;
  }
  // proxy: one influence, X = Rg_j C (x − J_j) + T_j with x − J_j the rest offset in camera
  // axes and C = diag(1, −1, −1) taking it to model axes (model/body_model.h).
  const int V = int(proxy_rest_.size() / 3);
  for (int v = 0; v < V; ++v) {
    const int j = proxy_joint_[v];
    const double* J = &rest_joints_[3 * j];
    const double o[3] = {proxy_rest_[3 * v] - J[0], -(proxy_rest_[3 * v + 1] - J[1]), -(proxy_rest_[3 * v + 2] - J[2])};
    const double* R = r.rot_global[j];
    for (int c = 0; c < 3; ++c)
      out[3 * v + c] = R[3 * c] * o[0] + R[3 * c + 1] * o[1] + R[3 * c + 2] * o[2] + r.joints3d[j][c];
  }
}

Status ExportMesh::export_rest(const double* phi, io::SkeletonDesc* skel, io::SkinnedMeshDesc* mesh) {
  const fit::Layout& L = cap_->layout();
  FrameResult* r = new FrameResult;  // rest pose: θ = 0, t = 0, shape PHI
  r->num_shape = L.num_shape;
  for (int k = 0; k < L.num_shape; ++k) r->phi[k] = phi ? phi[k] : 0;
  r->num_expr = L.num_expr;
  std::vector<double> joints(kJoints * 3);
  if (body_) {
    model::Params p;
    for (int k = 0; k < L.num_shape; ++k) p.phi[k] = r->phi[k];
    ev_.joints(p, joints.data(), nullptr);
  } else {
    double psi[fit::kMaxParams] = {};
    for (int k = 0; k < L.num_shape; ++k) psi[L.col_phi(k)] = r->phi[k];
    skel_src_.joints(psi, joints.data());
  }
  skel->names.assign(kJointNames, kJointNames + kJoints);
  skel->parents.assign(kJointParents, kJointParents + kJoints);
  skel->offsets.assign(kJoints * 3, 0.f);
  for (int j = 1; j < kJoints; ++j)
    for (int c = 0; c < 3; ++c)
      skel->offsets[3 * j + c] = float(joints[3 * j + c] - joints[3 * kJointParents[j] + c]);
  for (int j = 0; j < kJoints; ++j) {
    for (int c = 0; c < 3; ++c) r->joints3d[j][c] = joints[3 * j + c];
    r->rot_global[j][0] = 1, r->rot_global[j][4] = -1, r->rot_global[j][8] = -1;  // Rg = C
  }
  std::vector<double> rest(size_t(vertex_count()) * 3);
  pose(*r, rest.data());
  delete r;
  *mesh = io::SkinnedMeshDesc();
  exp_src_.clear();
  if (!body_) {
    const int V = int(proxy_rest_.size() / 3);
    for (int v = 0; v < V; ++v) {
      for (int c = 0; c < 3; ++c) mesh->positions.push_back(float(rest[3 * v + c]));
      mesh->uvs.push_back(proxy_uv_[2 * v]);
      mesh->uvs.push_back(proxy_uv_[2 * v + 1]);
      for (int k = 0; k < 4; ++k) mesh->joints.push_back(uint16_t(k == 0 ? proxy_joint_[v] : 0));
      for (int k = 0; k < 4; ++k) mesh->weights.push_back(k == 0 ? 1.f : 0.f);
      exp_src_.push_back(v);
    }
    mesh->triangles.assign(proxy_tris_.begin(), proxy_tris_.end());
    return Status::Ok();
  }
  // body model: split vertices so each (vertex, uv) pair is one glTF/OBJ vertex
  const model::BodyModel& body = *body_;
  const int T = body.num_triangles();
  const int32_t* tri = body.triangles();
  const int32_t* tuv = body.triangle_uvs();
  const float* uv = body.uvs();
  std::map<std::pair<int, int>, uint32_t> id;
  for (int t = 0; t < T; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = tri[3 * t + k], u = tuv[3 * t + k];
      auto it = id.find({v, u});
      if (it == id.end()) {
        it = id.emplace(std::make_pair(v, u), uint32_t(exp_src_.size())).first;
        exp_src_.push_back(v);
        for (int c = 0; c < 3; ++c) mesh->positions.push_back(float(rest[3 * v + c]));
        mesh->uvs.push_back(uv[2 * u]);
        mesh->uvs.push_back(1.f - uv[2 * u + 1]);  // model: v up (OBJ); io: v down
        for (int i = 0; i < 4; ++i) {
          mesh->joints.push_back(uint16_t(body.skin_joints()[4 * v + i]));
          mesh->weights.push_back(body.skin_weights()[4 * v + i]);
        }
      }
      mesh->triangles.push_back(it->second);
    }
  }
  // expression bases as morph targets (camera axes: (x, y, z) -> (x, −y, −z))
  const int E = std::min(cap_->options().morph_targets, body.num_expr());
  const int F = body.num_expr_vertices();
  std::vector<int> slot(size_t(body.num_vertices()), -1);
  for (int i = 0; i < F; ++i) slot[size_t(body.expr_vertices()[i])] = i;
  for (int e = 0; e < E; ++e) {
    mesh->morph_names.push_back(body.expr_name(e));
    std::vector<float> d(exp_src_.size() * 3, 0.f);
    for (size_t i = 0; i < exp_src_.size(); ++i) {
      const int s = slot[size_t(exp_src_[i])];
      if (s < 0) continue;
      const float* b = body.expr_basis() + (size_t(e) * F + size_t(s)) * 3;
      d[3 * i] = b[0], d[3 * i + 1] = -b[1], d[3 * i + 2] = -b[2];
    }
    mesh->morph_deltas.push_back(std::move(d));
  }
  return Status::Ok();
}

}  // namespace capture
}  // namespace mtc
