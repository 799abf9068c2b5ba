// Tests of src/measure: SSD anchors and decoding, weighted NMS, crop geometry and the bilinear
// warp (against analytic values), ROI rules, Measurements (orientations, JSON round trip and
// refusals), POF render/decode round trip with noise, and the MediaPipe Holistic reference
// fixtures (tools/holistic_peer/run.sh).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/prng.h"
#include "measure/decode.h"
#include "measure/detector.h"
#include "measure/geometry.h"
#include "measure/holistic_fixture.h"
#include "measure/landmarks.h"
#include "measure/measurements.h"
#include "measure/pof.h"
#include "measure/roi.h"
#include "measure/smoothing.h"
#include "measure/warp_impl.h"
#include "core/cpu.h"
#include "support.h"

using namespace mtc;
using namespace mtc::measure;

namespace {
constexpr float kPi = 3.14159265358979f;
// Tolerances (named, see DEVELOPING.md)
constexpr float kGeomEps = 1e-4f;       // px, float geometry
constexpr float kWarpEps = 1.5f / 255;  // value units: bilinear of a linear ramp is exact up to rounding
constexpr float kPofNoiseMaxDeg = 3.0f; // decoded-orientation error under sigma=0.3 field noise

float deg_between(const Orientation& a, const Orientation& b) {
  float d = a.x * b.x + a.y * b.y + a.z * b.z;
  d = std::fmax(-1.f, std::fmin(1.f, d));
  return std::acos(d) * 180.f / kPi;
}
}  // namespace

TEST_SUITE("measure") {

TEST_CASE("anchors: blazepose detector 224 gives 2254, palm 256 gives 2944, centres on the feature grid") {
  static Anchor a[kMaxAnchors];
  int n = 0;
  REQUIRE(generate_anchors(pose_detector_anchor_options(), a, &n).ok());
  CHECK(n == 28 * 28 * 2 + 14 * 14 * 2 + 7 * 7 * 6);
  CHECK(n == 2254);
  CHECK(a[0].cx == doctest::Approx(0.5 / 28).epsilon(1e-6));
  CHECK(a[1].cx == doctest::Approx(0.5 / 28).epsilon(1e-6));  // 2 anchors per cell at stride 8
  CHECK(a[2].cx == doctest::Approx(1.5 / 28).epsilon(1e-6));
  CHECK(a[2 * 28].cy == doctest::Approx(1.5 / 28).epsilon(1e-6));
  CHECK(a[1568].cx == doctest::Approx(0.5 / 14).epsilon(1e-6));  // first stride-16 anchor
  CHECK(a[1568 + 392].cx == doctest::Approx(0.5 / 7).epsilon(1e-6));  // stride 32: 6 per cell
  CHECK(a[1568 + 392 + 5].cx == doctest::Approx(0.5 / 7).epsilon(1e-6));
  CHECK(a[1568 + 392 + 6].cx == doctest::Approx(1.5 / 7).epsilon(1e-6));
  CHECK(a[n - 1].cx == doctest::Approx(6.5 / 7).epsilon(1e-6));
  CHECK(a[n - 1].cy == doctest::Approx(6.5 / 7).epsilon(1e-6));
  REQUIRE(generate_anchors(palm_detector_anchor_options(), a, &n).ok());
  CHECK(n == 2944);
  AnchorOptions bad;
  bad.strides[1] = 0;
  CHECK(!generate_anchors(bad, a, &n).ok());
}

TEST_CASE("decode: box and keypoints relative to the anchor, sigmoid score, threshold") {
  static Anchor a[kMaxAnchors];
  int n = 0;
  REQUIRE(generate_anchors(pose_detector_anchor_options(), a, &n).ok());
  std::vector<float> raw(size_t(n) * 13, 0.f);
  // row layout of blazepose-detector: [score, x, y, w, h, kp0 x, kp0 y, ...]
  for (int i = 0; i < n; ++i) raw[size_t(i) * 13] = -20.f;  // background
  const int i0 = 300;
  float* r = &raw[size_t(i0) * 13] + 1;  // box + keypoints
  float* logit = &raw[size_t(i0) * 13];
  r[0] = 11.2f;  // dx px
  r[1] = -22.4f;
  r[2] = 44.8f;  // w px
  r[3] = 89.6f;
  for (int k = 0; k < 4; ++k) {
    r[4 + 2 * k] = 2.24f * float(k + 1);
    r[5 + 2 * k] = -2.24f * float(k + 1);
  }
  *logit = 2.0f;
  Detection d[kMaxDetections];
  int m = 0;
  DecodeOptions o;
  REQUIRE(decode_detections(raw.data(), a, n, o, d, &m).ok());
  REQUIRE(m == 1);
  const float cx = a[i0].cx + 0.05f, cy = a[i0].cy - 0.1f;
  CHECK(d[0].score == doctest::Approx(1 / (1 + std::exp(-2.0))).epsilon(1e-5));
  CHECK(d[0].xmin == doctest::Approx(cx - 0.1f).epsilon(1e-5));
  CHECK(d[0].xmax == doctest::Approx(cx + 0.1f).epsilon(1e-5));
  CHECK(d[0].ymin == doctest::Approx(cy - 0.2f).epsilon(1e-5));
  CHECK(d[0].ymax == doctest::Approx(cy + 0.2f).epsilon(1e-5));
  CHECK(d[0].kp[2].x == doctest::Approx(a[i0].cx + 0.03f).epsilon(1e-5));
  CHECK(d[0].kp[2].y == doctest::Approx(a[i0].cy - 0.03f).epsilon(1e-5));
  *logit = -0.1f;  // sigmoid < 0.5: dropped
  REQUIRE(decode_detections(raw.data(), a, n, o, d, &m).ok());
  CHECK(m == 0);
  o.keypoint_offset = 6;  // 6 + 2*4 > 13 columns
  CHECK(!decode_detections(raw.data(), a, n, o, d, &m).ok());
}

TEST_CASE("weighted NMS merges overlapping boxes with score weights and keeps separate ones") {
  Detection d[3];
  auto box = [](float x0, float y0, float x1, float y1, float s, float kx) {
    Detection r;
    r.xmin = x0; r.ymin = y0; r.xmax = x1; r.ymax = y1; r.score = s;
    r.num_keypoints = 1;
    r.kp[0] = {kx, 0.5f};
    return r;
  };
  d[0] = box(0.1f, 0.1f, 0.5f, 0.5f, 0.6f, 0.3f);
  d[1] = box(0.12f, 0.1f, 0.52f, 0.5f, 0.9f, 0.32f);
  d[2] = box(0.7f, 0.7f, 0.9f, 0.9f, 0.8f, 0.8f);
  CHECK(box_iou(d[0], d[1]) > 0.8f);
  const int n = weighted_nms(d, 3, 0.3f);
  REQUIRE(n == 2);
  CHECK(d[0].score == doctest::Approx(0.9f).epsilon(1e-6));  // best score kept
  CHECK(d[0].xmin == doctest::Approx((0.6f * 0.1f + 0.9f * 0.12f) / 1.5f).epsilon(1e-5));
  CHECK(d[0].kp[0].x == doctest::Approx((0.6f * 0.3f + 0.9f * 0.32f) / 1.5f).epsilon(1e-5));
  CHECK(d[1].xmin == doctest::Approx(0.7f).epsilon(1e-6));
}

TEST_CASE("affine: ROI crop maps its centre and corners onto the rotated square; inverse and letterbox") {
  RotatedRect roi{100.f, 60.f, 80.f, 80.f, 0.5f};
  const Affine2 A = roi_to_affine(roi, 256, 256);
  const Vec2 c = A.apply({128.f, 128.f});
  CHECK(c.x == doctest::Approx(100.f).epsilon(kGeomEps));
  CHECK(c.y == doctest::Approx(60.f).epsilon(kGeomEps));
  // crop's top-left corner = centre - 40 X - 40 Y with X=(cos,sin), Y=(-sin,cos)
  const Vec2 tl = A.apply({0.f, 0.f});
  const float cr = std::cos(0.5f), sr = std::sin(0.5f);
  CHECK(tl.x == doctest::Approx(100.f - 40.f * cr + 40.f * sr).epsilon(kGeomEps));
  CHECK(tl.y == doctest::Approx(60.f - 40.f * sr - 40.f * cr).epsilon(kGeomEps));
  CHECK(A.scale() == doctest::Approx(80.f / 256.f).epsilon(1e-6));
  const Affine2 I = A.inverse().compose(A);
  CHECK(I.a == doctest::Approx(1.f).epsilon(1e-5));
  CHECK(std::fabs(I.b) < 1e-5f);
  CHECK(std::fabs(I.c) < 1e-3f);
  const Vec2 back = A.inverse().apply(c);
  CHECK(back.x == doctest::Approx(128.f).epsilon(kGeomEps));
  // letterbox a 548x342 image into 224x224: width fits, bands top and bottom
  const Affine2 L = letterbox_affine(548, 342, 224, 224);
  const Vec2 o = L.apply({0.f, (224.f - 342.f * 224.f / 548.f) / 2.f});
  CHECK(std::fabs(o.x) < kGeomEps * 10);
  CHECK(std::fabs(o.y) < 1e-3f);
  const Vec2 e = L.apply({224.f, 112.f});
  CHECK(e.x == doctest::Approx(548.f).epsilon(1e-5));
  CHECK(e.y == doctest::Approx(171.f).epsilon(1e-5));
}

TEST_CASE("warp: bilinear warp of a linear ramp equals the ramp at the mapped points; value range; borders") {
  ImageU8 img(200, 150, 3);
  for (int y = 0; y < 150; ++y)
    for (int x = 0; x < 200; ++x) {
      img.at(x, y, 0) = uint8_t(x);      // R = x index
      img.at(x, y, 1) = uint8_t(y);      // G = y index
      img.at(x, y, 2) = 77;
    }
  RotatedRect roi{100.f, 75.f, 60.f, 60.f, 0.3f};
  const Affine2 A = roi_to_affine(roi, 32, 32);
  std::vector<float> t(32 * 32 * 3);
  REQUIRE(warp_to_tensor(img, A, 32, 32, {-1.f, 1.f}, Border::kZero, t.data()).ok());
  for (int v = 0; v < 32; v += 5)
    for (int u = 0; u < 32; u += 5) {
      const Vec2 p = A.apply({u + 0.5f, v + 0.5f});  // image px; index = p - 0.5
      const float* q = &t[(size_t(v) * 32 + size_t(u)) * 3];
      CHECK(q[0] == doctest::Approx((p.x - 0.5f) / 255.f * 2.f - 1.f).epsilon(kWarpEps));
      CHECK(q[1] == doctest::Approx((p.y - 0.5f) / 255.f * 2.f - 1.f).epsilon(kWarpEps));
      CHECK(q[2] == doctest::Approx(77.f / 255.f * 2.f - 1.f).epsilon(kWarpEps));
    }
  // a crop entirely outside: zero border gives the range's low end, replicate the edge pixel
  RotatedRect off{-100.f, -100.f, 10.f, 10.f, 0.f};
  const Affine2 B = roi_to_affine(off, 4, 4);
  REQUIRE(warp_to_tensor(img, B, 4, 4, {0.f, 1.f}, Border::kZero, t.data()).ok());
  CHECK(t[0] == 0.f);
  REQUIRE(warp_to_tensor(img, B, 4, 4, {0.f, 1.f}, Border::kReplicate, t.data()).ok());
  CHECK(t[2] == doctest::Approx(77.f / 255.f).epsilon(1e-6));
  REQUIRE(warp_to_tensor(img, B, 4, 4, {0.f, 1.f}, Border::kZeroOutside, t.data()).ok());
  CHECK(t[2] == 0.f);
  // kZeroOutside (MediaPipe's GPU zero border): a sample point within half a pixel outside the
  // edge pixel's centre but inside the image rectangle gets the edge pixel (kZero fades it);
  // just outside the rectangle it is 0
  const Affine2 I;  // crop px = image px
  std::vector<float> e(2 * 3);
  Affine2 S = I;
  S.c = -0.25f;  // crop pixel 0 samples image x = 0.25 px (pixel edges at integers): inside
  REQUIRE(warp_to_tensor(img, S, 2, 1, {0.f, 1.f}, Border::kZeroOutside, e.data()).ok());
  CHECK(e[2] == doctest::Approx(77.f / 255.f).epsilon(1e-6));
  CHECK(e[0] == 0.f);  // R = x index 0 at the clamped tap
  REQUIRE(warp_to_tensor(img, S, 2, 1, {0.f, 1.f}, Border::kZero, e.data()).ok());
  CHECK(e[2] == doctest::Approx(0.75f * 77.f / 255.f).epsilon(1e-6));  // the tap at index -1 dropped
  S.c = -0.75f;  // crop pixel 0 samples x = -0.25 px: outside the rectangle; pixel 1 x = 0.75
  REQUIRE(warp_to_tensor(img, S, 2, 1, {0.f, 1.f}, Border::kZeroOutside, e.data()).ok());
  CHECK(e[2] == 0.f);
  CHECK(e[5] == doctest::Approx(77.f / 255.f).epsilon(1e-6));
  ImageU8 grey(10, 10, 1);
  const Status s = warp_to_tensor(grey, B, 4, 4, {0.f, 1.f}, Border::kZero, t.data());
  CHECK(!s.ok());
  CHECK(s.message().find("RGB8") != std::string::npos);
}

#if defined(MTC_X86) || defined(MTC_ARM_NEON)  // the AVX2 row (x86-64 builds), the NEON row (ARM builds)
TEST_CASE("warp: the AVX2 / NEON row gives the scalar reference's bytes (rotated, scaled, all borders, edges)") {
#if defined(MTC_X86)
  if (simd_level() != SimdLevel::Avx2 && simd_level() != SimdLevel::Avx512) {
    MESSAGE("no AVX2 on this CPU: the scalar warp is the only one");
    return;
  }
  const auto simd_row = warp_detail::row_avx2;
#else
  const auto simd_row = warp_detail::row_neon;
#endif
  Prng rng(11);
  ImageU8 img(97, 61, 3);
  for (size_t i = 0; i < img.size(); ++i) img.data()[i] = uint8_t(rng.next_u64() & 0xff);
  const int n = 83;
  std::vector<float> a(size_t(n) * 3), b(size_t(n) * 3);
  int rows = 0;
  for (int trial = 0; trial < 200; ++trial) {
    warp_detail::Row r;
    r.base = img.data();
    r.stride = img.stride();
    r.W = img.width();
    r.H = img.height();
    r.replicate = (trial & 1) != 0;
    r.zero_outside = trial % 4 == 2;  // modes: zero, replicate, zero outside the image, replicate
    const float ang = float(rng.uniform(-3.2, 3.2)), sc = float(rng.uniform(0.2, 2.5));
    r.dx = sc * std::cos(ang);
    r.dy = sc * std::sin(ang);
    r.px0 = float(rng.uniform(-40.0, 130.0));
    r.py0 = float(rng.uniform(-30.0, 90.0));
    r.k = trial % 3 ? 1.f / 255.f : 2.f / 255.f;
    r.lo = trial % 3 ? 0.f : -1.f;
    simd_row(r, n, a.data());
    for (int u = 0; u < n; ++u) warp_detail::pixel(r, u, b.data() + size_t(u) * 3);
    rows += std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
  }
  CHECK(rows == 200);
}
#endif

TEST_CASE("warp + back-projection: a landmark found in the crop maps back to its image position") {
  ImageU8 img(120, 90, 3);
  for (size_t i = 0; i < img.size(); ++i) img.data()[i] = 0;
  const int px = 70, py = 40;  // one white pixel
  for (int c = 0; c < 3; ++c) img.at(px, py, c) = 255;
  RotatedRect roi{60.f, 45.f, 64.f, 64.f, -0.7f};
  const Affine2 A = roi_to_affine(roi, 64, 64);  // 1 crop px = 1 image px: the dot stays sharp
  std::vector<float> t(64 * 64 * 3);
  REQUIRE(warp_to_tensor(img, A, 64, 64, {0.f, 1.f}, Border::kZero, t.data()).ok());
  // centroid of the crop's response = the "landmark" a net would report, in crop px
  double sx = 0, sy = 0, sw = 0;
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) {
      const float w = t[(size_t(v) * 64 + size_t(u)) * 3];
      sx += w * (u + 0.5);
      sy += w * (v + 0.5);
      sw += w;
    }
  REQUIRE(sw > 0.5);
  const Vec2 back = A.apply({float(sx / sw), float(sy / sw)});
  CHECK(back.x == doctest::Approx(px + 0.5f).epsilon(0.005));
  CHECK(back.y == doctest::Approx(py + 0.5f).epsilon(0.005));
}

TEST_CASE("heatmap refinement: weighted mean in the window with MediaPipe's cell/size convention, only when confident") {
  const int W = 16, H = 16, C = 2;
  std::vector<float> hm(size_t(W) * H * C, 0.f);
  auto at = [&](int x, int y, int c) -> float& { return hm[(size_t(y) * W + x) * C + c]; };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) at(x, y, 0) = 0.2f;  // channel 0: never confident
  at(3, 5, 1) = 1.0f;                                 // channel 1: one sharp peak
  float nx = 0.25f, ny = 0.3f;                        // cell (4, 4): the peak is inside the 7x7 window
  refine_from_heatmap(hm.data(), W, H, C, 1, &nx, &ny);
  CHECK(nx == doctest::Approx(3.f / 16).epsilon(1e-6));
  CHECK(ny == doctest::Approx(5.f / 16).epsilon(1e-6));
  nx = 0.25f, ny = 0.3f;
  refine_from_heatmap(hm.data(), W, H, C, 0, &nx, &ny);
  CHECK(nx == 0.25f);  // max 0.2 < 0.5: unchanged
  CHECK(ny == 0.3f);
  at(3, 5, 1) = 0.f;
  at(12, 12, 1) = 0.8f;
  at(13, 12, 1) = 0.8f;  // two equal cells: midway
  nx = 12.5f / 16, ny = 12.2f / 16;
  refine_from_heatmap(hm.data(), W, H, C, 1, &nx, &ny);
  CHECK(nx == doctest::Approx(12.5f / 16).epsilon(1e-6));
  CHECK(ny == doctest::Approx(12.f / 16).epsilon(1e-6));
  nx = 0.02f, ny = 0.02f;  // far from the peak: nothing confident in its window
  refine_from_heatmap(hm.data(), W, H, C, 1, &nx, &ny);
  CHECK(nx == 0.02f);
}

TEST_CASE("alignment ROI: rotation turns hip->scale-point upright; crop top points at the scale point") {
  const Vec2 k0{100.f, 100.f};
  struct Case { Vec2 k1; float rot; };
  const Case cases[] = {{{100.f, 50.f}, 0.f}, {{150.f, 100.f}, kPi / 2}, {{50.f, 100.f}, -kPi / 2}};
  for (const Case& c : cases) {
    const RotatedRect r = alignment_roi(k0, c.k1, 1.25f);
    CHECK(r.rotation == doctest::Approx(c.rot).epsilon(1e-5));
    CHECK(r.w == doctest::Approx(2 * 50 * 1.25f).epsilon(1e-5));
    const Affine2 A = roi_to_affine(r, 256, 256);
    const Vec2 top = A.apply({128.f, 0.f});  // top-centre of the crop
    const float dx = top.x - k0.x, dy = top.y - k0.y, n = std::sqrt(dx * dx + dy * dy);
    CHECK(dx / n == doctest::Approx((c.k1.x - k0.x) / 50.f).epsilon(1e-4));
    CHECK(dy / n == doctest::Approx((c.k1.y - k0.y) / 50.f).epsilon(1e-4));
  }
  CHECK(normalize_radians(3 * kPi) == doctest::Approx(-kPi).epsilon(1e-5));
}

TEST_CASE("hand and face ROIs follow the landmarks' rotation; tracking ROI leaving the frame is detected") {
  // synthetic upright hand (fingers up), then rotated by 40 degrees about (200, 200)
  Vec2 h[kHandCount];
  for (int i = 0; i < kHandCount; ++i) {
    const int finger = i == 0 ? 0 : (i - 1) / 4, joint = i == 0 ? 0 : (i - 1) % 4 + 1;
    h[i] = {200.f + (i == 0 ? 0.f : 10.f * float(finger - 2)), 200.f - 12.f * float(joint)};
  }
  const float ang = 40.f * kPi / 180.f, c = std::cos(ang), s = std::sin(ang);
  Vec2 hr[kHandCount];
  for (int i = 0; i < kHandCount; ++i) {
    const float x = h[i].x - 200.f, y = h[i].y - 200.f;
    hr[i] = {200.f + c * x - s * y, 200.f + s * x + c * y};
  }
  const RotatedRect r0 = hand_roi_from_hand(h), r1 = hand_roi_from_hand(hr);
  CHECK(std::fabs(r0.rotation) < 1e-5f);
  CHECK(r1.rotation == doctest::Approx(ang).epsilon(1e-4));
  CHECK(r1.w == doctest::Approx(r0.w).epsilon(1e-4));
  CHECK(r0.cy < 182.f);  // palm box centre (wrist 200 .. thumb IP 164) shifted towards the fingers
  // body-derived hand ROI: wrist below the knuckles -> upright
  const RotatedRect rb = hand_roi_from_body({50.f, 100.f}, {55.f, 80.f}, {45.f, 80.f});
  CHECK(rb.cy < 100.f);
  CHECK(std::fabs(rb.rotation) < 0.2f);
  // face from body: eyes level -> rotation 0; centre between the eyes and mouth
  Vec2 body[kBodyCount] = {};
  body[kNose] = {100, 100};
  body[kLeftEyeInner] = {105, 92}; body[kLeftEye] = {110, 92}; body[kLeftEyeOuter] = {115, 92};
  body[kRightEyeInner] = {95, 92}; body[kRightEye] = {90, 92}; body[kRightEyeOuter] = {85, 92};
  body[kLeftEar] = {125, 95}; body[kRightEar] = {75, 95};
  body[kMouthLeft] = {106, 110}; body[kMouthRight] = {94, 110};
  // the subject faces the camera: their left eye is on the image's right
  const RotatedRect rf = face_roi_from_body(body);
  CHECK(std::fabs(rf.rotation) < 1e-5f);
  CHECK(rf.cx == doctest::Approx(100.f).epsilon(1e-4));
  CHECK(rf.w == doctest::Approx(50.f * kFaceFromBodyScale).epsilon(1e-4));
  CHECK(roi_in_frame({50.f, 50.f, 40.f, 40.f, 0.f}, 100, 100, 0.5f));
  CHECK(!roi_in_frame({-5.f, 50.f, 40.f, 40.f, 0.f}, 100, 100, 0.5f));
  CHECK(!roi_in_frame({98.f, 98.f, 40.f, 40.f, 0.f}, 100, 100, 0.5f));  // centre in, 25% overlap
  CHECK(roi_in_frame({50.f, 105.f, 40.f, 40.f, 0.f}, 100, 100, 0.3f));  // centre out, 37% overlap
  CHECK(roi_in_frame({180.f, 650.f, 1650.f, 1650.f, 0.1f}, 360, 288, 0.3f));  // huge ROI covering the frame
  CHECK(!roi_in_frame({-900.f, 650.f, 1650.f, 1650.f, 0.1f}, 360, 288, 0.3f));  // ... moved off it
}

TEST_CASE("measurements: orientations from world landmarks (Eq. 3.1), derived keypoints, feet") {
  Measurements m;
  m.clear();
  for (int i = 0; i < kBodyCount; ++i) {
    m.body[i] = {float(i), float(2 * i), 0.9f};
    m.body_world[i] = {0.f, 0.f, 0.f};
  }
  m.body_world[kLeftShoulder] = {0.2f, -0.5f, 0.f};
  m.body_world[kRightShoulder] = {-0.2f, -0.5f, 0.f};
  m.body_world[kLeftHip] = {0.1f, 0.f, 0.f};
  m.body_world[kRightHip] = {-0.1f, 0.f, 0.f};
  m.body_world[kLeftElbow] = {0.2f, -0.5f, 0.3f};  // upper arm straight towards +z (away)
  m.body_world[kLeftWrist] = m.body_world[kLeftElbow];  // degenerate lower arm
  m.body[kRightHip].conf = 0.3f;
  m.body_found = true;
  finish_body(&m);
  CHECK(m.body[kMidHip].x == doctest::Approx(0.5f * (kLeftHip + kRightHip)).epsilon(1e-6));
  CHECK(m.body[kMidHip].conf == doctest::Approx(0.3f).epsilon(1e-6));
  const Orientation& torso = m.body_part[0];
  CHECK(std::string(kBodyParts[0].name) == "torso");
  CHECK(torso.y == doctest::Approx(-1.f).epsilon(1e-6));  // pelvis -> neck points up (-y)
  CHECK(torso.conf == doctest::Approx(0.3f).epsilon(1e-6));
  CHECK(m.body_part[4].z == doctest::Approx(1.f).epsilon(1e-6));  // left upper arm
  CHECK(m.body_part[6].conf == 0.f);  // left elbow == left wrist: no direction
  CHECK(m.foot[1].toe.x == doctest::Approx(float(kRightFootIndex)).epsilon(1e-6));
  // every part's ids are valid and distinct
  for (const PartPair& p : kBodyParts) {
    CHECK(p.parent != p.child);
    CHECK(p.child < kBodyKpCount);
  }
  for (const PartPair& p : kHandParts) CHECK(p.child < kHandCount);
}

TEST_CASE("measurements: JSON round trip and refusals that name the problem") {
  Prng rng(42);
  Measurements m;
  m.clear();
  m.frame = 7;
  m.width = 640;
  m.height = 480;
  m.body_found = true;
  m.body_flag = 0.97f;
  for (int i = 0; i < kBodyCount; ++i) {
    m.body[i] = {float(rng.uniform(0, 640)), float(rng.uniform(0, 480)), float(rng.uniform())};
    m.body_world[i] = {float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))};
  }
  finish_body(&m);
  m.hand[1].found = true;
  m.hand[1].flag = 0.88f;
  m.hand[1].handedness = 0.93f;
  m.hand[1].handedness_agrees = true;
  for (int i = 0; i < kHandCount; ++i) {
    m.hand[1].kp[i] = {float(rng.uniform(0, 640)), float(rng.uniform(0, 480)), 0.88f};
    m.hand[1].world[i] = {float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1))};
  }
  finish_hand(&m.hand[1]);
  m.face_found = true;
  m.face_flag = 0.99f;
  for (int i = 0; i < kFaceCount; ++i) {
    m.face[i] = {float(rng.uniform(0, 640)), float(rng.uniform(0, 480)), 0.99f};
    m.face_z[i] = float(rng.uniform(-20, 20));
  }
  const std::string js = to_json(m);
  Measurements r;
  const Status st = from_json(js, "t.json", &r);
  REQUIRE_MESSAGE(st.ok(), st.message());
  CHECK(r.frame == 7);
  CHECK(r.body_found);
  CHECK(!r.hand[0].found);
  CHECK(r.hand[1].found);
  CHECK(r.hand[1].handedness_agrees);
  CHECK(r.face_found);
  for (int i = 0; i < kBodyKpCount; ++i) {
    CHECK(r.body[i].x == doctest::Approx(m.body[i].x).epsilon(1e-6));
    CHECK(r.body_world[i].z == doctest::Approx(m.body_world[i].z).epsilon(1e-6));
  }
  for (int i = 0; i < kNumBodyParts; ++i) CHECK(r.body_part[i].y == doctest::Approx(m.body_part[i].y).epsilon(1e-6));
  for (int i = 0; i < kNumHandParts; ++i) CHECK(r.hand[1].part[i].x == doctest::Approx(m.hand[1].part[i].x).epsilon(1e-6));
  CHECK(r.face[467].y == doctest::Approx(m.face[467].y).epsilon(1e-6));
  CHECK(r.face_z[3] == doctest::Approx(m.face_z[3]).epsilon(1e-6));
  CHECK(r.foot[0].heel.x == doctest::Approx(m.foot[0].heel.x).epsilon(1e-6));
  // empty measurements: everything false, still valid JSON of the schema
  Measurements e;
  e.clear();
  REQUIRE(from_json(to_json(e), "e.json", &r).ok());
  CHECK(!r.body_found);
  CHECK(!r.face_found);
  // refusals
  std::string bad = js;
  bad.replace(bad.find("mtc.measurements/1"), 18, "mtc.measurements/9");
  Status s = from_json(bad, "x.json", &r);
  CHECK(!s.ok());
  CHECK(s.message().find("x.json") != std::string::npos);
  CHECK(s.message().find("schema") != std::string::npos);
  s = from_json(js.substr(0, js.size() / 2), "cut.json", &r);
  CHECK(!s.ok());
  CHECK(s.message().find("cut.json") != std::string::npos);
  bad = js;
  const size_t k = bad.find("\"keypoints\":[[");
  bad.erase(k + 13, bad.find(']', k) - (k + 13) + 2);  // drop the first keypoint row
  s = from_json(bad, "rows.json", &r);
  CHECK(!s.ok());
  CHECK(s.message().find("expected 35") != std::string::npos);
}

TEST_CASE("POF: render (Eq. 3.2) and decode along the segment (Sec. 3.3.1) round trip, clean and noisy") {
  const int W = 96, H = 80;
  std::vector<float> L(size_t(W) * H * 3);
  Prng rng(7);
  float worst_clean = 0, worst_noisy = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec2 a{float(rng.uniform(10, 86)), float(rng.uniform(10, 70))};
    Vec2 b{float(rng.uniform(10, 86)), float(rng.uniform(10, 70))};
    if (std::hypot(b.x - a.x, b.y - a.y) < 15) b = {a.x + 20.f, a.y};
    Orientation d{float(rng.normal()), float(rng.normal()), float(rng.normal()), 1.f};
    const float n = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    d.x /= n; d.y /= n; d.z /= n;
    render_pof(a, b, d, 3.f, W, H, L.data());
    // pixels off the rectangle are zero; the segment's midpoint pixel carries P̂
    const int mx = int((a.x + b.x) / 2), my = int((a.y + b.y) / 2);
    CHECK(L[(size_t(my) * W + mx) * 3 + 2] == doctest::Approx(d.z).epsilon(1e-6));
    const Orientation c = decode_pof(L.data(), W, H, a, b, 16);
    worst_clean = std::fmax(worst_clean, deg_between(c, d));
    CHECK(c.conf > 0.9f);
    for (float& v : L) v += float(0.3 * rng.normal());
    const Orientation q = decode_pof(L.data(), W, H, a, b, 16);
    worst_noisy = std::fmax(worst_noisy, deg_between(q, d));
  }
  CHECK(worst_clean < 0.5f);
  CHECK(worst_noisy < kPofNoiseMaxDeg * 4);  // per trial bound; mean checked below
  MESSAGE("POF decode: worst clean " << worst_clean << " deg, worst noisy (sigma 0.3) " << worst_noisy << " deg");
  // a field of zeros decodes to nothing
  std::fill(L.begin(), L.end(), 0.f);
  const Orientation z = decode_pof(L.data(), W, H, {10, 10}, {50, 50}, 16);
  CHECK(z.conf == 0.f);
  // statistical bound: the mean error over many noisy trials
  double sum = 0;
  const int trials = 50;
  for (int t = 0; t < trials; ++t) {
    const Vec2 a{20.f, 20.f}, b{70.f, 60.f};
    const Orientation d{0.6f, 0.f, 0.8f, 1.f};
    render_pof(a, b, d, 3.f, W, H, L.data());
    for (float& v : L) v += float(0.3 * rng.normal());
    sum += deg_between(decode_pof(L.data(), W, H, a, b, 32), d);
  }
  CHECK(sum / trials < kPofNoiseMaxDeg);
}

TEST_CASE("ROI smoothing: one-euro filter on the alignment points (constant, first samples, closed form, noise)") {
  const double kPi2 = 2.0 * 3.14159265358979323846;
  auto alpha = [&](double cutoff, double f) { return 1.0 / (1.0 + (1.0 / (kPi2 * cutoff)) * f); };
  AlignmentSmoother sm;
  // t = 0 passes through and only starts the clock; the next sample initialises the filter
  Vec2 p[2] = {{100.f, 200.f}, {100.f, 100.f}};
  sm.apply(0.0, p);
  CHECK(p[0].x == 100.f);
  Vec2 q[2] = {{110.f, 200.f}, {100.f, 100.f}};
  sm.apply(0.04, q);
  CHECK(q[0].x == 110.f);
  // closed form of the 1-euro update at 25 Hz for a 5 px step, MediaPipe's settings for the
  // alignment points (min cutoff 0.01 Hz, beta 10, derivative cutoff 1 Hz); object scale = side
  // of the alignment box = 2 |p1 - p0| px
  CHECK(sm.options.min_cutoff == 0.01);
  CHECK(sm.options.beta == 10.0);
  Vec2 r[2] = {{115.f, 200.f}, {100.f, 100.f}};
  sm.apply(0.08, r);
  const double f = 25.0, dx = (115.0 - 110.0) / (2.0 * std::sqrt(15.0 * 15.0 + 100.0 * 100.0)) * f;
  const double dx_hat = alpha(1.0, f) * dx;  // derivative filter started at 0
  const double a = alpha(0.01 + 10.0 * dx_hat, f);
  CHECK(r[0].x == doctest::Approx(110.0 + a * 5.0).epsilon(1e-6));
  CHECK(r[0].x > 110.f);
  CHECK(r[0].x < 115.f);
  CHECK(r[0].y == doctest::Approx(200.0).epsilon(1e-9));  // constant coordinates stay put
  // a sample not after the previous one passes through unfiltered
  Vec2 s[2] = {{150.f, 200.f}, {100.f, 100.f}};
  sm.apply(0.08, s);
  CHECK(s[0].x == 150.f);
  // jitter on a still subject: the filtered points move far less than the raw ones
  sm.reset();
  Prng rng(3);
  double raw_var = 0, out_var = 0;
  const int n = 200;
  for (int i = 0; i < n; ++i) {
    const float jx = float(rng.uniform(-2.0, 2.0)), jy = float(rng.uniform(-2.0, 2.0));
    Vec2 z[2] = {{300.f + jx, 400.f + jy}, {300.f - jx, 250.f - jy}};
    sm.apply(i / 30.0, z);
    if (i >= 20) {
      raw_var += double(jx) * jx;
      out_var += (z[0].x - 300.0) * (z[0].x - 300.0);
    }
  }
  CHECK(out_var < 0.1 * raw_var);
}

TEST_CASE("holistic fixtures: present, parse, and hold what the peer found") {
  HolisticFrame f;
  const std::string dir = mtc_test::repo_path("fixtures/holistic/");
  Status s = load_holistic_frames(dir + "messi5.txt", &f, 1);
  REQUIRE_MESSAGE(s.ok(), s.message());
  CHECK(f.width == 548);
  CHECK(f.pose_n == kBodyCount);
  CHECK(f.hand_n[0] == kHandCount);
  CHECK(f.face_n == kFaceCount);
  s = load_holistic_frames(dir + "noperson.txt", &f, 1);
  REQUIRE(s.ok());
  CHECK(f.pose_n == 0);
  std::vector<HolisticFrame> seq(100);
  s = load_holistic_frames(dir + "franck_seq.txt", seq.data(), 100);
  REQUIRE_MESSAGE(s.ok(), s.message());
  CHECK(seq[99].face_n == kFaceCount);
  // the peer's person detection on the first frame only (then tracking), a next-frame body ROI on
  // every frame with a pose
  CHECK(seq[0].has_detection);
  CHECK(seq[0].detection_score >= 0.5f);
  CHECK(!seq[1].has_detection);
  CHECK(seq[99].has_roi);
  CHECK(seq[99].next_roi.w > 0.f);
  CHECK(!load_holistic_frames(dir + "does_not_exist.txt", &f, 1).ok());
}

}  // TEST_SUITE

// ---------------------------------------------------------------------------------------------
// Agreement with MediaPipe Holistic (fixtures from tools/holistic_peer/run.sh), over landmarks
// both sides mark visible (>= 0.5). Bounds are the issue's.
#include "io/image_codec.h"
#include "core/thread_pool.h"
#include "measure/frontend.h"

namespace {
constexpr float kMinVisible = 0.5f;
constexpr float kBodyFracOfBoxHeight = 0.02f;
constexpr float kHandFracOfBox = 0.04f;
constexpr float kFaceFracOfBox = 0.02f;

void check_against_peer(mtc::measure::Frontend& fe, const std::string& image_path, const std::string& fixture,
                        bool check_body) {
  ImageU8 img;
  REQUIRE_MESSAGE(io::read_image(image_path, &img).ok(), image_path);
  HolisticFrame ref;
  const Status fs = load_holistic_frames(fixture, &ref, 1);
  REQUIRE_MESSAGE(fs.ok(), fs.message());
  Measurements m;
  fe.reset();
  const Status s = fe.process(img, 0, &m);
  REQUIRE_MESSAGE(s.ok(), s.message());
  const Agreement a = compare_with_holistic(m, ref, kMinVisible);
  MESSAGE(ref.name << ": body " << a.body_mean_px << " px over " << a.body_n << " visible kp (box h " << a.body_box_h
                   << ", " << 100 * a.body_mean_px / std::fmax(1.f, a.body_box_h) << "%); hands L "
                   << a.hand_mean_px[0] << "/" << a.hand_box[0] << " R " << a.hand_mean_px[1] << "/" << a.hand_box[1]
                   << "; face " << a.face_mean_px << "/" << a.face_box << " px; found " << a.found_note);
  CHECK_MESSAGE(a.same_found, ref.name << ": " << a.found_note);
  if (a.body_n > 0 && check_body) CHECK(a.body_mean_px <= kBodyFracOfBoxHeight * a.body_box_h);
  for (int side = 0; side < 2; ++side)
    if (a.hand_n[side] > 0) CHECK(a.hand_mean_px[side] <= kHandFracOfBox * a.hand_box[side]);
  if (m.face_found && ref.face_n > 0) CHECK(a.face_mean_px <= kFaceFracOfBox * a.face_box);
}
}  // namespace

TEST_SUITE("measure") {
// What the bounds check per still; the body bound on the two head-and-shoulders stills is a known
// shortfall (see the may_fail case below), everything else must hold.
struct StillCheck {
  const char* image;
  bool check_body;
};

// DETECTOR: the person detector net; REFINE: in-frame re-crops after the detection (1 for our
// TFJS detector, whose first ROI is not Holistic's; 0 with Holistic's own detector weights, as
// Holistic itself does on a still).
void run_stills(const StillCheck* cases, int n, const char* detector = "blazepose-detector", int refine = 1) {
  const std::string models = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!models.empty());
  REQUIRE(!mtc_test::model_path(std::string(detector) + ".mtcnet").empty());
  measure::FrontendOptions opt;
  opt.models_dir = models.substr(0, models.rfind('/'));
  opt.tracking = false;
  opt.detector = detector;
  opt.refine_detected_roi = refine;
  measure::Frontend fe;
  const Status s = fe.init(opt, nullptr);
  REQUIRE_MESSAGE(s.ok(), s.message());
  const std::string dir = mtc_test::repo_path("fixtures/holistic/");
  for (int i = 0; i < n; ++i) {
    const std::string path = mtc_test::asset_path(cases[i].image);
    REQUIRE(!path.empty());
    std::string stem = cases[i].image;
    stem = stem.substr(0, stem.rfind('.'));
    check_against_peer(fe, path, dir + stem + ".txt", cases[i].check_body);
  }
}

TEST_CASE("frontend agrees with MediaPipe Holistic: full body, hands, faces, parts found; nobody gives empty measurements") {
  const StillCheck cases[] = {{"messi5.jpg", true}, {"astronaut.png", false}, {"grace_hopper.jpg", false}};
  run_stills(cases, 3);
  const std::string models = mtc_test::model_path("blazepose-full.mtcnet");
  measure::FrontendOptions opt;
  opt.models_dir = models.substr(0, models.rfind('/'));
  measure::Frontend fe;
  REQUIRE(fe.init(opt, nullptr).ok());
  // negative: the peer's own no-person frame
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::repo_path("fixtures/holistic/noperson.png"), &img).ok());
  Measurements m;
  REQUIRE(fe.process(img, 3, &m).ok());
  CHECK(!m.body_found);
  CHECK(!m.hand[0].found);
  CHECK(!m.hand[1].found);
  CHECK(!m.face_found);
  CHECK(m.frame == 3);
  // a 1-channel image is refused with a message naming the frame
  ImageU8 g1(64, 48, 1);
  const Status bad = fe.process(g1, 4, &m);
  CHECK(!bad.ok());
  CHECK(bad.message().find("frame 4") != std::string::npos);
}

// Known shortfall of the TFJS person detector (kept selectable, numbers kept visible): on the two
// head-and-shoulders stills its body keypoints differ from Holistic's by ~3-4.5% of the box height
// (bound 2%) even after the in-frame re-crop. The TFJS blazepose-detector and Holistic's
// pose_detection.tflite have the same weight shapes but different weights (none of our 62 bias
// vectors occurs in the tflite, against 49/49 for handlandmark-full and 87/94 for blazepose-full,
// whose other 7 differ by fp16 rounding: tools/holistic_peer/compare_nets.py): another training
// run, hence another first ROI. The default detector is Holistic's own (next test case).
TEST_CASE("frontend body agreement on head-and-shoulders stills, TFJS detector (known shortfall)" * doctest::may_fail()) {
  const StillCheck cases[] = {{"astronaut.png", true}, {"grace_hopper.jpg", true}};
  run_stills(cases, 2);
}

// With the weights of Holistic's own person detector (models/blazepose-detector-holistic.mtcnet,
// tools/holistic_peer/detector_weights.py), its letterbox as the browser makes it
// (Border::kZeroOutside) and Holistic's single pass on a still, the first ROI is Holistic's: every
// bound holds on all three stills (measured: messi5 0.34%, astronaut 0.00%, grace_hopper 1.33% of
// the box height; grace_hopper's JPEG is decoded by stb_image here and by chromium there, and the
// detector is sensitive to those 1-LSB differences: on a PNG of the same pixels it is 0.00%).
TEST_CASE("frontend with Holistic's detector weights: body, hands, face within the bounds on all three stills") {
  const StillCheck cases[] = {{"messi5.jpg", true}, {"astronaut.png", true}, {"grace_hopper.jpg", true}};
  run_stills(cases, 3, "blazepose-detector-holistic", 0);
}

// The tracked body ROI as Holistic makes it (detector letterbox, one-euro on the alignment points
// with the frame times, heatmap-refined alignment rows): the first frames of franck.mp4, decoded by
// ffmpeg to PNG as tools/holistic_peer/run.sh does for the peer, as one 25 fps sequence. The ROI
// the body net runs on must be the one Holistic's graph reported (the reference's pose_detection
// and pose_roi lines, tools/holistic_peer/graph_outputs.py), and each frame must hold the body bound (measured: 0.00% of the box height on all 100 frames, make
// eval-measure). The check can fail: without the ROI smoothing (--no-roi-smoothing) frames 4-12
// are 1.5-5.2% off, with the TFJS detector 1.7-5.5%.
// ROI agreement bound: the fixture rounds px to 1e-4 and MediaPipe computes in normalised floats;
// a side of ~1700 px turned by 1e-4 rad moves its corners 0.17 px.
constexpr double kRoiTolPx = 0.1, kRoiTolRad = 1e-4;
TEST_CASE("frontend tracks the body ROI as Holistic does: first 12 franck frames, ROI and body within bounds") {
  const int kFrames = 12;
  const std::string models = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!models.empty());
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  char tmpl[] = "/tmp/mtc_franck_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl;
  int rc = 0;
  const std::string msg = mtc_test::run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 + "' -frames:v " +
                                     std::to_string(kFrames) + " -start_number 1 '" + dir + "/frame_%04d.png'",
                                 &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
  std::vector<HolisticFrame> ref(kFrames);
  int n_ref = 0;
  const Status ls = load_holistic_frames(mtc_test::repo_path("fixtures/holistic/franck_seq.txt"), ref.data(), kFrames,
                                         &n_ref);
  REQUIRE_MESSAGE(ls.ok(), ls.message());
  REQUIRE(n_ref == kFrames);
  measure::FrontendOptions opt;
  opt.models_dir = models.substr(0, models.rfind('/'));
  opt.hands = false;  // franck shows no hands; the face is checked by the still cases
  opt.fps = 25;
  measure::Frontend fe;
  REQUIRE(fe.init(opt, nullptr).ok());
  double sum = 0, worst_px = 0, worst_rad = 0;
  for (int i = 0; i < kFrames; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.png", i + 1);
    ImageU8 img;
    REQUIRE(io::read_image(dir + name, &img).ok());
    Measurements m;
    REQUIRE(fe.process(img, i, &m, i / 25.0).ok());
    CHECK(fe.times().detected == (i == 0));  // one detection, then tracking
    // the ROI the body net ran on: from Holistic's detection on frame 0, else the ROI Holistic made
    // on the previous frame (the fixture's pose_detection / pose_roi lines)
    REQUIRE(fe.body_roi_valid);
    RotatedRect want;
    if (i == 0) {
      REQUIRE(ref[0].has_detection);
      want = body_roi_from_alignment(ref[0].detection_kp[0], ref[0].detection_kp[1]);
    } else {
      REQUIRE(ref[i - 1].has_roi);
      want = ref[i - 1].next_roi;
    }
    const RotatedRect& got = fe.body_roi;
    const double droi = std::fmax(std::fmax(std::fabs(got.cx - want.cx), std::fabs(got.cy - want.cy)),
                                  std::fmax(std::fabs(got.w - want.w), std::fabs(got.h - want.h)));
    worst_px = std::fmax(worst_px, droi);
    worst_rad = std::fmax(worst_rad, std::fabs(double(normalize_radians(got.rotation - want.rotation))));
    const Agreement a = compare_with_holistic(m, ref[i], kMinVisible);
    CHECK_MESSAGE(a.same_found, "frame " << i << ": " << a.found_note);
    REQUIRE(a.body_n > 0);
    const double frac = a.body_mean_px / a.body_box_h;
    CHECK_MESSAGE(frac <= kBodyFracOfBoxHeight, "frame " << i << ": body " << 100 * frac << "% of the box height");
    sum += frac;
  }
  MESSAGE("franck, first " << kFrames << " frames: body mean " << 100 * sum / kFrames
                             << "% of the box height; body ROI vs Holistic's: " << worst_px << " px, " << worst_rad
                             << " rad at worst");
  CHECK(worst_px <= kRoiTolPx);
  CHECK(worst_rad <= kRoiTolRad);
  mtc_test::run_sh("rm -rf '" + dir + "'");
}

TEST_CASE("frontend output is identical for 1 and 2 threads; tracked frames run the nets concurrently, allocating nothing") {
  const std::string models = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!models.empty());
  measure::FrontendOptions opt;
  opt.models_dir = models.substr(0, models.rfind('/'));
  ImageU8 img, still;
  REQUIRE(io::read_image(mtc_test::asset_path("messi5.jpg"), &img).ok());  // body + both hands + face
  REQUIRE(io::read_image(mtc_test::asset_path("grace_hopper.jpg"), &still).ok());
  const int kFrames = 3;  // detection, then two tracked frames
  std::string js[2][kFrames + 1];
  for (int t = 0; t < 2; ++t) {
    ThreadPool pool(t + 1);
    measure::Frontend fe;
    REQUIRE(fe.init(opt, &pool).ok());
    Measurements m;
    for (int f = 0; f < kFrames; ++f) {
      uint64_t allocs = 0;
      {
        mtc_test::AllocCounter count;
        REQUIRE(fe.process(img, f, &m).ok());
        allocs = count.count();
      }
      if (f > 0) {
        CHECK(allocs == 0);
        CHECK(!fe.times().detected);
        CHECK(fe.times().concurrent == (t == 1));  // 2 threads: body, hands, face as tasks
      }
      CHECK(m.hand[0].found);
      CHECK(m.hand[1].found);
      CHECK(m.face_found);
      js[t][f] = to_json(m);
    }
    measure::FrontendOptions o2 = opt;  // a still, untracked, body only
    o2.tracking = false;
    o2.hands = o2.face = false;
    measure::Frontend fs;
    REQUIRE(fs.init(o2, &pool).ok());
    REQUIRE(fs.process(still, 0, &m).ok());
    js[t][kFrames] = to_json(m);
  }
  for (int f = 0; f <= kFrames; ++f) CHECK(js[0][f] == js[1][f]);
}
}

TEST_SUITE("measure") {
TEST_CASE("frontend follows a person: tracked frames skip the detector, allocate nothing; leaving and re-entering re-detects") {
  const std::string models = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!models.empty());
  measure::FrontendOptions opt;
  opt.models_dir = models.substr(0, models.rfind('/'));
  measure::Frontend fe;
  REQUIRE(fe.init(opt, nullptr).ok());
  ImageU8 person, nobody;
  REQUIRE(io::read_image(mtc_test::asset_path("messi5.jpg"), &person).ok());
  REQUIRE(io::read_image(mtc_test::repo_path("fixtures/holistic/noperson.png"), &nobody).ok());
  Measurements m;
  REQUIRE(fe.process(person, 0, &m).ok());
  CHECK(fe.times().detected);
  CHECK(m.body_found);
  const float x0 = m.body[kNose].x;
  uint64_t allocs = 0;
  {
    mtc_test::AllocCounter count;
    REQUIRE(fe.process(person, 1, &m).ok());  // tracked: ROI from frame 0's landmarks
    allocs = count.count();
  }
  CHECK(allocs == 0);
  CHECK(!fe.times().detected);
  CHECK(m.body_found);
  CHECK(m.hand[0].found);
  CHECK(m.face_found);
  CHECK(m.hand[0].handedness_agrees == (m.hand[0].handedness < 0.5f));
  CHECK(std::fabs(m.body[kNose].x - x0) < 0.01f * float(person.width()));  // same image, same answer
  REQUIRE(fe.process(nobody, 2, &m).ok());  // the person leaves
  CHECK(!m.body_found);
  CHECK(!m.hand[0].found);
  {
    mtc_test::AllocCounter count;
    REQUIRE(fe.process(person, 3, &m).ok());  // ... and comes back: found again by the detector
    allocs = count.count();
  }
  CHECK(allocs == 0);  // a detection frame allocates nothing either
  CHECK(fe.times().detected);
  CHECK(m.body_found);
}
}
