// measure/overlay.cpp — see overlay.h.
#include "measure/overlay.h"

#include <algorithm>
#include <cmath>

#include "measure/landmarks.h"

namespace mtc {
namespace measure {

namespace {
void put(ImageU8* img, int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= img->width() || y >= img->height()) return;
  uint8_t* p = &img->at(x, y, 0);
  p[0] = c.r;
  p[1] = c.g;
  p[2] = c.b;
}
}  // namespace

void draw_dot(ImageU8* img, Vec2 p, int r, Rgb c) {
  const int cx = int(std::floor(p.x)), cy = int(std::floor(p.y));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      if (dx * dx + dy * dy <= r * r) put(img, cx + dx, cy + dy, c);
}

void draw_line(ImageU8* img, Vec2 a, Vec2 b, Rgb c, int thick) {
  const float dx = b.x - a.x, dy = b.y - a.y;
  const float len = std::sqrt(dx * dx + dy * dy);
  if (!std::isfinite(len) || len > 1e5f) return;
  const int steps = std::max(1, int(std::ceil(len * 1.5f)));
  const int r = std::max(0, (thick - 1) / 2);
  for (int i = 0; i <= steps; ++i) {
    const float t = float(i) / float(steps);
    draw_dot(img, {a.x + t * dx, a.y + t * dy}, r, c);
  }
}

void draw_roi(ImageU8* img, const RotatedRect& r, Rgb c) {
  const Affine2 A = roi_to_affine(r, 1, 1);
  const Vec2 p[4] = {A.apply({0, 0}), A.apply({1, 0}), A.apply({1, 1}), A.apply({0, 1})};
  for (int i = 0; i < 4; ++i) draw_line(img, p[i], p[(i + 1) % 4], c, 1);
  draw_dot(img, A.apply({0.5f, 0.f}), 2, c);  // the ROI's "up" edge
}

void draw_measurements(ImageU8* img, const Measurements& m, float min_conf) {
  const int thick = std::max(1, img->width() / 300);
  auto kp = [](const Keypoint& k) { return Vec2{k.x, k.y}; };
  auto arrow = [&](Vec2 a, Vec2 b, const Orientation& o) {
    if (o.conf < min_conf) return;
    const float len = 0.5f * std::hypot(b.x - a.x, b.y - a.y);
    const Vec2 mid{0.5f * (a.x + b.x), 0.5f * (a.y + b.y)};
    const float z = std::max(-1.f, std::min(1.f, o.z));
    const Rgb col{uint8_t(z < 0 ? 255 : 255 * (1 - z)), uint8_t(255 * (1 - std::fabs(z))), uint8_t(z > 0 ? 255 : 255 * (1 + z))};
    draw_line(img, mid, {mid.x + o.x * len, mid.y + o.y * len}, col, thick);
    draw_dot(img, {mid.x + o.x * len, mid.y + o.y * len}, thick + 1, col);
  };
  if (m.face_found) {
    for (int i = 0; i < kFaceCount; ++i) put(img, int(m.face[i].x), int(m.face[i].y), {200, 200, 200});
    const int* groups[] = {kFaceOvalContour, kFaceLipsOuterContour, kFaceLeftEyeContour, kFaceRightEyeContour,
                           kFaceLeftEyebrowContour, kFaceRightEyebrowContour};
    for (const int* g : groups)
      for (int i = 0; g[i + 1] >= 0; ++i) draw_line(img, kp(m.face[g[i]]), kp(m.face[g[i + 1]]), {240, 240, 240}, 1);
  }
  if (m.body_found) {
    for (int i = 0; i < kNumBodyParts; ++i) {
      const PartPair& p = kBodyParts[i];
      if (m.body[p.parent].conf < min_conf || m.body[p.child].conf < min_conf) continue;
      draw_line(img, kp(m.body[p.parent]), kp(m.body[p.child]), {0, 255, 0}, thick);
    }
    for (int i = 0; i < kBodyKpCount; ++i)
      if (m.body[i].conf >= min_conf) draw_dot(img, kp(m.body[i]), thick + 1, {255, 0, 0});
    for (int i = 0; i < kNumBodyParts; ++i)
      arrow(kp(m.body[kBodyParts[i].parent]), kp(m.body[kBodyParts[i].child]), m.body_part[i]);
  }
  for (int side = 0; side < 2; ++side) {
    const HandMeasurements& h = m.hand[side];
    if (!h.found) continue;
    const Rgb col = side ? Rgb{0, 200, 255} : Rgb{255, 0, 255};  // right cyan, left magenta
    for (int i = 0; i < kNumHandParts; ++i) draw_line(img, kp(h.kp[kHandParts[i].parent]), kp(h.kp[kHandParts[i].child]), col, 1);
    for (int i = 0; i < kHandCount; ++i) draw_dot(img, kp(h.kp[i]), 1, col);
    for (int i = 0; i < kNumHandParts; ++i) arrow(kp(h.kp[kHandParts[i].parent]), kp(h.kp[kHandParts[i].child]), h.part[i]);
  }
}

}  // namespace measure
}  // namespace mtc
