// measure/holistic_fixture.cpp — see holistic_fixture.h.
#include "measure/holistic_fixture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace mtc {
namespace measure {

Status load_holistic_frames(const std::string& path, HolisticFrame* out, int max, int* count) {
  if (count) *count = 0;
  std::ifstream in(path);
  if (!in) return Status::Errorf("%s: cannot open (run tools/holistic_peer/run.sh to produce it)", path.c_str());
  std::string line;
  int n = -1, lineno = 0;
  auto bad = [&](const char* what) { return Status::Errorf("%s:%d: %s", path.c_str(), lineno, what); };
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    char name[512];
    int w, h;
    float ms, tracked = 0;
    const int got = std::sscanf(line.c_str(), "frame %511s %d %d %f %f", name, &w, &h, &ms, &tracked);
    if (got >= 4 && line.compare(0, 6, "frame ") == 0) {
      if (n + 1 >= max) break;
      ++n;
      HolisticFrame& f = out[n];
      f.name = name;
      f.width = w;
      f.height = h;
      f.send_ms = ms;
      f.tracked_ms = got == 5 ? tracked : 0.f;
      f.pose_n = f.face_n = f.hand_n[0] = f.hand_n[1] = 0;
      f.has_detection = f.has_roi = false;
      continue;
    }
    if (n < 0) return bad("data before the first 'frame' line");
    HolisticFrame& f = out[n];
    if (line.compare(0, 15, "pose_detection ") == 0) {
      Vec2* k = f.detection_kp;
      if (std::sscanf(line.c_str() + 15, "%f %f %f %f %f", &f.detection_score, &k[0].x, &k[0].y, &k[1].x, &k[1].y) != 5)
        return bad("pose_detection: expected 5 numbers");
      f.has_detection = true;
      continue;
    }
    if (line.compare(0, 9, "pose_roi ") == 0) {
      RotatedRect& r = f.next_roi;
      if (std::sscanf(line.c_str() + 9, "%f %f %f %f %f", &r.cx, &r.cy, &r.w, &r.h, &r.rotation) != 5)
        return bad("pose_roi: expected 5 numbers");
      f.has_roi = true;
      continue;
    }
    char part[32];
    int k;
    if (std::sscanf(line.c_str(), "%31s %d", part, &k) != 2) return bad("expected '<part> <count>'");
    float(*rows)[4] = nullptr;
    int cap = 0;
    if (!std::strcmp(part, "pose")) { rows = f.pose; cap = kBodyCount; f.pose_n = k; }
    else if (!std::strcmp(part, "pose_world")) { rows = f.pose_world; cap = kBodyCount; }
    else if (!std::strcmp(part, "left_hand")) { rows = f.hand[0]; cap = kHandCount; f.hand_n[0] = k; }
    else if (!std::strcmp(part, "right_hand")) { rows = f.hand[1]; cap = kHandCount; f.hand_n[1] = k; }
    else if (!std::strcmp(part, "face")) { rows = f.face; cap = kFaceCount; f.face_n = k; }
    else return bad("unknown part name");
    if (k != 0 && k != cap) return bad("part count is neither 0 nor the net's landmark count");
    for (int i = 0; i < k; ++i) {
      ++lineno;
      if (!std::getline(in, line)) return bad("file ends inside a part");
      if (std::sscanf(line.c_str(), "%f %f %f %f", &rows[i][0], &rows[i][1], &rows[i][2], &rows[i][3]) != 4)
        return bad("expected 4 numbers");
    }
  }
  if (n < 0) return Status::Errorf("%s: no 'frame' block", path.c_str());
  if (count) *count = n + 1;
  return Status::Ok();
}

namespace {
float box_max_side(const float (*r)[4], int n) {
  float x0 = 1e30f, x1 = -1e30f, y0 = 1e30f, y1 = -1e30f;
  for (int i = 0; i < n; ++i) {
    x0 = std::min(x0, r[i][0]);
    x1 = std::max(x1, r[i][0]);
    y0 = std::min(y0, r[i][1]);
    y1 = std::max(y1, r[i][1]);
  }
  return std::max(x1 - x0, y1 - y0);
}
}  // namespace

Agreement compare_with_holistic(const Measurements& m, const HolisticFrame& f, float vis) {
  Agreement a;
  auto differ = [&](const char* what, bool ours, bool theirs) {
    if (ours == theirs) return;
    a.same_found = false;
    a.found_note += std::string(what) + (ours ? ": found by mtc only; " : ": found by the peer only; ");
  };
  differ("body", m.body_found, f.pose_n > 0);
  differ("left hand", m.hand[0].found, f.hand_n[0] > 0);
  differ("right hand", m.hand[1].found, f.hand_n[1] > 0);
  differ("face", m.face_found, f.face_n > 0);
  if (m.body_found && f.pose_n > 0) {
    double s = 0;
    float y0 = 1e30f, y1 = -1e30f;
    for (int i = 0; i < kBodyCount; ++i) {
      if (f.pose[i][3] >= vis) {
        y0 = std::min(y0, f.pose[i][1]);
        y1 = std::max(y1, f.pose[i][1]);
      }
      if (f.pose[i][3] < vis || m.body[i].conf < vis) continue;
      s += std::hypot(m.body[i].x - f.pose[i][0], m.body[i].y - f.pose[i][1]);
      ++a.body_n;
    }
    a.body_mean_px = a.body_n ? float(s / a.body_n) : 0.f;
    a.body_box_h = y1 > y0 ? y1 - y0 : 0.f;
  }
  for (int side = 0; side < 2; ++side) {
    if (!m.hand[side].found || f.hand_n[side] == 0) continue;
    double s = 0;
    for (int i = 0; i < kHandCount; ++i)
      s += std::hypot(m.hand[side].kp[i].x - f.hand[side][i][0], m.hand[side].kp[i].y - f.hand[side][i][1]);
    a.hand_n[side] = kHandCount;
    a.hand_mean_px[side] = float(s / kHandCount);
    a.hand_box[side] = box_max_side(f.hand[side], kHandCount);
  }
  if (m.face_found && f.face_n > 0) {
    double s = 0;
    for (int i = 0; i < kFaceCount; ++i) s += std::hypot(m.face[i].x - f.face[i][0], m.face[i].y - f.face[i][1]);
    a.face_mean_px = float(s / kFaceCount);
    a.face_box = box_max_side(f.face, kFaceCount);
  }
  return a;
}

}  // namespace measure
}  // namespace mtc
