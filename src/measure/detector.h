// measure/detector.h — SSD decoding for the BlazePose person detector and the palm detector:
// anchor generation, box + keypoint decode, score sigmoid, weighted non-max suppression, and the
// detection -> alignment ROI rule.
//
// Frames: anchors, decoded boxes and keypoints are in the detector input's normalised frame
// ([0,1] x [0,1] over the letterboxed net input, x right, y down). detection_to_image() maps them
// to image px through the letterbox crop->image affine. Fixed capacity: no allocation after
// init (kMaxAnchors, kMaxDetections).
#pragma once
#include "measure/geometry.h"

namespace mtc {
namespace measure {

// SSD anchor layout (MediaPipe's SsdAnchorsCalculator semantics, our own implementation).
struct AnchorOptions {
  int num_layers = 5;
  float min_scale = 0.1484375f, max_scale = 0.75f;
  int input_w = 224, input_h = 224;
  float offset_x = 0.5f, offset_y = 0.5f;
  int strides[8] = {8, 16, 32, 32, 32};
  float interpolated_aspect = 1.0f;  // adds one anchor per layer of scale sqrt(s_i s_{i+1})
  // aspect ratio 1 and fixed anchor size (w = h = 1) are the only layout the Blaze nets use.
};
AnchorOptions pose_detector_anchor_options();  // blazepose-detector, 224x224 -> 2254 anchors
AnchorOptions palm_detector_anchor_options();  // handdetect (palm), 256x256 -> 2944 anchors

struct Anchor {
  float cx, cy;  // normalised centre; width = height = 1 (fixed anchor size)
};
constexpr int kMaxAnchors = 4096;
// Fills OUT (capacity kMaxAnchors); *count = number written. Fails when over capacity.
Status generate_anchors(const AnchorOptions& o, Anchor* out, int* count);

constexpr int kMaxKeypoints = 8;
struct Detection {
  float score = 0;                  // sigmoid of the raw score
  float xmin = 0, ymin = 0, xmax = 0, ymax = 0;  // box
  int num_keypoints = 0;
  Vec2 kp[kMaxKeypoints];
};

struct DecodeOptions {
  int num_keypoints = 4;     // blazepose: hip centre, scale point, (shoulder centre, scale point)
  // blazepose-detector's 'person' output rows are [score logit, box x y w h, 4 x keypoint x y]
  // (the TFLite model's classificator + regressor outputs, concatenated score first)
  int box_offset = 1;        // column of the box (x, y, w, h) in each row
  int keypoint_offset = 5;   // column of keypoint 0's x
  int score_column = 0;      // column of the raw score (logit)
  int row_stride = 13;       // floats per anchor row
  float scale = 224.f;       // raw offsets are in input px: divide by this
  float score_clip = 100.f;  // raw score clipped to [-clip, clip] before the sigmoid
  float min_score = 0.5f;
};

constexpr int kMaxDetections = 64;
// Decodes RAW (num_anchors rows) against ANCHORS; keeps detections with score >= min_score (the
// best kMaxDetections by score when more pass). No allocation.
Status decode_detections(const float* raw, const Anchor* anchors, int num_anchors, const DecodeOptions& o,
                         Detection* out, int* count);

float box_iou(const Detection& a, const Detection& b);

// Weighted NMS: repeatedly takes the best remaining detection, merges every remaining one with
// IoU > IOU_THRESHOLD into it (box and keypoints averaged with score weights, score kept from the
// best), and removes them. In-place over DETS (sorted by score on return); returns the new count.
int weighted_nms(Detection* dets, int count, float iou_threshold);

// Maps a detection from the letterboxed-input normalised frame to image px.
Detection detection_to_image(const Detection& d, const Affine2& letterbox_crop_to_image, int net_w, int net_h);

// Alignment ROI from two keypoints (image px): centre = K0, side = 2 |K1 - K0| * SCALE,
// rotation turning K0->K1 to point "up" (MediaPipe's AlignmentPointsRects with target 90°).
RotatedRect alignment_roi(Vec2 k0, Vec2 k1, float scale);

}  // namespace measure
}  // namespace mtc
