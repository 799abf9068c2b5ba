// measure/roi.h — regions of interest for the landmark nets, from detections or from landmarks
// (tracking). All points and ROIs are in image px (see geometry.h); rotation conventions as in
// geometry.h. These follow the rules of MediaPipe's pose / hand / face graphs, re-derived.
#pragma once
#include "measure/geometry.h"

namespace mtc {
namespace measure {

// Body ROI from the detector's first two keypoints or the body net's auxiliary rows 33/34
// (hip centre, scale point): alignment_roi(k0, k1, 1.25).
RotatedRect body_roi_from_alignment(Vec2 hip_centre, Vec2 scale_point);

// Hand ROI from the body's wrist, index-knuckle and pinky-knuckle landmarks (one side).
// Middle knuckle m = (2 index + pinky) / 3 (MediaPipe's estimate); d = |m - wrist|; the crop is
// centred at wrist + kHandFromBodyCentre * (m - wrist), side kHandFromBodySide * d, rotated so
// wrist -> m points up.
constexpr float kHandFromBodyCentre = 1.3f;
constexpr float kHandFromBodySide = 4.0f;
RotatedRect hand_roi_from_body(Vec2 wrist, Vec2 index, Vec2 pinky);

// Hand ROI from 21 hand landmarks (tracking): rotation from the wrist to the middle of the
// knuckles ((index+ring)/2 averaged with middle MCP) pointing up; box = the bounding box of the
// 12 palm landmarks (wrist, thumb CMC/MCP/IP, MCP+PIP of each finger) in that rotated frame,
// shifted 0.1 of its height towards the fingers, squared on the long side, scaled 2.0.
RotatedRect hand_roi_from_hand(const Vec2* lm21);

// Face ROI from the body's 11 face landmarks (nose .. mouth): rotation from the right eye to the
// left eye pointing right; centre = bounding-box centre in that frame; side = long side * 2.2.
constexpr float kFaceFromBodyScale = 2.2f;
RotatedRect face_roi_from_body(const Vec2* body33);

// Face ROI from 468 face-mesh landmarks (tracking): rotation from vertex 33 to 263 pointing
// right; axis-aligned bounding box of all vertices, scaled 1.5, squared on the long side.
RotatedRect face_roi_from_mesh(const Vec2* lm468);

}  // namespace measure
}  // namespace mtc
