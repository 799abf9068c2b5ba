// weights_tool/body_assets.cpp — see body_assets.h. stb_image's zlib decoder inflates ZIP members;
// its implementation is compiled here with STB_IMAGE_STATIC, so no stb symbol leaves this file.
#include "body_assets.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/checked.h"

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#endif
#include <stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

using mtc::Status;

namespace wt {

Status read_file_bytes(const std::string& path, std::vector<uint8_t>* out) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::Error(path + ": cannot open");
  out->clear();
  uint8_t buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
    if (out->size() + n > (1ull << 31)) {
      std::fclose(f);
      return Status::Error(path + ": larger than 2 GiB, refused");
    }
    out->insert(out->end(), buf, buf + n);
  }
  std::fclose(f);
  return Status::Ok();
}

// ------------------------------------------------------------------------------------------ ZIP
namespace {
uint32_t rd16(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8; }
uint32_t rd32(const uint8_t* p) { return rd16(p) | rd16(p + 2) << 16; }
}  // namespace

Status zip_extract(const std::vector<uint8_t>& z, const std::string& label, const std::string& member,
                   std::vector<uint8_t>* out) {
  // End of central directory record: signature 0x06054b50, within the last 64 KiB + 22 bytes.
  const size_t n = z.size();
  if (n < 22) return Status::Error(label + ": too short for a ZIP archive");
  size_t eocd = SIZE_MAX;
  const size_t lo = n > 22 + 65535 ? n - 22 - 65535 : 0;
  for (size_t i = n - 22 + 1; i-- > lo;)
    if (rd32(&z[i]) == 0x06054b50u) { eocd = i; break; }
  if (eocd == SIZE_MAX) return Status::Error(label + ": no ZIP end-of-central-directory record");
  const uint32_t entries = rd16(&z[eocd + 10]);
  const uint32_t cd_size = rd32(&z[eocd + 12]);
  const uint32_t cd_off = rd32(&z[eocd + 16]);
  if (uint64_t(cd_off) + cd_size > eocd) return Status::Error(label + ": central directory out of bounds");
  size_t p = cd_off;
  for (uint32_t e = 0; e < entries; ++e) {
    if (p + 46 > eocd || rd32(&z[p]) != 0x02014b50u)
      return Status::Errorf("%s: bad central directory entry %u", label.c_str(), e);
    const uint32_t method = rd16(&z[p + 10]);
    const uint32_t csize = rd32(&z[p + 20]), usize = rd32(&z[p + 24]);
    const uint32_t nlen = rd16(&z[p + 28]), xlen = rd16(&z[p + 30]), clen = rd16(&z[p + 32]);
    const uint32_t loc = rd32(&z[p + 42]);
    if (p + 46 + nlen > eocd) return Status::Error(label + ": central directory name out of bounds");
    const std::string name(reinterpret_cast<const char*>(&z[p + 46]), nlen);
    p += 46 + nlen + xlen + clen;
    if (name != member) continue;
    if (uint64_t(loc) + 30 > n || rd32(&z[loc]) != 0x04034b50u)
      return Status::Error(label + ": bad local header of '" + member + "'");
    const uint64_t data = uint64_t(loc) + 30 + rd16(&z[loc + 26]) + rd16(&z[loc + 28]);
    if (data + csize > n) return Status::Error(label + ": member '" + member + "' truncated");
    if (usize > (512u << 20)) return Status::Error(label + ": member '" + member + "' over 512 MiB");
    out->assign(usize, 0);
    if (method == 0) {
      if (csize != usize) return Status::Error(label + ": stored member sizes differ");
      std::memcpy(out->data(), &z[data], usize);
    } else if (method == 8) {
      const int got = stbi_zlib_decode_noheader_buffer(reinterpret_cast<char*>(out->data()), int(usize),
                                                       reinterpret_cast<const char*>(&z[data]), int(csize));
      if (got != int(usize))
        return Status::Errorf("%s: inflating '%s' gave %d bytes, expected %u", label.c_str(), member.c_str(),
                              got, usize);
    } else {
      return Status::Errorf("%s: member '%s' uses compression method %u (only 0 and 8 supported)",
                            label.c_str(), member.c_str(), method);
    }
    return Status::Ok();
  }
  return Status::Error(label + ": no member '" + member + "'");
}

// -------------------------------------------------------------------------------------- Collada
namespace {
// Finds the element <TAG ...> at or after FROM whose attribute text contains ATTR (or any when
// ATTR is empty), bounded by END. Returns the offset just past '>' of the start tag, or npos.
size_t find_element(const std::string& s, size_t from, size_t end, const std::string& tag,
                    const std::string& attr, size_t* tag_begin = nullptr) {
  const std::string open = "<" + tag;
  for (size_t p = s.find(open, from); p != std::string::npos && p < end; p = s.find(open, p + 1)) {
    const char c = p + open.size() < s.size() ? s[p + open.size()] : 0;
    if (c != ' ' && c != '>' && c != '\t' && c != '\n' && c != '/') continue;
    const size_t gt = s.find('>', p);
    if (gt == std::string::npos || gt >= end) return std::string::npos;
    if (!attr.empty() && s.substr(p, gt - p).find(attr) == std::string::npos) continue;
    if (tag_begin) *tag_begin = p;
    return gt + 1;
  }
  return std::string::npos;
}
template <class T>
Status parse_numbers(const std::string& s, size_t b, size_t e, const std::string& what, std::vector<T>* out) {
  out->clear();
  const char* p = s.c_str() + b;
  const char* end = s.c_str() + e;
  while (p < end) {
    while (p < end && (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t')) ++p;
    if (p >= end) break;
    char* q = nullptr;
    const double v = std::strtod(p, &q);
    if (q == p || q > end) return Status::Error("bad number in " + what);
    out->push_back(T(v));
    p = q;
  }
  return Status::Ok();
}
}  // namespace

Status collada_read_mesh(const std::string& x, const std::string& label, const std::string& gid,
                         ColladaMesh* out) {
  size_t gb = 0;
  const size_t g = find_element(x, 0, x.size(), "geometry", "id=\"" + gid + "\"", &gb);
  if (g == std::string::npos) return Status::Error(label + ": no <geometry id=\"" + gid + "\">");
  const size_t ge = x.find("</geometry>", g);
  if (ge == std::string::npos) return Status::Error(label + ": unterminated <geometry>");
  auto read_array = [&](const std::string& suffix, std::vector<float>* v) -> Status {
    const size_t a = find_element(x, g, ge, "float_array", suffix + "-array\"");
    if (a == std::string::npos) return Status::Error(label + ": no float_array '" + suffix + "' in " + gid);
    const size_t ae = x.find("</float_array>", a);
    if (ae == std::string::npos || ae > ge) return Status::Error(label + ": unterminated float_array");
    return parse_numbers(x, a, ae, label + " float_array " + suffix, v);
  };
  // Source ids follow MakeHuman's exporter: "<name>-Position", "<name>-UV".
  const std::string base = gid.substr(0, gid.size() >= 4 && gid.compare(gid.size() - 4, 4, "Mesh") == 0 ? gid.size() - 4 : gid.size());
  MTC_TRY(read_array(base == "human-base" ? "human-base-Position" : base + "-Position", &out->positions));
  MTC_TRY(read_array(base == "human-base" ? "human-base-UV" : base + "-UV", &out->uvs));
  if (out->positions.size() % 3 || out->uvs.size() % 2) return Status::Error(label + ": array sizes not /3, /2");
  const size_t pl = find_element(x, g, ge, "polylist", "");
  if (pl == std::string::npos) return Status::Error(label + ": no <polylist> in " + gid);
  const size_t ple = x.find("</polylist>", pl);
  // Inputs: offsets of VERTEX and TEXCOORD within each corner tuple.
  int stride = 0, off_v = -1, off_t = -1;
  for (size_t p = find_element(x, pl, ple, "input", ""); p != std::string::npos;
       p = find_element(x, p, ple, "input", "")) {
    const size_t tb = x.rfind("<input", p);
    const std::string tagtext = x.substr(tb, p - tb);
    const size_t o = tagtext.find("offset=\"");
    if (o == std::string::npos) continue;
    const int off = std::atoi(tagtext.c_str() + o + 8);
    if (off < 0 || off > 16) return Status::Error(label + ": bad polylist input offset");
    if (off + 1 > stride) stride = off + 1;
    if (tagtext.find("\"VERTEX\"") != std::string::npos) off_v = off;
    if (tagtext.find("\"TEXCOORD\"") != std::string::npos) off_t = off;
  }
  if (off_v < 0 || off_t < 0) return Status::Error(label + ": polylist lacks VERTEX or TEXCOORD input");
  const size_t vc = find_element(x, pl, ple, "vcount", "");
  const size_t pp = find_element(x, pl, ple, "p", "");
  if (vc == std::string::npos || pp == std::string::npos) return Status::Error(label + ": polylist lacks vcount/p");
  std::vector<int32_t> vcount, idx;
  MTC_TRY(parse_numbers(x, vc, x.find("</vcount>", vc), label + " vcount", &vcount));
  MTC_TRY(parse_numbers(x, pp, x.find("</p>", pp), label + " p", &idx));
  size_t total = 0;
  for (int32_t c : vcount) {
    if (c < 3 || c > 64) return Status::Error(label + ": polygon with bad vertex count");
    total += size_t(c);
  }
  if (total * size_t(stride) != idx.size())
    return Status::Errorf("%s: <p> has %zu indices, expected %zu", label.c_str(), idx.size(), total * stride);
  const int32_t nv = int32_t(out->positions.size() / 3), nt = int32_t(out->uvs.size() / 2);
  out->face_vcount = vcount;
  out->corner_vertex.resize(total);
  out->corner_uv.resize(total);
  for (size_t c = 0; c < total; ++c) {
    const int32_t v = idx[c * stride + off_v], t = idx[c * stride + off_t];
    if (v < 0 || v >= nv || t < 0 || t >= nt) return Status::Errorf("%s: corner %zu index out of range", label.c_str(), c);
    out->corner_vertex[c] = v;
    out->corner_uv[c] = t;
  }
  return Status::Ok();
}

// ------------------------------------------------------------------------------------- protobuf
namespace {
struct Pb {
  const uint8_t* p;
  const uint8_t* end;
  bool varint(uint64_t* v) {
    *v = 0;
    for (int s = 0; s < 64; s += 7) {
      if (p >= end) return false;
      const uint8_t c = *p++;
      *v |= uint64_t(c & 0x7f) << s;
      if (c < 0x80) return true;
    }
    return false;
  }
};
}  // namespace

Status face_model_read(const uint8_t* data, size_t size, const std::string& label, FaceModel* out) {
  // GeometryPipelineMetadata: field 1 = canonical_mesh (Mesh3d; in this file), field 2 = procrustes
  // landmark basis (ignored). Mesh3d: 1 vertex_type, 2 primitive_type, 3 vertex_buffer (float,
  // packed or not), 4 index_buffer (uint32 varint, packed or not).
  Pb top{data, data + size};
  const uint8_t* mesh = nullptr;
  size_t mesh_len = 0;
  while (top.p < top.end) {
    uint64_t key, len;
    if (!top.varint(&key)) return Status::Error(label + ": truncated protobuf key");
    const int wire = int(key & 7);
    if (wire == 0) {
      uint64_t v;
      if (!top.varint(&v)) return Status::Error(label + ": truncated varint");
    } else if (wire == 2) {
      if (!top.varint(&len) || len > uint64_t(top.end - top.p)) return Status::Error(label + ": bad length");
      if ((key >> 3) == 1) { mesh = top.p; mesh_len = size_t(len); }
      top.p += len;
    } else if (wire == 5) {
      if (top.end - top.p < 4) return Status::Error(label + ": truncated fixed32");
      top.p += 4;
    } else if (wire == 1) {
      if (top.end - top.p < 8) return Status::Error(label + ": truncated fixed64");
      top.p += 8;
    } else {
      return Status::Errorf("%s: unsupported wire type %d", label.c_str(), wire);
    }
  }
  if (!mesh) return Status::Error(label + ": no canonical mesh (field 1)");
  Pb m{mesh, mesh + mesh_len};
  out->xyzuv.clear();
  out->tris.clear();
  auto f32 = [](const uint8_t* q) { float f; std::memcpy(&f, q, 4); return f; };
  while (m.p < m.end) {
    uint64_t key, v;
    if (!m.varint(&key)) return Status::Error(label + ": truncated mesh key");
    const uint64_t field = key >> 3;
    const int wire = int(key & 7);
    if (field == 3 && wire == 5) {
      if (m.end - m.p < 4) return Status::Error(label + ": truncated vertex");
      out->xyzuv.push_back(f32(m.p));
      m.p += 4;
    } else if (field == 3 && wire == 2) {
      if (!m.varint(&v) || v > uint64_t(m.end - m.p) || v % 4) return Status::Error(label + ": bad packed vertices");
      for (uint64_t i = 0; i < v; i += 4) out->xyzuv.push_back(f32(m.p + i));
      m.p += v;
    } else if (field == 4 && wire == 0) {
      if (!m.varint(&v)) return Status::Error(label + ": truncated index");
      out->tris.push_back(int32_t(v));
    } else if (field == 4 && wire == 2) {
      uint64_t len;
      if (!m.varint(&len) || len > uint64_t(m.end - m.p)) return Status::Error(label + ": bad packed indices");
      Pb q{m.p, m.p + len};
      while (q.p < q.end) {
        if (!q.varint(&v)) return Status::Error(label + ": truncated packed index");
        out->tris.push_back(int32_t(v));
      }
      m.p += len;
    } else if (wire == 0) {
      if (!m.varint(&v)) return Status::Error(label + ": truncated varint");
    } else if (wire == 2) {
      if (!m.varint(&v) || v > uint64_t(m.end - m.p)) return Status::Error(label + ": bad length");
      m.p += v;
    } else if (wire == 5) {
      m.p += 4;
    } else if (wire == 1) {
      m.p += 8;
    } else {
      return Status::Errorf("%s: unsupported wire type %d in mesh", label.c_str(), wire);
    }
  }
  if (out->xyzuv.size() != 468 * 5 || out->tris.size() != 898 * 3)
    return Status::Errorf("%s: canonical mesh has %zu floats / %zu indices, expected %d / %d", label.c_str(),
                          out->xyzuv.size(), out->tris.size(), 468 * 5, 898 * 3);
  for (int32_t i : out->tris)
    if (i < 0 || i >= 468) return Status::Error(label + ": face index out of range");
  return Status::Ok();
}

Status loader_js_offsets(const std::string& js, const std::string& name, uint64_t* start, uint64_t* end) {
  const size_t k = js.find(name + "\"");
  if (k == std::string::npos) return Status::Error("loader js: no entry for '" + name + "'");
  const size_t s = js.find("\"start\":", k), e = js.find("\"end\":", k);
  if (s == std::string::npos || e == std::string::npos) return Status::Error("loader js: no start/end for " + name);
  *start = std::strtoull(js.c_str() + s + 8, nullptr, 10);
  *end = std::strtoull(js.c_str() + e + 6, nullptr, 10);
  if (*end <= *start) return Status::Error("loader js: empty range for " + name);
  return Status::Ok();
}

// ------------------------------------------------------------------------------------------ BVH
Status bvh_read(const std::string& text, const std::string& label, Bvh* out) {
  *out = Bvh();
  std::vector<std::string> tok;
  {
    size_t i = 0;
    const size_t motion = text.find("MOTION");
    if (motion == std::string::npos) return Status::Error(label + ": no MOTION section");
    while (i < motion) {
      while (i < motion && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
      size_t j = i;
      while (j < motion && !std::isspace(static_cast<unsigned char>(text[j]))) ++j;
      if (j > i) tok.emplace_back(text.substr(i, j - i));
      i = j;
    }
    std::vector<int> stack;
    int pending_parent = -1;
    for (size_t t = 0; t < tok.size(); ++t) {
      const std::string& w = tok[t];
      if (w == "ROOT" || w == "JOINT" || w == "End") {
        if (t + 1 >= tok.size()) return Status::Error(label + ": truncated hierarchy");
        BvhJoint j;
        j.name = w == "End" ? "End" : tok[t + 1];
        j.end_site = w == "End";
        j.parent = stack.empty() ? -1 : stack.back();
        out->joints.push_back(j);
        pending_parent = int(out->joints.size()) - 1;
        ++t;
        if (out->joints.size() > 1000) return Status::Error(label + ": too many joints");
      } else if (w == "{") {
        if (pending_parent < 0) return Status::Error(label + ": '{' without a joint");
        stack.push_back(pending_parent);
        pending_parent = -1;
      } else if (w == "}") {
        if (stack.empty()) return Status::Error(label + ": unbalanced '}'");
        stack.pop_back();
      } else if (w == "OFFSET") {
        if (stack.empty() || t + 3 >= tok.size()) return Status::Error(label + ": bad OFFSET");
        for (int a = 0; a < 3; ++a) out->joints[stack.back()].offset[a] = std::atof(tok[t + 1 + a].c_str());
        t += 3;
      } else if (w == "CHANNELS") {
        if (stack.empty() || t + 1 >= tok.size()) return Status::Error(label + ": bad CHANNELS");
        BvhJoint& j = out->joints[stack.back()];
        j.num_channels = std::atoi(tok[t + 1].c_str());
        if (j.num_channels < 0 || j.num_channels > 6 || t + 1 + j.num_channels >= tok.size())
          return Status::Error(label + ": bad channel count in " + j.name);
        j.channel_first = out->num_channels;
        for (int c = 0; c < j.num_channels; ++c) {
          const std::string& cn = tok[t + 2 + c];
          int kind = -1;
          static const char* names[6] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
          for (int q = 0; q < 6; ++q)
            if (cn == names[q]) kind = q;
          if (kind < 0) return Status::Error(label + ": unknown channel " + cn);
          j.channel_kind[c] = kind;
        }
        out->num_channels += j.num_channels;
        t += 1 + j.num_channels;
      }
    }
    if (!stack.empty()) return Status::Error(label + ": unbalanced hierarchy");
    const char* p = text.c_str() + motion;
    const char* fr = std::strstr(p, "Frames:");
    const char* ft = std::strstr(p, "Frame Time:");
    if (!fr || !ft) return Status::Error(label + ": no Frames / Frame Time");
    out->num_frames = std::atoi(fr + 7);
    out->frame_time = std::atof(ft + 11);
    if (out->num_frames <= 0 || out->num_frames > 1000000) return Status::Error(label + ": bad frame count");
    const char* q = std::strchr(ft, '\n');
    if (!q) return Status::Error(label + ": no motion data");
    const size_t want = size_t(out->num_frames) * size_t(out->num_channels);
    out->values.reserve(want);
    const char* end = text.c_str() + text.size();
    while (q < end && out->values.size() < want) {
      char* r = nullptr;
      const double v = std::strtod(q, &r);
      if (r == q) break;
      out->values.push_back(v);
      q = r;
    }
    if (out->values.size() != want)
      return Status::Errorf("%s: %zu motion values, expected %zu (%d frames x %d channels)", label.c_str(),
                            out->values.size(), want, out->num_frames, out->num_channels);
  }
  return Status::Ok();
}

namespace {
void rot_axis(int axis, double deg, double* R) {
  const double a = deg * 3.14159265358979323846 / 180.0, c = std::cos(a), s = std::sin(a);
  for (int i = 0; i < 9; ++i) R[i] = (i % 4 == 0) ? 1 : 0;
  const int i1 = (axis + 1) % 3, i2 = (axis + 2) % 3;
  R[i1 * 3 + i1] = c;
  R[i1 * 3 + i2] = -s;
  R[i2 * 3 + i1] = s;
  R[i2 * 3 + i2] = c;
}
void mul3(const double* A, const double* B, double* C) {
  double T[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) T[i * 3 + j] = A[i * 3] * B[j] + A[i * 3 + 1] * B[3 + j] + A[i * 3 + 2] * B[6 + j];
  std::memcpy(C, T, sizeof T);
}
}  // namespace

void bvh_pose(const Bvh& b, int f, std::vector<double>* rot9, std::vector<double>* pos3) {
  const size_t nj = b.joints.size();
  rot9->assign(nj * 9, 0);
  pos3->assign(nj * 3, 0);
  const double* vals = &b.values[size_t(f) * b.num_channels];
  for (size_t j = 0; j < nj; ++j) {
    const BvhJoint& J = b.joints[j];
    double L[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, tr[3] = {0, 0, 0};
    for (int c = 0; c < J.num_channels; ++c) {  // channels apply left to right: R = R_c0 R_c1 R_c2
      const int k = J.channel_kind[c];
      const double v = vals[J.channel_first + c];
      if (k < 3) {
        tr[k] = v;
      } else {
        double R[9];
        rot_axis(k - 3, v, R);
        mul3(L, R, L);
      }
    }
    double* G = &(*rot9)[j * 9];
    double* P = &(*pos3)[j * 3];
    if (J.parent < 0) {
      std::memcpy(G, L, sizeof L);
      for (int a = 0; a < 3; ++a) P[a] = J.offset[a] + tr[a];
    } else {
      const double* PG = &(*rot9)[size_t(J.parent) * 9];
      const double* PP = &(*pos3)[size_t(J.parent) * 3];
      mul3(PG, L, G);
      for (int a = 0; a < 3; ++a)
        P[a] = PP[a] + PG[a * 3] * J.offset[0] + PG[a * 3 + 1] * J.offset[1] + PG[a * 3 + 2] * J.offset[2];
    }
  }
}

}  // namespace wt
