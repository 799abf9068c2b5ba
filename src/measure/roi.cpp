// measure/roi.cpp — see roi.h.
#include "measure/roi.h"

#include <algorithm>
#include <cmath>

#include "measure/detector.h"
#include "measure/landmarks.h"

namespace mtc {
namespace measure {

namespace {
constexpr float kHalfPi = 1.57079632679489662f;

// Rotation that turns the direction a->b into the target direction (angles counter-clockwise on
// screen, image y down): target pi/2 = "up", 0 = "right".
float rotation_from(Vec2 a, Vec2 b, float target) {
  return normalize_radians(target - std::atan2(-(b.y - a.y), b.x - a.x));
}

// Bounding box of PTS in the frame rotated by ROT about the origin; returns the ROI whose centre
// is the box centre mapped back to the image.
RotatedRect rotated_bbox(const Vec2* pts, int n, float rot) {
  const float c = std::cos(rot), s = std::sin(rot);
  // ROI axes in the image: X = (c, s), Y = (-s, c); coordinates of p in that frame: (p.X, p.Y)
  float u0 = 1e30f, u1 = -1e30f, v0 = 1e30f, v1 = -1e30f;
  for (int i = 0; i < n; ++i) {
    const float u = pts[i].x * c + pts[i].y * s, v = -pts[i].x * s + pts[i].y * c;
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  const float um = 0.5f * (u0 + u1), vm = 0.5f * (v0 + v1);
  RotatedRect r;
  r.cx = um * c - vm * s;
  r.cy = um * s + vm * c;
  r.w = u1 - u0;
  r.h = v1 - v0;
  r.rotation = rot;
  return r;
}

// MediaPipe's RectTransformation: shift in the ROI's own axes (fractions of w/h), square on the
// long side, then scale.
RotatedRect transform_rect(RotatedRect r, float scale, float shift_x, float shift_y) {
  const float c = std::cos(r.rotation), s = std::sin(r.rotation);
  const float dx = shift_x * r.w, dy = shift_y * r.h;
  r.cx += dx * c - dy * s;
  r.cy += dx * s + dy * c;
  const float side = std::max(r.w, r.h);
  r.w = r.h = side * scale;
  return r;
}
}  // namespace

RotatedRect body_roi_from_alignment(Vec2 hip_centre, Vec2 scale_point) {
  return alignment_roi(hip_centre, scale_point, 1.25f);
}

RotatedRect hand_roi_from_body(Vec2 wrist, Vec2 index, Vec2 pinky) {
  const Vec2 m{(2.f * index.x + pinky.x) / 3.f, (2.f * index.y + pinky.y) / 3.f};
  const float dx = m.x - wrist.x, dy = m.y - wrist.y;
  const float d = std::sqrt(dx * dx + dy * dy);
  RotatedRect r;
  r.cx = wrist.x + kHandFromBodyCentre * dx;
  r.cy = wrist.y + kHandFromBodyCentre * dy;
  r.w = r.h = kHandFromBodySide * d;
  r.rotation = rotation_from(wrist, m, kHalfPi);
  return r;
}

RotatedRect hand_roi_from_hand(const Vec2* lm) {
  const Vec2 w = lm[kWrist];
  const Vec2 k{0.5f * (0.5f * (lm[kIndexMcp].x + lm[kRingMcp].x) + lm[kMiddleMcp].x),
               0.5f * (0.5f * (lm[kIndexMcp].y + lm[kRingMcp].y) + lm[kMiddleMcp].y)};
  // the box is over the palm and finger-base landmarks only (no DIPs or tips), as MediaPipe's
  // hand tracking ROI: wrist, thumb CMC/MCP/IP, and MCP + PIP of the four fingers
  static const int kPalm[12] = {kWrist, kThumbCmc, kThumbMcp, kThumbIp, kIndexMcp, kIndexPip,
                                kMiddleMcp, kMiddlePip, kRingMcp, kRingPip, kPinkyMcp, kPinkyPip};
  Vec2 palm[12];
  for (int i = 0; i < 12; ++i) palm[i] = lm[kPalm[i]];
  const RotatedRect box = rotated_bbox(palm, 12, rotation_from(w, k, kHalfPi));
  return transform_rect(box, 2.0f, 0.f, -0.1f);
}

RotatedRect face_roi_from_body(const Vec2* b) {
  const float rot = rotation_from(b[kRightEye], b[kLeftEye], 0.f);
  const RotatedRect box = rotated_bbox(b, kMouthRight + 1, rot);  // rows kNose .. kMouthRight
  return transform_rect(box, kFaceFromBodyScale, 0.f, 0.f);
}

RotatedRect face_roi_from_mesh(const Vec2* lm) {
  const float rot = rotation_from(lm[kFaceRightEyeOuterCorner], lm[kFaceLeftEyeOuterCorner], 0.f);
  float x0 = 1e30f, x1 = -1e30f, y0 = 1e30f, y1 = -1e30f;
  for (int i = 0; i < kFaceCount; ++i) {
    x0 = std::min(x0, lm[i].x);
    x1 = std::max(x1, lm[i].x);
    y0 = std::min(y0, lm[i].y);
    y1 = std::max(y1, lm[i].y);
  }
  RotatedRect r;
  r.cx = 0.5f * (x0 + x1);
  r.cy = 0.5f * (y0 + y1);
  r.w = x1 - x0;
  r.h = y1 - y0;
  r.rotation = rot;
  return transform_rect(r, 1.5f, 0.f, 0.f);
}

}  // namespace measure
}  // namespace mtc
