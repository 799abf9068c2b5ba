// weights_tool/body_assets.h — readers for the open assets the body model is built from:
//   - ZIP archives (MakeHuman's human.zae): central directory + stored/deflated members
//   - Collada XML (human.dae): one <geometry>'s positions, UVs and <polylist> faces
//   - MediaPipe's geometry_pipeline_metadata_landmarks.binarypb (protobuf wire format): the
//     canonical face mesh (468 vertices x,y,z,u,v in centimetres, 898 triangles)
//   - BVH motion capture (CMU, cgspeed conversion): hierarchy, offsets, channels, frames
// Every reader bounds its input and reports a Status naming the file and the problem.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace wt {

mtc::Status read_file_bytes(const std::string& path, std::vector<uint8_t>* out);

// Extracts MEMBER from the ZIP archive in BYTES (label names it in messages).
mtc::Status zip_extract(const std::vector<uint8_t>& bytes, const std::string& label,
                        const std::string& member, std::vector<uint8_t>* out);

struct ColladaMesh {
  std::vector<float> positions;  // [N][3] as in the file (MakeHuman: metres, Y up)
  std::vector<float> uvs;        // [M][2]
  std::vector<int32_t> quads;    // faces as given: vcount[f] corners, each (vertex, uv)
  std::vector<int32_t> face_vcount;
  std::vector<int32_t> corner_vertex, corner_uv;
};
// Reads geometry GEOMETRY_ID ("human-baseMesh") from Collada XML text.
mtc::Status collada_read_mesh(const std::string& xml, const std::string& label,
                              const std::string& geometry_id, ColladaMesh* out);

struct FaceModel {
  std::vector<float> xyzuv;    // [468][5] centimetres, y up, +z toward the viewer, +x subject's left
  std::vector<int32_t> tris;   // [898][3]
};
mtc::Status face_model_read(const uint8_t* data, size_t size, const std::string& label, FaceModel* out);
// Finds "filename": "...NAME", "start": S, "end": E in the Emscripten loader js.
mtc::Status loader_js_offsets(const std::string& js, const std::string& name, uint64_t* start, uint64_t* end);

struct BvhJoint {
  std::string name;
  int parent = -1;
  double offset[3] = {0, 0, 0};
  int channel_first = 0;  // index into a frame's values
  int num_channels = 0;
  int channel_kind[6] = {};  // 0..2 Xposition..Zposition, 3..5 Xrotation..Zrotation
  bool end_site = false;
};
struct Bvh {
  std::vector<BvhJoint> joints;
  int num_channels = 0;
  int num_frames = 0;
  double frame_time = 0;
  std::vector<double> values;  // [frames][channels], rotations in degrees
};
mtc::Status bvh_read(const std::string& text, const std::string& label, Bvh* out);
// Global rotation (row-major 3x3) and position of every joint of frame F (BVH units).
void bvh_pose(const Bvh& b, int f, std::vector<double>* rot9, std::vector<double>* pos3);

}  // namespace wt
