// measure/detector.cpp — see detector.h.
#include "measure/detector.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace measure {

AnchorOptions pose_detector_anchor_options() {
  AnchorOptions o;  // defaults are the BlazePose detector's layout
  return o;
}

AnchorOptions palm_detector_anchor_options() {
  AnchorOptions o;
  o.min_scale = 0.1171875f;
  o.input_w = o.input_h = 256;
  return o;
}

Status generate_anchors(const AnchorOptions& o, Anchor* out, int* count) {
  *count = 0;
  if (o.num_layers < 1 || o.num_layers > 8) return Status::Errorf("anchors: num_layers %d not in [1,8]", o.num_layers);
  int n = 0;
  int layer = 0;
  while (layer < o.num_layers) {
    // consecutive layers that share a stride share one feature map: their anchors interleave
    int last = layer;
    while (last + 1 < o.num_layers && o.strides[last + 1] == o.strides[layer]) ++last;
    int per_cell = 0;
    for (int l = layer; l <= last; ++l) per_cell += 1 + (o.interpolated_aspect > 0 ? 1 : 0);
    const int stride = o.strides[layer];
    if (stride <= 0) return Status::Errorf("anchors: stride %d of layer %d must be positive", stride, layer);
    const int fw = (o.input_w + stride - 1) / stride, fh = (o.input_h + stride - 1) / stride;
    if (n + fw * fh * per_cell > kMaxAnchors)
      return Status::Errorf("anchors: %d anchors exceed the capacity %d", n + fw * fh * per_cell, kMaxAnchors);
    for (int y = 0; y < fh; ++y)
      for (int x = 0; x < fw; ++x)
        for (int k = 0; k < per_cell; ++k) {
          out[n].cx = (float(x) + o.offset_x) / float(fw);
          out[n].cy = (float(y) + o.offset_y) / float(fh);
          ++n;
        }
    layer = last + 1;
  }
  // anchor scales (min_scale..max_scale) are not stored: with fixed anchor size the Blaze nets
  // decode against w = h = 1, so only the centres matter
  *count = n;
  return Status::Ok();
}

static float sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

Status decode_detections(const float* raw, const Anchor* anchors, int num_anchors, const DecodeOptions& o,
                         Detection* out, int* count) {
  *count = 0;
  if (o.num_keypoints > kMaxKeypoints)
    return Status::Errorf("decode: %d keypoints exceed the capacity %d", o.num_keypoints, kMaxKeypoints);
  if (o.keypoint_offset + 2 * o.num_keypoints > o.row_stride || o.score_column >= o.row_stride)
    return Status::Errorf("decode: columns do not fit a row of %d floats", o.row_stride);
  int n = 0;
  for (int i = 0; i < num_anchors; ++i) {
    const float* r = raw + size_t(i) * size_t(o.row_stride);
    float s = std::min(std::max(r[o.score_column], -o.score_clip), o.score_clip);
    s = sigmoid(s);
    if (!(s >= o.min_score)) continue;
    Detection d;
    d.score = s;
    const Anchor& a = anchors[i];
    const float cx = r[o.box_offset + 0] / o.scale + a.cx, cy = r[o.box_offset + 1] / o.scale + a.cy;
    const float w = r[o.box_offset + 2] / o.scale, h = r[o.box_offset + 3] / o.scale;
    d.xmin = cx - 0.5f * w;
    d.xmax = cx + 0.5f * w;
    d.ymin = cy - 0.5f * h;
    d.ymax = cy + 0.5f * h;
    d.num_keypoints = o.num_keypoints;
    for (int k = 0; k < o.num_keypoints; ++k) {
      d.kp[k].x = r[o.keypoint_offset + 2 * k] / o.scale + a.cx;
      d.kp[k].y = r[o.keypoint_offset + 2 * k + 1] / o.scale + a.cy;
    }
    if (n < kMaxDetections) {
      out[n++] = d;
    } else {
      // full: replace the weakest kept detection if this one is better
      int worst = 0;
      for (int j = 1; j < n; ++j)
        if (out[j].score < out[worst].score) worst = j;
      if (out[worst].score < d.score) out[worst] = d;
    }
  }
  *count = n;
  return Status::Ok();
}

float box_iou(const Detection& a, const Detection& b) {
  const float ix = std::max(0.f, std::min(a.xmax, b.xmax) - std::max(a.xmin, b.xmin));
  const float iy = std::max(0.f, std::min(a.ymax, b.ymax) - std::max(a.ymin, b.ymin));
  const float inter = ix * iy;
  const float uni = (a.xmax - a.xmin) * (a.ymax - a.ymin) + (b.xmax - b.xmin) * (b.ymax - b.ymin) - inter;
  return uni > 0 ? inter / uni : 0.f;
}

int weighted_nms(Detection* dets, int count, float iou_threshold) {
  // stable insertion sort by score, descending (ties keep anchor order: deterministic; n <= 64,
  // and unlike std::stable_sort it never allocates a temporary buffer)
  for (int i = 1; i < count; ++i) {
    const Detection d = dets[i];
    int j = i - 1;
    while (j >= 0 && dets[j].score < d.score) {
      dets[j + 1] = dets[j];
      --j;
    }
    dets[j + 1] = d;
  }
  bool used[kMaxDetections] = {};
  Detection kept[kMaxDetections];
  int nk = 0;
  for (int i = 0; i < count && i < kMaxDetections; ++i) {
    if (used[i]) continue;
    const Detection& best = dets[i];
    Detection m = best;
    float wsum = 0, xmin = 0, ymin = 0, xmax = 0, ymax = 0;
    Vec2 kp[kMaxKeypoints] = {};
    for (int j = i; j < count && j < kMaxDetections; ++j) {
      if (used[j]) continue;
      if (j != i && box_iou(best, dets[j]) <= iou_threshold) continue;
      used[j] = true;
      const float w = dets[j].score;
      wsum += w;
      xmin += w * dets[j].xmin;
      ymin += w * dets[j].ymin;
      xmax += w * dets[j].xmax;
      ymax += w * dets[j].ymax;
      for (int k = 0; k < best.num_keypoints; ++k) {
        kp[k].x += w * dets[j].kp[k].x;
        kp[k].y += w * dets[j].kp[k].y;
      }
    }
    if (wsum > 0) {
      m.xmin = xmin / wsum;
      m.ymin = ymin / wsum;
      m.xmax = xmax / wsum;
      m.ymax = ymax / wsum;
      for (int k = 0; k < best.num_keypoints; ++k) m.kp[k] = {kp[k].x / wsum, kp[k].y / wsum};
    }
    kept[nk++] = m;
  }
  for (int i = 0; i < nk; ++i) dets[i] = kept[i];
  return nk;
}

Detection detection_to_image(const Detection& d, const Affine2& A, int net_w, int net_h) {
  Detection r = d;
  const Vec2 p0 = A.apply({d.xmin * float(net_w), d.ymin * float(net_h)});
  const Vec2 p1 = A.apply({d.xmax * float(net_w), d.ymax * float(net_h)});
  r.xmin = std::min(p0.x, p1.x);
  r.xmax = std::max(p0.x, p1.x);
  r.ymin = std::min(p0.y, p1.y);
  r.ymax = std::max(p0.y, p1.y);
  for (int k = 0; k < d.num_keypoints; ++k) r.kp[k] = A.apply({d.kp[k].x * float(net_w), d.kp[k].y * float(net_h)});
  return r;
}

RotatedRect alignment_roi(Vec2 k0, Vec2 k1, float scale) {
  RotatedRect r;
  r.cx = k0.x;
  r.cy = k0.y;
  const float dx = k1.x - k0.x, dy = k1.y - k0.y;
  const float side = 2.f * std::sqrt(dx * dx + dy * dy) * scale;
  r.w = r.h = side;
  // image y points down: the angle of K0->K1 measured counter-clockwise on screen is atan2(-dy, dx)
  r.rotation = normalize_radians(1.57079632679489662f - std::atan2(-dy, dx));
  return r;
}

}  // namespace measure
}  // namespace mtc
