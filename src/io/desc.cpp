// io/desc.cpp — validation and rotation helpers for io/desc.h.
#include "io/desc.h"

#include <cmath>
#include <set>

namespace mtc {
namespace io {

Status SkeletonDesc::validate(const std::string& label) const {
  const size_t J = names.size();
  if (J == 0) return Status::Error(label + ": skeleton has no joints");
  if (parents.size() != J || offsets.size() != 3 * J)
    return Status::Errorf("%s: skeleton has %zu names, %zu parents, %zu offset values (expected %zu, %zu)", label.c_str(),
                          J, parents.size(), offsets.size(), J, 3 * J);
  if (parents[0] != -1) return Status::Error(label + ": joint 0 ('" + names[0] + "') must be the root (parent -1)");
  std::set<std::string> seen;
  for (size_t j = 0; j < J; ++j) {
    if (j > 0 && (parents[j] < 0 || size_t(parents[j]) >= j))
      return Status::Errorf("%s: joint %zu ('%s') has parent %d; parents must come first", label.c_str(), j,
                            names[j].c_str(), parents[j]);
    if (names[j].empty()) return Status::Errorf("%s: joint %zu has an empty name", label.c_str(), j);
    for (char c : names[j])
      if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '{' || c == '}')
        return Status::Errorf("%s: joint name '%s' contains whitespace or braces", label.c_str(), names[j].c_str());
    if (!seen.insert(names[j]).second) return Status::Error(label + ": joint name '" + names[j] + "' is repeated");
  }
  for (float v : offsets)
    if (!std::isfinite(v)) return Status::Error(label + ": skeleton offsets contain NaN or Inf");
  return Status::Ok();
}

Status MotionFrames::validate(const std::string& label, int skeleton_joints) const {
  if (joint_count != skeleton_joints)
    return Status::Errorf("%s: motion has %d joints, the skeleton %d", label.c_str(), joint_count, skeleton_joints);
  if (frame_count <= 0) return Status::Error(label + ": motion has no frames");
  if (!(fps > 0 && fps <= 10000)) return Status::Errorf("%s: frame rate %g is out of range", label.c_str(), fps);
  const size_t per = kind == RotationKind::AxisAngle ? 3 : 9;
  const size_t want = size_t(frame_count) * size_t(joint_count) * per;
  if (rotations.size() != want)
    return Status::Errorf("%s: %zu rotation values, expected %d frames x %d joints x %zu = %zu", label.c_str(),
                          rotations.size(), frame_count, joint_count, per, want);
  if (root_translation.size() != size_t(frame_count) * 3)
    return Status::Errorf("%s: %zu root translation values, expected %d x 3", label.c_str(), root_translation.size(),
                          frame_count);
  if (morph_count < 0 || morph_weights.size() != size_t(frame_count) * size_t(morph_count))
    return Status::Errorf("%s: %zu morph weights, expected %d frames x %d targets", label.c_str(), morph_weights.size(),
                          frame_count, morph_count);
  for (size_t i = 0; i < rotations.size(); ++i)
    if (!std::isfinite(rotations[i]))
      return Status::Errorf("%s: frame %zu: rotation is NaN or Inf", label.c_str(), i / (per * size_t(joint_count)));
  for (size_t i = 0; i < root_translation.size(); ++i)
    if (!std::isfinite(root_translation[i]))
      return Status::Errorf("%s: frame %zu: root translation is NaN or Inf", label.c_str(), i / 3);
  for (size_t i = 0; i < morph_weights.size(); ++i)
    if (!std::isfinite(morph_weights[i]))
      return Status::Errorf("%s: frame %zu: morph weight is NaN or Inf", label.c_str(), i / size_t(morph_count));
  return Status::Ok();
}

void MotionFrames::rotation_matrix(int f, int j, float R[9]) const {
  const size_t base = (size_t(f) * size_t(joint_count) + size_t(j));
  if (kind == RotationKind::AxisAngle) {
    axis_angle_to_matrix(&rotations[base * 3], R);
  } else {
    for (int k = 0; k < 9; ++k) R[k] = rotations[base * 9 + size_t(k)];
  }
}

Status SkinnedMeshDesc::validate(const std::string& label, int skeleton_joints) const {
  const size_t V = positions.size() / 3;
  if (V == 0 || positions.size() != 3 * V) return Status::Error(label + ": mesh has no vertices (or a partial one)");
  if (V > (1u << 24)) return Status::Errorf("%s: mesh has %zu vertices, over the limit of %u", label.c_str(), V, 1u << 24);
  if (!normals.empty() && normals.size() != 3 * V)
    return Status::Errorf("%s: %zu normal values for %zu vertices", label.c_str(), normals.size(), V);
  if (!uvs.empty() && uvs.size() != 2 * V) return Status::Errorf("%s: %zu uv values for %zu vertices", label.c_str(), uvs.size(), V);
  if (triangles.empty() || triangles.size() % 3) return Status::Error(label + ": mesh has no triangles (or a partial one)");
  for (size_t i = 0; i < triangles.size(); ++i)
    if (triangles[i] >= V)
      return Status::Errorf("%s: triangle %zu uses vertex %u, the mesh has %zu", label.c_str(), i / 3, triangles[i], V);
  for (float v : positions)
    if (!std::isfinite(v)) return Status::Error(label + ": positions contain NaN or Inf");
  for (float v : normals)
    if (!std::isfinite(v)) return Status::Error(label + ": normals contain NaN or Inf");
  for (float v : uvs)
    if (!std::isfinite(v)) return Status::Error(label + ": uvs contain NaN or Inf");
  if (!joints.empty() || !weights.empty()) {
    if (joints.size() != 4 * V || weights.size() != 4 * V)
      return Status::Errorf("%s: %zu joint and %zu weight values for %zu vertices (4 each)", label.c_str(), joints.size(),
                            weights.size(), V);
    for (size_t v = 0; v < V; ++v) {
      float sum = 0;
      for (int k = 0; k < 4; ++k) {
        const float w = weights[4 * v + size_t(k)];
        if (!(w >= 0) || !std::isfinite(w)) return Status::Errorf("%s: vertex %zu has a negative or NaN weight", label.c_str(), v);
        if (w > 0 && joints[4 * v + size_t(k)] >= skeleton_joints)
          return Status::Errorf("%s: vertex %zu uses joint %u, the skeleton has %d", label.c_str(), v,
                                joints[4 * v + size_t(k)], skeleton_joints);
        sum += w;
      }
      if (!(sum > 0)) return Status::Errorf("%s: vertex %zu has all-zero skin weights", label.c_str(), v);
    }
  }
  if (!inverse_bind.empty() && inverse_bind.size() != size_t(skeleton_joints) * 16)
    return Status::Errorf("%s: %zu inverse bind values, expected %d x 16", label.c_str(), inverse_bind.size(), skeleton_joints);
  if (morph_names.size() != morph_deltas.size())
    return Status::Errorf("%s: %zu morph names for %zu morph targets", label.c_str(), morph_names.size(), morph_deltas.size());
  for (size_t m = 0; m < morph_deltas.size(); ++m) {
    if (morph_deltas[m].size() != 3 * V)
      return Status::Errorf("%s: morph target %zu ('%s') has %zu values, expected %zu", label.c_str(), m,
                            morph_names[m].c_str(), morph_deltas[m].size(), 3 * V);
    for (float v : morph_deltas[m])
      if (!std::isfinite(v)) return Status::Errorf("%s: morph target %zu contains NaN or Inf", label.c_str(), m);
  }
  return Status::Ok();
}

void axis_angle_to_matrix(const float aa[3], float R[9]) {
  const double x = aa[0], y = aa[1], z = aa[2];
  const double th = std::sqrt(x * x + y * y + z * z);
  if (th < 1e-12) {
    const float I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int k = 0; k < 9; ++k) R[k] = I[k];
    return;
  }
  const double kx = x / th, ky = y / th, kz = z / th;
  const double c = std::cos(th), s = std::sin(th), t = 1 - c;
  // R = I cos + (1 - cos) k k^T + sin [k]x  (Rodrigues)
  R[0] = float(c + t * kx * kx);
  R[1] = float(t * kx * ky - s * kz);
  R[2] = float(t * kx * kz + s * ky);
  R[3] = float(t * kx * ky + s * kz);
  R[4] = float(c + t * ky * ky);
  R[5] = float(t * ky * kz - s * kx);
  R[6] = float(t * kx * kz - s * ky);
  R[7] = float(t * ky * kz + s * kx);
  R[8] = float(c + t * kz * kz);
}

void matrix_to_quaternion(const float m[9], float q[4]) {
  // Shepperd's method: pick the largest of w, x, y, z to divide by.
  const double m00 = m[0], m01 = m[1], m02 = m[2], m10 = m[3], m11 = m[4], m12 = m[5], m20 = m[6], m21 = m[7],
               m22 = m[8];
  const double tr = m00 + m11 + m22;
  double x, y, z, w;
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    w = 0.25 * s;
    x = (m21 - m12) / s;
    y = (m02 - m20) / s;
    z = (m10 - m01) / s;
  } else if (m00 > m11 && m00 > m22) {
    const double s = std::sqrt(1.0 + m00 - m11 - m22) * 2;
    w = (m21 - m12) / s;
    x = 0.25 * s;
    y = (m01 + m10) / s;
    z = (m02 + m20) / s;
  } else if (m11 > m22) {
    const double s = std::sqrt(1.0 + m11 - m00 - m22) * 2;
    w = (m02 - m20) / s;
    x = (m01 + m10) / s;
    y = 0.25 * s;
    z = (m12 + m21) / s;
  } else {
    const double s = std::sqrt(1.0 + m22 - m00 - m11) * 2;
    w = (m10 - m01) / s;
    x = (m02 + m20) / s;
    y = (m12 + m21) / s;
    z = 0.25 * s;
  }
  if (w < 0) { x = -x; y = -y; z = -z; w = -w; }
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  q[0] = float(x / n);
  q[1] = float(y / n);
  q[2] = float(z / n);
  q[3] = float(w / n);
}

}  // namespace io
}  // namespace mtc
