// io/obj_writer.cpp — see obj_writer.h.
#include "io/obj_writer.h"

#include <cmath>

#include "io/file.h"
#include "io/text.h"

namespace mtc {
namespace io {

Status write_obj(const std::string& path, const SkinnedMeshDesc& mesh, const float* positions, const ObjOptions& opt) {
  MTC_TRY(mesh.validate(path, 1 << 16));
  const size_t V = size_t(mesh.vertex_count());
  const float* P = positions ? positions : mesh.positions.data();
  for (size_t i = 0; i < 3 * V; ++i)
    if (!std::isfinite(P[i])) return Status::Errorf("%s: vertex %zu is NaN or Inf", path.c_str(), i / 3);
  const float sy = opt.camera_to_yup ? -1.f : 1.f;
  std::string s;
  s.reserve(V * 80 + mesh.triangles.size() * 12 + 256);
  s.append("# mtc mesh: ");
  append_int(&s, (long long)V);
  s.append(" vertices, ");
  append_int(&s, (long long)(mesh.triangles.size() / 3));
  s.append(" triangles\n");
  std::string mtl_file;
  if (!opt.material.empty()) {
    const size_t slash = path.rfind('/');
    const std::string dir = slash == std::string::npos ? "" : path.substr(0, slash + 1);
    std::string base = path.substr(slash == std::string::npos ? 0 : slash + 1);
    if (base.size() > 4 && base.compare(base.size() - 4, 4, ".obj") == 0) base.resize(base.size() - 4);
    mtl_file = base + ".mtl";
    s.append("mtllib " + mtl_file + "\nusemtl " + opt.material + "\n");
    std::string m = "newmtl " + opt.material + "\nKa 0 0 0\nKd 0.8 0.8 0.8\nKs 0 0 0\nd 1\nillum 1\n";
    if (!opt.texture.empty()) m += "map_Kd " + opt.texture + "\n";
    MTC_TRY(write_file_atomic(dir + mtl_file, m.data(), m.size()));
  }
  for (size_t v = 0; v < V; ++v) {
    s.append("v ");
    append_fixed(&s, P[3 * v], 6);
    s.push_back(' ');
    append_fixed(&s, sy * P[3 * v + 1], 6);
    s.push_back(' ');
    append_fixed(&s, sy * P[3 * v + 2], 6);
    s.push_back('\n');
  }
  const bool uv = !mesh.uvs.empty(), nrm = !mesh.normals.empty();
  if (uv)
    for (size_t v = 0; v < V; ++v) {
      s.append("vt ");
      append_fixed(&s, mesh.uvs[2 * v], 6);
      s.push_back(' ');
      append_fixed(&s, 1.0 - double(mesh.uvs[2 * v + 1]), 6);
      s.push_back('\n');
    }
  if (nrm)
    for (size_t v = 0; v < V; ++v) {
      const float* n = &mesh.normals[3 * v];
      double l = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
      if (!(l > 0)) l = 1;
      s.append("vn ");
      append_fixed(&s, n[0] / l, 6);
      s.push_back(' ');
      append_fixed(&s, sy * n[1] / l, 6);
      s.push_back(' ');
      append_fixed(&s, sy * n[2] / l, 6);
      s.push_back('\n');
    }
  for (size_t t = 0; t + 2 < mesh.triangles.size(); t += 3) {
    s.push_back('f');
    for (int k = 0; k < 3; ++k) {
      const long long i = (long long)mesh.triangles[t + size_t(k)] + 1;
      s.push_back(' ');
      append_int(&s, i);
      if (uv || nrm) {
        s.push_back('/');
        if (uv) append_int(&s, i);
        if (nrm) {
          s.push_back('/');
          append_int(&s, i);
        }
      }
    }
    s.push_back('\n');
  }
  return write_file_atomic(path, s.data(), s.size());
}

}  // namespace io
}  // namespace mtc
