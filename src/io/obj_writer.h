// io/obj_writer.h — Wavefront OBJ (+ optional MTL) of one posed mesh.
//
// Written: "v x y z" per vertex (the mesh's frame and units, metres, 6 decimals), "vt u v" when
// the mesh has UVs (OBJ's v points up: written as 1 - v of SkinnedMeshDesc's top-down v),
// "vn" when it has normals, then "f a/a/a b/b/b c/c/c" (1-based; vertex, uv and normal share
// the index). With a material, "mtllib NAME.mtl" / "usemtl NAME" and NAME.mtl beside it with a
// diffuse colour and, when given, "map_Kd TEXTURE". Files are written atomically.
#pragma once
#include <string>

#include "core/status.h"
#include "io/desc.h"

namespace mtc {
namespace io {

struct ObjOptions {
  std::string material;  // empty: no MTL
  std::string texture;   // map_Kd file name, relative to the .mtl (optional)
  bool camera_to_yup = false;  // (x, y, z) -> (x, -y, -z), see io/desc.h
};

// Writes MESH (positions replaced by POSITIONS when non-null, V x 3: a posed frame) to PATH.
Status write_obj(const std::string& path, const SkinnedMeshDesc& mesh, const float* positions, const ObjOptions& opt);

}  // namespace io
}  // namespace mtc
