// io/desc.h — the plain data io's writers take. io does not depend on model/: the capture
// command fills these from the body model (or a test from synthetic data).
//
// Frames and units: a SkeletonDesc and its MotionFrames are in one right-handed frame chosen by
// the caller, lengths in metres (writers may scale, see their options). mtc's own outputs use
// the camera frame (core/camera.h: x right, y down, z forward) and the writers' camera_to_yup
// option turns that into the Y-up, -Z-forward convention of BVH tools and glTF by a 180° turn
// about x: (x, y, z) -> (x, -y, -z), applied to positions, offsets and rotations (R -> C R C).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace mtc {
namespace io {

struct SkeletonDesc {
  std::vector<std::string> names;  // unique, non-empty, no whitespace (BVH tokenises on it)
  std::vector<int> parents;        // parents[0] == -1; parents[j] < j for j > 0 (topological)
  std::vector<float> offsets;      // J x 3: rest position relative to the parent (root: in world)
  int joint_count() const { return int(names.size()); }
  Status validate(const std::string& label) const;
};

enum class RotationKind { AxisAngle, Matrix };

// Per-frame motion of a skeleton: local joint rotations relative to the rest pose (rest local
// rotations are identity) and the root joint's world position.
struct MotionFrames {
  int frame_count = 0;
  int joint_count = 0;
  double fps = 30;
  RotationKind kind = RotationKind::AxisAngle;
  std::vector<float> rotations;         // F x J x 3 (axis-angle, radians) or F x J x 9 (row-major)
  std::vector<float> root_translation;  // F x 3, root joint position in world, metres
  int morph_count = 0;
  std::vector<float> morph_weights;     // F x morph_count (glTF only)
  Status validate(const std::string& label, int skeleton_joints) const;
  // Row-major 3x3 rotation of joint J in frame F.
  void rotation_matrix(int f, int j, float R[9]) const;
};

// A skinned triangle mesh in the skeleton's rest pose.
struct SkinnedMeshDesc {
  std::vector<float> positions;  // V x 3, metres
  std::vector<float> normals;    // V x 3 or empty (unit length; writers renormalise)
  std::vector<float> uvs;        // V x 2 or empty; u right, v down from the image's top-left
                                 // (glTF convention; OBJ writes 1 - v)
  std::vector<uint32_t> triangles;  // T x 3, counter-clockwise seen from outside
  std::vector<uint16_t> joints;     // V x 4 joint indices (empty: not skinned)
  std::vector<float> weights;       // V x 4, sum 1 per vertex (writers renormalise; a vertex
                                    // with all-zero weights is refused)
  std::vector<float> inverse_bind;  // J x 16 column-major, or empty: derived from the rest pose
  std::vector<std::string> morph_names;
  std::vector<std::vector<float>> morph_deltas;  // per target V x 3 position offsets
  int vertex_count() const { return int(positions.size() / 3); }
  Status validate(const std::string& label, int skeleton_joints) const;
};

// Axis-angle (radians, |v| = angle) -> row-major rotation matrix (Rodrigues).
void axis_angle_to_matrix(const float aa[3], float R[9]);
// Rotation matrix -> unit quaternion (x, y, z, w), w >= 0.
void matrix_to_quaternion(const float R[9], float q[4]);

}  // namespace io
}  // namespace mtc
