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
// reader: a small recursive-descent JSON parser (objects, arrays, numbers, strings, literals)

namespace {
struct JVal {
  enum Type { kNull, kBool, kNum, kStr, kArr, kObj } type = kNull;
  double num = 0;
  bool b = false;
  std::string str;
  std::vector<JVal> arr;
  std::vector<std::pair<std::string, JVal>> obj;
  const JVal* get(const char* key) const {
    for (const auto& kv : obj)
      if (kv.first == key) return &kv.second;
    return nullptr;
  }
};

struct Parser {
  const char* p;
  const char* end;
  std::string err;
  int depth = 0;
  void ws() {
    while (p < end && (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t')) ++p;
  }
  bool fail(const char* what) {
    if (err.empty()) err = what;
    return false;
  }
  bool value(JVal* v) {
    ws();
    if (p >= end) return fail("unexpected end of text");
    if (++depth > 64) return fail("nesting deeper than 64");
    bool ok = true;
    if (*p == '{') {
      v->type = JVal::kObj;
      ++p;
      ws();
      if (p < end && *p == '}') {
        ++p;
      } else {
        for (;;) {
          ws();
          JVal key;
          if (p >= end || *p != '"' || !string(&key.str)) {
            ok = fail("expected a string key");
            break;
          }
          ws();
          if (p >= end || *p != ':') {
            ok = fail("expected ':'");
            break;
          }
          ++p;
          v->obj.emplace_back(key.str, JVal());
          if (!value(&v->obj.back().second)) {
            ok = false;
            break;
          }
          ws();
          if (p < end && *p == ',') {
            ++p;
            continue;
          }
          if (p < end && *p == '}') {
            ++p;
            break;
          }
          ok = fail("expected ',' or '}'");
          break;
        }
      }
    } else if (*p == '[') {
      v->type = JVal::kArr;
      ++p;
      ws();
      if (p < end && *p == ']') {
        ++p;
      } else {
        for (;;) {
          v->arr.emplace_back();
          if (!value(&v->arr.back())) {
            ok = false;
            break;
          }
          ws();
          if (p < end && *p == ',') {
            ++p;
            continue;
          }
          if (p < end && *p == ']') {
            ++p;
            break;
          }
          ok = fail("expected ',' or ']'");
          break;
        }
      }
    } else if (*p == '"') {
      v->type = JVal::kStr;
      ok = string(&v->str);
    } else if (end - p >= 4 && !std::strncmp(p, "true", 4)) {
      v->type = JVal::kBool;
      v->b = true;
      p += 4;
    } else if (end - p >= 5 && !std::strncmp(p, "false", 5)) {
      v->type = JVal::kBool;
      p += 5;
    } else if (end - p >= 4 && !std::strncmp(p, "null", 4)) {
      p += 4;
    } else {
      char buf[64];
      size_t n = 0;
      while (p + n < end && n < sizeof buf - 1 && std::strchr("+-0123456789.eE", p[n])) ++n;
      if (n == 0) {
        ok = fail("unexpected character");
      } else {
        std::memcpy(buf, p, n);
        buf[n] = 0;
        char* e = nullptr;
        v->type = JVal::kNum;
        v->num = std::strtod(buf, &e);
        if (e != buf + n) ok = fail("malformed number");
        p += n;
      }
    }
    --depth;
    return ok;
  }
  bool string(std::string* s) {
    ++p;  // opening quote
    while (p < end && *p != '"') {
      if (*p == '\\') {
        ++p;
        if (p >= end) break;
      }
      s->push_back(*p++);
    }
    if (p >= end) return fail("unterminated string");
    ++p;
    return true;
  }
};

struct Reader {
  const char* label;
  std::string err;
  bool need(const JVal* v, JVal::Type t, const char* what) {
    if (v && v->type == t) return true;
    if (err.empty()) err = std::string("'") + what + "' missing or of the wrong type";
    return false;
  }
  bool number(const JVal* o, const char* key, float* out) {
    const JVal* v = o->get(key);
    if (!need(v, JVal::kNum, key)) return false;
    *out = float(v->num);
    return true;
  }
  bool flag(const JVal* o, const char* key, bool* out) {
    const JVal* v = o->get(key);
    if (!need(v, JVal::kBool, key)) return false;
    *out = v->b;
    return true;
  }
  // rows x 3 numbers
  bool rows3(const JVal* o, const char* key, int rows, float* out) {
    const JVal* v = o->get(key);
    if (!need(v, JVal::kArr, key)) return false;
    if (int(v->arr.size()) != rows) {
      err = std::string("'") + key + "' has " + std::to_string(v->arr.size()) + " rows, expected " + std::to_string(rows);
      return false;
    }
    for (int i = 0; i < rows; ++i) {
      const JVal& r = v->arr[i];
      if (r.type != JVal::kArr || r.arr.size() != 3) {
        err = std::string("'") + key + "' row " + std::to_string(i) + " is not 3 numbers";
        return false;
      }
      for (int c = 0; c < 3; ++c) {
        if (r.arr[c].type != JVal::kNum) {
          err = std::string("'") + key + "' row " + std::to_string(i) + " is not 3 numbers";
          return false;
        }
        out[3 * i + c] = float(r.arr[c].num);
      }
    }
    return true;
  }
  bool parts(const JVal* o, int n, const PartPair* list, Orientation* out) {
    const JVal* v = o->get("parts");
    if (!need(v, JVal::kArr, "parts")) return false;
    if (int(v->arr.size()) != n) {
      err = "'parts' has " + std::to_string(v->arr.size()) + " entries, expected " + std::to_string(n);
      return false;
    }
    for (int i = 0; i < n; ++i) {
      const JVal& e = v->arr[i];
      const JVal* name = e.get("name");
      if (!need(name, JVal::kStr, "parts.name")) return false;
      if (name->str != list[i].name) {
        err = "part " + std::to_string(i) + " is '" + name->str + "', expected '" + list[i].name + "'";
        return false;
      }
      float d[3];
      const JVal* dir = e.get("dir");
      if (!need(dir, JVal::kArr, "parts.dir") || dir->arr.size() != 3) {
        if (err.empty()) err = "parts.dir is not 3 numbers";
        return false;
      }
      for (int c = 0; c < 3; ++c) {
        if (!need(&dir->arr[c], JVal::kNum, "parts.dir")) return false;
        d[c] = float(dir->arr[c].num);
      }
      out[i].x = d[0];
      out[i].y = d[1];
      out[i].z = d[2];
      if (!number(&e, "conf", &out[i].conf)) return false;
    }
    return true;
  }
  bool hand(const JVal* h, HandMeasurements* out) {
    if (!need(h, JVal::kObj, "hand")) return false;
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
  Parser ps{text.data(), text.data() + text.size(), {}};
  JVal root;
  if (!ps.value(&root))
    return Status::Errorf("%s: JSON parse error at byte %lld: %s", label, (long long)(ps.p - text.data()),
                          ps.err.c_str());
  Reader rd{label, {}};
  auto bad = [&]() { return Status::Errorf("%s: %s", label, rd.err.c_str()); };
  if (!rd.need(&root, JVal::kObj, "top level")) return bad();
  const JVal* schema = root.get("schema");
  if (!rd.need(schema, JVal::kStr, "schema")) return bad();
  if (schema->str != "mtc.measurements/1")
    return Status::Errorf("%s: schema '%s', expected 'mtc.measurements/1'", label, schema->str.c_str());
  float f = 0;
  if (!rd.number(&root, "frame", &f)) return bad();
  out->frame = int(f);
  if (!rd.number(&root, "width", &f)) return bad();
  out->width = int(f);
  if (!rd.number(&root, "height", &f)) return bad();
  out->height = int(f);
  const JVal* body = root.get("body");
  if (!rd.need(body, JVal::kObj, "body")) return bad();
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
  const JVal* hands = root.get("hands");
  if (!rd.need(hands, JVal::kObj, "hands")) return bad();
  if (!rd.hand(hands->get("left"), &out->hand[0]) || !rd.hand(hands->get("right"), &out->hand[1])) return bad();
  const JVal* face = root.get("face");
  if (!rd.need(face, JVal::kObj, "face")) return bad();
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
