// measure/measurements.cpp — part lists, orientations (Eq. 3.1), JSON writer/reader.
//
// JSON schema "mtc.measurements/1" (one object per frame; units as in measurements.h):
// {
//   "schema": "mtc.measurements/1", "frame": int, "width": int, "height": int,
//   "body": {"found": bool, "flag": num,                    when found also:
//            "keypoints": [[x_px, y_px, conf] x 35],        order: BlazePose 33, mid-shoulder, mid-hip
//            "world": [[x_m, y_m, z_m] x 35],               hip-centred, camera axes
//            "parts": [{"name": str, "parent": int, "child": int, "dir": [x,y,z], "conf": num} x 16]},
//   "hands": {"left": HAND, "right": HAND},                 the subject's own sides
//     HAND = {"found": bool, "flag": num, "handedness": num, "handedness_agrees": bool,  found:
//             "keypoints": [[x_px, y_px, conf] x 21], "world": [[x_m,y_m,z_m] x 21],
//             "parts": [{"name", "parent", "child", "dir", "conf"} x 20]}
//   "feet": {"left": {"heel": [x,y,conf], "toe": [x,y,conf]}, "right": {...}}   (when body found)
//   "face": {"found": bool, "flag": num,                    when found also:
//            "landmarks": [[x_px, y_px, z_px] x 468]}       conf of each = flag
// }
#include "measure/measurements.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "core/json.h"

namespace mtc {
namespace measure {

// (parent, child) pairs; keypoint ids are BodyKp / BlazePose indices. Order is part of the schema.
const PartPair kBodyParts[kNumBodyParts] = {
    {kMidHip, kMidShoulder, "torso"},                  // pelvis -> neck
    {kMidShoulder, kNose, "neck_head"},                // neck -> nose (head direction)
    {kMidShoulder, kLeftShoulder, "left_shoulder"},    // neck -> left shoulder
    {kMidShoulder, kRightShoulder, "right_shoulder"},  // neck -> right shoulder
    {kLeftShoulder, kLeftElbow, "left_upper_arm"},
    {kRightShoulder, kRightElbow, "right_upper_arm"},
    {kLeftElbow, kLeftWrist, "left_lower_arm"},
    {kRightElbow, kRightWrist, "right_lower_arm"},
    {kMidHip, kLeftHip, "left_hip"},    // pelvis -> left hip
    {kMidHip, kRightHip, "right_hip"},  // pelvis -> right hip
    {kLeftHip, kLeftKnee, "left_upper_leg"},
    {kRightHip, kRightKnee, "right_upper_leg"},
    {kLeftKnee, kLeftAnkle, "left_lower_leg"},
    {kRightKnee, kRightAnkle, "right_lower_leg"},
    {kLeftAnkle, kLeftFootIndex, "left_foot"},    // ankle -> big toe
    {kRightAnkle, kRightFootIndex, "right_foot"},
};

const PartPair kHandParts[kNumHandParts] = {
    {kWrist, kThumbCmc, "thumb_0"},     {kThumbCmc, kThumbMcp, "thumb_1"},     {kThumbMcp, kThumbIp, "thumb_2"},
    {kThumbIp, kThumbTip, "thumb_3"},   {kWrist, kIndexMcp, "index_0"},        {kIndexMcp, kIndexPip, "index_1"},
    {kIndexPip, kIndexDip, "index_2"},  {kIndexDip, kIndexTip, "index_3"},     {kWrist, kMiddleMcp, "middle_0"},
    {kMiddleMcp, kMiddlePip, "middle_1"}, {kMiddlePip, kMiddleDip, "middle_2"}, {kMiddleDip, kMiddleTip, "middle_3"},
    {kWrist, kRingMcp, "ring_0"},       {kRingMcp, kRingPip, "ring_1"},        {kRingPip, kRingDip, "ring_2"},
    {kRingDip, kRingTip, "ring_3"},     {kWrist, kPinkyMcp, "pinky_0"},        {kPinkyMcp, kPinkyPip, "pinky_1"},
    {kPinkyPip, kPinkyDip, "pinky_2"},  {kPinkyDip, kPinkyTip, "pinky_3"},
};

void Measurements::clear_body() {
  body_found = false;
  body_flag = 0;
  for (auto& k : body) k = Keypoint();
  for (auto& p : body_part) p = Orientation();
  for (auto& w : body_world) w = Point3();
  for (auto& f : foot) f = FootMeasurements();
}
void Measurements::clear_hand(int side) { hand[side] = HandMeasurements(); }
void Measurements::clear_face() {
  face_found = false;
  face_flag = 0;
  for (auto& k : face) k = Keypoint();
  for (auto& z : face_z) z = 0;
}
void Measurements::clear() {
  clear_body();
  clear_hand(0);
  clear_hand(1);
  clear_face();
}

// Eq. 3.1: P̂_(m,n) = (X_n - X_m) / |X_n - X_m|
static Orientation unit_direction(const Point3& a, const Point3& b, float conf) {
  Orientation o;
  const float dx = b.x - a.x, dy = b.y - a.y, dz = b.z - a.z;
  const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
  if (!(len > 1e-3f)) return o;
  o.x = dx / len;
  o.y = dy / len;
  o.z = dz / len;
  o.conf = conf;
  return o;
}

static Keypoint mid(const Keypoint& a, const Keypoint& b) {
  return {0.5f * (a.x + b.x), 0.5f * (a.y + b.y), std::fmin(a.conf, b.conf)};
}
static Point3 mid3(const Point3& a, const Point3& b) {
  return {0.5f * (a.x + b.x), 0.5f * (a.y + b.y), 0.5f * (a.z + b.z)};
}

void finish_body(Measurements* m) {
  m->body[kMidShoulder] = mid(m->body[kLeftShoulder], m->body[kRightShoulder]);
  m->body[kMidHip] = mid(m->body[kLeftHip], m->body[kRightHip]);
  m->body_world[kMidShoulder] = mid3(m->body_world[kLeftShoulder], m->body_world[kRightShoulder]);
  m->body_world[kMidHip] = mid3(m->body_world[kLeftHip], m->body_world[kRightHip]);
  for (int i = 0; i < kNumBodyParts; ++i) {
    const PartPair& p = kBodyParts[i];
    m->body_part[i] = unit_direction(m->body_world[p.parent], m->body_world[p.child],
                                     std::fmin(m->body[p.parent].conf, m->body[p.child].conf));
  }
  m->foot[0].heel = m->body[kLeftHeel];
  m->foot[0].toe = m->body[kLeftFootIndex];
  m->foot[1].heel = m->body[kRightHeel];
  m->foot[1].toe = m->body[kRightFootIndex];
}

void finish_hand(HandMeasurements* h) {
  for (int i = 0; i < kNumHandParts; ++i) {
    const PartPair& p = kHandParts[i];
    h->part[i] = unit_direction(h->world[p.parent], h->world[p.child], std::fmin(h->kp[p.parent].conf, h->kp[p.child].conf));
  }
}

// ---------------------------------------------------------------------------------------------
// writer

namespace {
struct Out {
  std::string s;
  void raw(const char* t) { s += t; }
  void num(double v) {
    char b[32];
    if (!std::isfinite(v)) v = 0;
    std::snprintf(b, sizeof b, "%.7g", v);
    s += b;
  }
  void boolean(bool v) { s += v ? "true" : "false"; }
  void kp(const Keypoint& k) {
    raw("[");
    num(k.x);
    raw(",");
    num(k.y);
    raw(",");
    num(k.conf);
    raw("]");
  }
  void p3(float x, float y, float z) {
    raw("[");
    num(x);
    raw(",");
    num(y);
    raw(",");
    num(z);
    raw("]");
  }
  void parts(const PartPair* list, const Orientation* o, int n) {
    raw("\"parts\":[");
    for (int i = 0; i < n; ++i) {
      if (i) raw(",");
      raw("{\"name\":\"");
      raw(list[i].name);
      raw("\",\"parent\":");
      num(list[i].parent);
      raw(",\"child\":");
      num(list[i].child);
      raw(",\"dir\":");
      p3(o[i].x, o[i].y, o[i].z);
      raw(",\"conf\":");
      num(o[i].conf);
      raw("}");
    }
    raw("]");
  }
  void hand(const HandMeasurements& h) {
    raw("{\"found\":");
    boolean(h.found);
    raw(",\"flag\":");
    num(h.flag);
    raw(",\"handedness\":");
    num(h.handedness);
    raw(",\"handedness_agrees\":");
    boolean(h.handedness_agrees);
    if (h.found) {
      raw(",\"keypoints\":[");
      for (int i = 0; i < kHandCount; ++i) {
        if (i) raw(",");
        kp(h.kp[i]);
      }
      raw("],\"world\":[");
      for (int i = 0; i < kHandCount; ++i) {
        if (i) raw(",");
        p3(h.world[i].x, h.world[i].y, h.world[i].z);
      }
      raw("],");
      parts(kHandParts, h.part, kNumHandParts);
    }
    raw("}");
  }
};
}  // namespace

std::string to_json(const Measurements& m) {
  Out o;
  o.s.reserve(m.face_found ? 24000 : 8000);
  o.raw("{\"schema\":\"mtc.measurements/1\",\"frame\":");
  o.num(m.frame);
  o.raw(",\"width\":");
  o.num(m.width);
  o.raw(",\"height\":");
  o.num(m.height);
  o.raw(",\n\"body\":{\"found\":");
  o.boolean(m.body_found);
  o.raw(",\"flag\":");
  o.num(m.body_flag);
  if (m.body_found) {
    o.raw(",\"keypoints\":[");
    for (int i = 0; i < kBodyKpCount; ++i) {
      if (i) o.raw(",");
      o.kp(m.body[i]);
    }
    o.raw("],\"world\":[");
    for (int i = 0; i < kBodyKpCount; ++i) {
      if (i) o.raw(",");
      o.p3(m.body_world[i].x, m.body_world[i].y, m.body_world[i].z);
    }
    o.raw("],\n");
    o.parts(kBodyParts, m.body_part, kNumBodyParts);
  }
  o.raw("},\n\"hands\":{\"left\":");
  o.hand(m.hand[0]);
  o.raw(",\n\"right\":");
  o.hand(m.hand[1]);
  o.raw("}");
  if (m.body_found) {
    o.raw(",\n\"feet\":{");
    for (int s = 0; s < 2; ++s) {
      o.raw(s ? ",\"right\":{\"heel\":" : "\"left\":{\"heel\":");
      o.kp(m.foot[s].heel);
      o.raw(",\"toe\":");
      o.kp(m.foot[s].toe);
      o.raw("}");
    }
    o.raw("}");
  }
  o.raw(",\n\"face\":{\"found\":");
  o.boolean(m.face_found);
  o.raw(",\"flag\":");
  o.num(m.face_flag);
  if (m.face_found) {
    o.raw(",\"landmarks\":[");
    for (int i = 0; i < kFaceCount; ++i) {
      if (i) o.raw(",");
      o.p3(m.face[i].x, m.face[i].y, m.face_z[i]);
    }
    o.raw("]");
  }
  o.raw("}}\n");
  return o.s;
}

// ---------------------------------------------------------------------------------------------
// reader: the document parsed by core/json (strict, bounded), then checked field by field

namespace {
struct Reader {
  std::string err;
  bool need(const Json* v, Json::Type t, const char* what) {
    if (v && v->type() == t) return true;
    if (err.empty()) err = std::string("'") + what + "' missing or of the wrong type";
    return false;
  }
  bool number(const Json* o, const char* key, float* out) {
    const Json* v = o->find(key);
    if (!need(v, Json::Type::Number, key)) return false;
    *out = float(v->as_double());
    return true;
  }
  bool flag(const Json* o, const char* key, bool* out) {
    const Json* v = o->find(key);
    if (!need(v, Json::Type::Bool, key)) return false;
    *out = v->as_bool();
    return true;
  }
  // rows x 3 numbers
  bool rows3(const Json* o, const char* key, int rows, float* out) {
    const Json* v = o->find(key);
    if (!need(v, Json::Type::Array, key)) return false;
    if (int(v->size()) != rows) {
      err = std::string("'") + key + "' has " + std::to_string(v->size()) + " rows, expected " + std::to_string(rows);
      return false;
    }
    for (int i = 0; i < rows; ++i) {
      const Json& r = (*v)[size_t(i)];
      bool ok = r.is_array() && r.size() == 3;
      for (size_t c = 0; ok && c < 3; ++c) ok = r[c].is_number();
      if (!ok) {
        err = std::string("'") + key + "' row " + std::to_string(i) + " is not 3 numbers";
        return false;
      }
      for (int c = 0; c < 3; ++c) out[3 * i + c] = float(r[size_t(c)].as_double());
    }
    return true;
  }
  bool parts(const Json* o, int n, const PartPair* list, Orientation* out) {
    const Json* v = o->find("parts");
    if (!need(v, Json::Type::Array, "parts")) return false;
    if (int(v->size()) != n) {
      err = "'parts' has " + std::to_string(v->size()) + " entries, expected " + std::to_string(n);
      return false;
    }
    for (int i = 0; i < n; ++i) {
      const Json& e = (*v)[size_t(i)];
      const Json* name = e.find("name");
      if (!need(name, Json::Type::String, "parts.name")) return false;
      if (name->as_string() != list[i].name) {
        err = "part " + std::to_string(i) + " is '" + name->as_string() + "', expected '" + list[i].name + "'";
        return false;
      }
      const Json* dir = e.find("dir");
      if (!need(dir, Json::Type::Array, "parts.dir") || dir->size() != 3) {
        if (err.empty()) err = "parts.dir is not 3 numbers";
        return false;
      }
      float d[3];
      for (int c = 0; c < 3; ++c) {
        if (!need(&(*dir)[size_t(c)], Json::Type::Number, "parts.dir")) return false;
        d[c] = float((*dir)[size_t(c)].as_double());
      }
      out[i].x = d[0];
      out[i].y = d[1];
      out[i].z = d[2];
      if (!number(&e, "conf", &out[i].conf)) return false;
    }
    return true;
  }
  bool hand(const Json* h, HandMeasurements* out) {
    if (!need(h, Json::Type::Object, "hand")) return false;
    if (!flag(h, "found", &out->found) || !number(h, "flag", &out->flag) || !number(h, "handedness", &out->handedness) ||
        !flag(h, "handedness_agrees", &out->handedness_agrees))
      return false;
    if (!out->found) return true;
    float kp[3 * kHandCount], w[3 * kHandCount];
    if (!rows3(h, "keypoints", kHandCount, kp) || !rows3(h, "world", kHandCount, w)) return false;
    for (int i = 0; i < kHandCount; ++i) {
      out->kp[i] = {kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]};
      out->world[i] = {w[3 * i], w[3 * i + 1], w[3 * i + 2]};
    }
    return parts(h, kNumHandParts, kHandParts, out->part);
  }
};
}  // namespace

Status from_json(const std::string& text, const char* label, Measurements* out) {
  out->clear();
  Json root;
  const Status parsed = Json::parse(text, label, &root);
  if (!parsed.ok()) return parsed;
  Reader rd;
  auto bad = [&]() { return Status::Errorf("%s: %s", label, rd.err.c_str()); };
  if (!rd.need(&root, Json::Type::Object, "top level")) return bad();
  const Json* schema = root.find("schema");
  if (!rd.need(schema, Json::Type::String, "schema")) return bad();
  if (schema->as_string() != "mtc.measurements/1")
    return Status::Errorf("%s: schema '%s', expected 'mtc.measurements/1'", label, schema->as_string().c_str());
  float f = 0;
  if (!rd.number(&root, "frame", &f)) return bad();
  out->frame = int(f);
  if (!rd.number(&root, "width", &f)) return bad();
  out->width = int(f);
  if (!rd.number(&root, "height", &f)) return bad();
  out->height = int(f);
  const Json* body = root.find("body");
  if (!rd.need(body, Json::Type::Object, "body")) return bad();
  if (!rd.flag(body, "found", &out->body_found) || !rd.number(body, "flag", &out->body_flag)) return bad();
  if (out->body_found) {
    float kp[3 * kBodyKpCount], w[3 * kBodyKpCount];
    if (!rd.rows3(body, "keypoints", kBodyKpCount, kp) || !rd.rows3(body, "world", kBodyKpCount, w)) return bad();
    for (int i = 0; i < kBodyKpCount; ++i) {
      out->body[i] = {kp[3 * i], kp[3 * i + 1], kp[3 * i + 2]};
      out->body_world[i] = {w[3 * i], w[3 * i + 1], w[3 * i + 2]};
    }
    if (!rd.parts(body, kNumBodyParts, kBodyParts, out->body_part)) return bad();
    out->foot[0].heel = out->body[kLeftHeel];
    out->foot[0].toe = out->body[kLeftFootIndex];
    out->foot[1].heel = out->body[kRightHeel];
    out->foot[1].toe = out->body[kRightFootIndex];
  }
  const Json* hands = root.find("hands");
  if (!rd.need(hands, Json::Type::Object, "hands")) return bad();
  if (!rd.hand(hands->find("left"), &out->hand[0]) || !rd.hand(hands->find("right"), &out->hand[1])) return bad();
  const Json* face = root.find("face");
  if (!rd.need(face, Json::Type::Object, "face")) return bad();
  if (!rd.flag(face, "found", &out->face_found) || !rd.number(face, "flag", &out->face_flag)) return bad();
  if (out->face_found) {
    static_assert(kFaceCount == 468, "face mesh size");
    std::vector<float> lm(3 * kFaceCount);
    if (!rd.rows3(face, "landmarks", kFaceCount, lm.data())) return bad();
    for (int i = 0; i < kFaceCount; ++i) {
      out->face[i] = {lm[3 * i], lm[3 * i + 1], out->face_flag};
      out->face_z[i] = lm[3 * i + 2];
    }
  }
  return Status::Ok();
}

}  // namespace measure
}  // namespace mtc
