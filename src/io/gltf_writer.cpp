// io/gltf_writer.cpp — see gltf_writer.h.
#include "io/gltf_writer.h"

#include <cmath>
#include <cstring>

#include "io/file.h"
#include "io/text.h"

namespace mtc {
namespace io {
namespace {

constexpr int kFloat = 5126, kUShort = 5123, kUInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

class GlbBuilder {
 public:
  // Appends BYTES to the binary chunk as a new bufferView; returns its index.
  int view(const void* bytes, size_t n, int target) {
    while (bin.size() % 4) bin.push_back(0);
    const size_t off = bin.size();
    const uint8_t* p = static_cast<const uint8_t*>(bytes);
    bin.insert(bin.end(), p, p + n);
    if (!views.empty()) views.push_back(',');
    views.append("{\"buffer\":0,\"byteOffset\":");
    append_int(&views, (long long)off);
    views.append(",\"byteLength\":");
    append_int(&views, (long long)n);
    if (target) {
      views.append(",\"target\":");
      append_int(&views, target);
    }
    views.push_back('}');
    return view_count++;
  }
  // A float accessor over a new view; with_minmax writes the exact per-component bounds.
  int float_accessor(const std::vector<float>& v, int comps, const char* type, int target, bool with_minmax) {
    const int bv = view(v.data(), v.size() * sizeof(float), target);
    const size_t count = v.size() / size_t(comps);
    begin_accessor(bv, kFloat, count, type);
    if (with_minmax) {
      std::vector<float> mn(size_t(comps), INFINITY), mx(size_t(comps), -INFINITY);
      for (size_t i = 0; i < count; ++i)
        for (int k = 0; k < comps; ++k) {
          const float x = v[i * size_t(comps) + size_t(k)];
          if (x < mn[size_t(k)]) mn[size_t(k)] = x;
          if (x > mx[size_t(k)]) mx[size_t(k)] = x;
        }
      acc.append(",\"min\":[");
      for (int k = 0; k < comps; ++k) {
        if (k) acc.push_back(',');
        append_double(&acc, double(mn[size_t(k)]));  // the float's exact value
      }
      acc.append("],\"max\":[");
      for (int k = 0; k < comps; ++k) {
        if (k) acc.push_back(',');
        append_double(&acc, double(mx[size_t(k)]));
      }
      acc.push_back(']');
    }
    acc.push_back('}');
    return acc_count++;
  }
  int uint_accessor(const void* data, size_t bytes, int comp_type, size_t count, const char* type, int target) {
    const int bv = view(data, bytes, target);
    begin_accessor(bv, comp_type, count, type);
    acc.push_back('}');
    return acc_count++;
  }

  std::vector<uint8_t> bin;
  std::string views, acc;
  int view_count = 0, acc_count = 0;

 private:
  void begin_accessor(int bv, int comp_type, size_t count, const char* type) {
    if (!acc.empty()) acc.push_back(',');
    acc.append("{\"bufferView\":");
    append_int(&acc, bv);
    acc.append(",\"componentType\":");
    append_int(&acc, comp_type);
    acc.append(",\"count\":");
    append_int(&acc, (long long)count);
    acc.append(",\"type\":\"");
    acc.append(type);
    acc.push_back('"');
  }
};

void append_floats(std::string* s, const float* v, int n) {
  s->push_back('[');
  for (int i = 0; i < n; ++i) {
    if (i) s->push_back(',');
    append_float(s, v[i]);
  }
  s->push_back(']');
}

}  // namespace

Status build_glb(const SkeletonDesc& skel, const SkinnedMeshDesc& mesh, const MotionFrames* motion,
                 const GltfOptions& opt, std::vector<uint8_t>* glb, const std::string& label) {
  MTC_TRY(skel.validate(label));
  const int J = skel.joint_count();
  MTC_TRY(mesh.validate(label, J));
  if (mesh.joints.empty()) return Status::Error(label + ": mesh has no skin weights (joints/weights)");
  const int M = int(mesh.morph_deltas.size());
  if (motion) {
    MTC_TRY(motion->validate(label, J));
    if (motion->morph_count != 0 && motion->morph_count != M)
      return Status::Errorf("%s: motion has %d morph weights per frame, the mesh %d targets", label.c_str(),
                            motion->morph_count, M);
  }
  const size_t V = size_t(mesh.vertex_count());
  const float sy = opt.camera_to_yup ? -1.f : 1.f;
  auto flip3 = [&](const float* src, size_t n, std::vector<float>* dst) {
    dst->resize(n);
    for (size_t i = 0; i < n; ++i) (*dst)[i] = (i % 3) ? sy * src[i] : src[i];
  };
  GlbBuilder b;

  // Vertex attributes.
  std::vector<float> pos;
  flip3(mesh.positions.data(), 3 * V, &pos);
  const int a_pos = b.float_accessor(pos, 3, "VEC3", kArrayBuffer, true);
  int a_nrm = -1, a_uv = -1;
  std::vector<float> computed_normals;
  if (mesh.normals.empty() && opt.lit) {
    // area-weighted face normals (cross products unnormalised), summed per vertex, in the input axes
    computed_normals.assign(3 * V, 0.f);
    std::vector<double> acc(3 * V, 0.0);
    for (size_t t = 0; t + 2 < mesh.triangles.size(); t += 3) {
      const float* a = &mesh.positions[3 * size_t(mesh.triangles[t])];
      const float* b = &mesh.positions[3 * size_t(mesh.triangles[t + 1])];
      const float* c = &mesh.positions[3 * size_t(mesh.triangles[t + 2])];
      const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
      const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
      const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      for (int k = 0; k < 3; ++k)
        for (int q = 0; q < 3; ++q) acc[3 * size_t(mesh.triangles[t + size_t(k)]) + size_t(q)] += n[q];
    }
    for (size_t i = 0; i < 3 * V; ++i) computed_normals[i] = float(acc[i]);
  }
  const std::vector<float>& normals = mesh.normals.empty() ? computed_normals : mesh.normals;
  if (!normals.empty()) {
    std::vector<float> n;
    flip3(normals.data(), 3 * V, &n);
    for (size_t v = 0; v < V; ++v) {
      float* p = &n[3 * v];
      const double l = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]);
      if (l > 1e-12) {
        for (int k = 0; k < 3; ++k) p[k] = float(p[k] / l);
      } else {
        p[0] = 0; p[1] = 1; p[2] = 0;  // degenerate normal: any unit vector
      }
    }
    a_nrm = b.float_accessor(n, 3, "VEC3", kArrayBuffer, false);
  }
  if (!mesh.uvs.empty()) a_uv = b.float_accessor(mesh.uvs, 2, "VEC2", kArrayBuffer, false);
  std::vector<uint16_t> jt(4 * V);
  std::vector<float> wt(4 * V);
  for (size_t v = 0; v < V; ++v) {
    uint16_t js[4];
    float ws[4];
    int n = 0;
    for (int k = 0; k < 4; ++k) {
      const float w = mesh.weights[4 * v + size_t(k)];
      if (!(w > 0)) continue;
      const uint16_t j = mesh.joints[4 * v + size_t(k)];
      int found = -1;
      for (int q = 0; q < n; ++q)
        if (js[q] == j) found = q;
      if (found >= 0) {
        ws[found] += w;
      } else {
        js[n] = j;
        ws[n++] = w;
      }
    }
    double sum = 0;
    for (int q = 0; q < n; ++q) sum += ws[q];
    for (int k = 0; k < 4; ++k) {
      jt[4 * v + size_t(k)] = k < n ? js[k] : 0;
      wt[4 * v + size_t(k)] = k < n ? float(ws[k] / sum) : 0.f;
    }
  }
  const int a_joints = b.uint_accessor(jt.data(), jt.size() * 2, kUShort, V, "VEC4", kArrayBuffer);
  const int a_weights = b.float_accessor(wt, 4, "VEC4", kArrayBuffer, false);
  const int a_idx = b.uint_accessor(mesh.triangles.data(), mesh.triangles.size() * 4, kUInt, mesh.triangles.size(),
                                    "SCALAR", kElementArrayBuffer);
  std::vector<int> a_morph(static_cast<size_t>(M));
  for (int m = 0; m < M; ++m) {
    std::vector<float> d;
    flip3(mesh.morph_deltas[size_t(m)].data(), 3 * V, &d);
    a_morph[size_t(m)] = b.float_accessor(d, 3, "VEC3", kArrayBuffer, true);
  }

  // Rest pose: world positions of the joints (rest rotations are identity).
  std::vector<float> off, world(3 * size_t(J));
  flip3(skel.offsets.data(), 3 * size_t(J), &off);
  for (int j = 0; j < J; ++j)
    for (int k = 0; k < 3; ++k) {
      const int p = skel.parents[size_t(j)];
      world[3 * size_t(j) + size_t(k)] = off[3 * size_t(j) + size_t(k)] + (p >= 0 ? world[3 * size_t(p) + size_t(k)] : 0.f);
    }
  std::vector<float> ibm(16 * size_t(J));
  if (!mesh.inverse_bind.empty()) {
    static const float s4[4] = {1, -1, -1, 1};
    for (size_t i = 0; i < ibm.size(); ++i) {
      const size_t col = (i % 16) / 4, row = i % 4;  // column-major
      ibm[i] = mesh.inverse_bind[i] * (opt.camera_to_yup ? s4[row] * s4[col] : 1.f);
    }
  } else {
    for (int j = 0; j < J; ++j) {
      float* m = &ibm[16 * size_t(j)];
      std::memset(m, 0, 16 * sizeof(float));
      m[0] = m[5] = m[10] = m[15] = 1;
      for (int k = 0; k < 3; ++k) m[12 + k] = -world[3 * size_t(j) + size_t(k)];
    }
  }
  const int a_ibm = b.float_accessor(ibm, 16, "MAT4", 0, false);

  // Animation.
  std::string anim;
  if (motion) {
    const int F = motion->frame_count;
    std::vector<float> times(static_cast<size_t>(F));
    for (int f = 0; f < F; ++f) times[size_t(f)] = float(double(f) / motion->fps);
    const int a_time = b.float_accessor(times, 1, "SCALAR", 0, true);
    std::string samplers, channels;
    int ns = 0;
    auto add_channel = [&](int accessor, int node, const char* path) {
      if (ns) {
        samplers.push_back(',');
        channels.push_back(',');
      }
      samplers.append("{\"input\":");
      append_int(&samplers, a_time);
      samplers.append(",\"output\":");
      append_int(&samplers, accessor);
      samplers.append(",\"interpolation\":\"LINEAR\"}");
      channels.append("{\"sampler\":");
      append_int(&channels, ns);
      channels.append(",\"target\":{\"node\":");
      append_int(&channels, node);
      channels.append(",\"path\":\"");
      channels.append(path);
      channels.append("\"}}");
      ++ns;
    };
    std::vector<float> q(4 * size_t(F));
    for (int j = 0; j < J; ++j) {
      float prev[4] = {0, 0, 0, 1};
      for (int f = 0; f < F; ++f) {
        float R[9];
        motion->rotation_matrix(f, j, R);
        if (opt.camera_to_yup) {
          static const float s[3] = {1, -1, -1};
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) R[3 * r + c] *= s[r] * s[c];
        }
        float* o = &q[4 * size_t(f)];
        matrix_to_quaternion(R, o);
        // Keep consecutive keys in the same hemisphere so LINEAR interpolation takes the short way.
        if (f > 0 && o[0] * prev[0] + o[1] * prev[1] + o[2] * prev[2] + o[3] * prev[3] < 0)
          for (int k = 0; k < 4; ++k) o[k] = -o[k];
        std::memcpy(prev, o, sizeof prev);
      }
      add_channel(b.float_accessor(q, 4, "VEC4", 0, false), j, "rotation");
    }
    std::vector<float> tr;
    flip3(motion->root_translation.data(), 3 * size_t(F), &tr);
    add_channel(b.float_accessor(tr, 3, "VEC3", 0, false), 0, "translation");
    if (M > 0 && motion->morph_count == M) add_channel(b.float_accessor(motion->morph_weights, 1, "SCALAR", 0, false), J, "weights");
    std::string extras;
    if (opt.animation_extras) {
      extras = ",\"extras\":{\"fps\":";
      append_double(&extras, motion->fps);
      extras.append(",\"frames\":");
      append_int(&extras, F);
      extras.push_back('}');
    }
    anim = ",\"animations\":[{\"name\":\"capture\",\"samplers\":[" + samplers + "],\"channels\":[" + channels + "]" +
           extras + "}]";
  }

  const bool textured = opt.lit && opt.base_color_jpeg && !opt.base_color_jpeg->empty() && a_uv >= 0;
  int img_view = -1;
  if (textured) img_view = b.view(opt.base_color_jpeg->data(), opt.base_color_jpeg->size(), 0);
  // JSON.
  std::string js;
  js.append("{\"asset\":{\"version\":\"2.0\",\"generator\":");
  append_json_string(&js, opt.generator);
  js.append("},\"scene\":0,\"scenes\":[{\"nodes\":[");
  append_int(&js, J);
  js.append(",0]}],\"nodes\":[");
  std::vector<std::vector<int>> children(static_cast<size_t>(J));
  for (int j = 1; j < J; ++j) children[size_t(skel.parents[size_t(j)])].push_back(j);
  for (int j = 0; j < J; ++j) {
    js.append("{\"name\":");
    append_json_string(&js, skel.names[size_t(j)]);
    js.append(",\"translation\":");
    append_floats(&js, &off[3 * size_t(j)], 3);
    if (!children[size_t(j)].empty()) {
      js.append(",\"children\":[");
      for (size_t c = 0; c < children[size_t(j)].size(); ++c) {
        if (c) js.push_back(',');
        append_int(&js, children[size_t(j)][c]);
      }
      js.push_back(']');
    }
    js.append("},");
  }
  js.append("{\"name\":");
  append_json_string(&js, opt.mesh_name);
  js.append(",\"mesh\":0,\"skin\":0}],\"meshes\":[{\"name\":");
  append_json_string(&js, opt.mesh_name);
  js.append(",\"primitives\":[{\"attributes\":{\"POSITION\":");
  append_int(&js, a_pos);
  if (a_nrm >= 0) {
    js.append(",\"NORMAL\":");
    append_int(&js, a_nrm);
  }
  if (a_uv >= 0) {
    js.append(",\"TEXCOORD_0\":");
    append_int(&js, a_uv);
  }
  js.append(",\"JOINTS_0\":");
  append_int(&js, a_joints);
  js.append(",\"WEIGHTS_0\":");
  append_int(&js, a_weights);
  js.append("},\"indices\":");
  append_int(&js, a_idx);
  js.append(",\"mode\":4");
  if (opt.lit) js.append(",\"material\":0");
  if (M > 0) {
    js.append(",\"targets\":[");
    for (int m = 0; m < M; ++m) {
      if (m) js.push_back(',');
      js.append("{\"POSITION\":");
      append_int(&js, a_morph[size_t(m)]);
      js.push_back('}');
    }
    js.push_back(']');
  }
  js.append("}]");
  if (M > 0) {
    js.append(",\"weights\":[");
    for (int m = 0; m < M; ++m) js.append(m ? ",0" : "0");
    js.append("],\"extras\":{\"targetNames\":[");
    for (int m = 0; m < M; ++m) {
      if (m) js.push_back(',');
      append_json_string(&js, mesh.morph_names[size_t(m)]);
    }
    js.append("]}");
  }
  js.append("}],\"skins\":[{\"inverseBindMatrices\":");
  append_int(&js, a_ibm);
  js.append(",\"skeleton\":0,\"joints\":[");
  for (int j = 0; j < J; ++j) {
    if (j) js.push_back(',');
    append_int(&js, j);
  }
  js.append("]}]");
  js.append(anim);
  if (textured) {
    js.append(",\"materials\":[{\"name\":\"skin\",\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":0},"
              "\"metallicFactor\":0,\"roughnessFactor\":0.6}}],\"images\":[{\"bufferView\":");
    append_int(&js, img_view);
    js.append(",\"mimeType\":\"image/jpeg\"}],\"samplers\":[{\"magFilter\":9729,\"minFilter\":9729,\"wrapS\":33071,"
              "\"wrapT\":33071}],\"textures\":[{\"sampler\":0,\"source\":0}]");
  } else if (opt.lit) {
    js.append(",\"materials\":[{\"name\":\"skin\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[0.8,0.62,0.52,1],"
              "\"metallicFactor\":0,\"roughnessFactor\":0.6}}]");
  }
  while (b.bin.size() % 4) b.bin.push_back(0);
  js.append(",\"accessors\":[" + b.acc + "],\"bufferViews\":[" + b.views + "],\"buffers\":[{\"byteLength\":");
  append_int(&js, (long long)b.bin.size());
  js.append("}]}");
  while (js.size() % 4) js.push_back(' ');

  const uint64_t total = 12 + 8 + js.size() + 8 + b.bin.size();
  if (total > 0x7fffffffu) return Status::Errorf("%s: glTF would be %llu bytes, over the 2 GiB limit", label.c_str(), (unsigned long long)total);
  glb->clear();
  glb->reserve(size_t(total));
  auto put32 = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) glb->push_back(uint8_t(v >> (8 * i)));
  };
  put32(0x46546C67);  // "glTF"
  put32(2);
  put32(uint32_t(total));
  put32(uint32_t(js.size()));
  put32(0x4E4F534A);  // "JSON"
  glb->insert(glb->end(), js.begin(), js.end());
  put32(uint32_t(b.bin.size()));
  put32(0x004E4942);  // "BIN\0"
  glb->insert(glb->end(), b.bin.begin(), b.bin.end());
  return Status::Ok();
}

Status write_glb(const std::string& path, const SkeletonDesc& skel, const SkinnedMeshDesc& mesh,
                 const MotionFrames* motion, const GltfOptions& opt) {
  std::vector<uint8_t> glb;
  MTC_TRY(build_glb(skel, mesh, motion, opt, &glb, path));
  return write_file_atomic(path, glb.data(), glb.size());
}

}  // namespace io
}  // namespace mtc
