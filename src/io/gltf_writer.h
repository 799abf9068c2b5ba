// io/gltf_writer.h — glTF 2.0 binary (.glb) with a skinned mesh, its skeleton, morph targets and
// the captured animation; checked by the Khronos validator in tests/test_io.cpp.
//
// Scene: nodes 0..J-1 are the joints (node j = SkeletonDesc joint j; translation = rest offset,
// rest rotation identity), node J holds the mesh and the skin and sits at the scene root (as
// glTF asks of skinned meshes). Mesh primitive: POSITION, NORMAL (renormalised), TEXCOORD_0
// (u right, v down: glTF's convention), JOINTS_0 (u16 x 4; unused slots joint 0 weight 0,
// repeated joints merged), WEIGHTS_0 (f32 x 4, renormalised to sum 1), u32 indices, morph
// targets (POSITION deltas) named in mesh.extras.targetNames. Skin: inverse bind matrices as
// given, or from the rest pose (translation by minus each joint's rest world position).
// Animation "capture" (when MOTION is given): LINEAR samplers keyed at t = f / fps seconds;
// per joint a rotation channel (unit quaternions x,y,z,w), the root a translation channel
// (root_translation), the mesh node a weights channel when there are morph targets.
// Units: metres, glTF is Y up; pass camera_to_yup for data in mtc's camera frame (io/desc.h).
// Layout: 12-byte header 'glTF' v2, JSON chunk (space padded to 4), BIN chunk (zero padded),
// every bufferView 4-byte aligned. Output is byte-identical for identical inputs. Atomic write.
#pragma once
#include <string>
#include <vector>

#include "core/status.h"
#include "io/desc.h"

namespace mtc {
namespace io {

struct GltfOptions {
  bool camera_to_yup = false;
  std::string mesh_name = "body";
  std::string generator = "mtc io/gltf_writer";
  // The animation's "extras": {"fps": motion fps, "frames": frame count}, for importers that
  // key at t x their scene rate and keep their own frame range (tools/blender/import_mtc.py).
  bool animation_extras = false;
  // A metallic-roughness material (skin-toned base colour, roughness 0.6, no metal) and vertex
  // normals computed from the rest mesh when it has none (area-weighted face normals), so
  // viewers light the body.
  bool lit = false;
  // With lit: a JPEG (e.g. io::encode_jpeg of a UV atlas, v down like TEXCOORD_0) embedded as
  // the material's baseColorTexture (base colour factor 1); null: the skin-toned factor only.
  const std::vector<uint8_t>* base_color_jpeg = nullptr;
};

// MOTION may be null (rest pose only). Its morph_count must be 0 or the mesh's target count.
Status build_glb(const SkeletonDesc& skel, const SkinnedMeshDesc& mesh, const MotionFrames* motion,
                 const GltfOptions& opt, std::vector<uint8_t>* glb, const std::string& label = "glb");
Status write_glb(const std::string& path, const SkeletonDesc& skel, const SkinnedMeshDesc& mesh,
                 const MotionFrames* motion, const GltfOptions& opt);

}  // namespace io
}  // namespace mtc
