// measure/measurements.h — stage 1's output, the interface to stage 2 (fit/). One per frame.
//
// Frames and units
//  - 2D keypoints j_m: image px of the input frame (x right, y down, origin at the top-left corner
//    of the top-left pixel), as the paper's confidence-map maxima would be.
//  - Part orientations P̂_(m,n) (the paper's POF quantity, Eq. 3.1): unit 3D vectors from keypoint
//    m to keypoint n in the camera frame (x right, y down, z forward, core/camera.h), computed from
//    the nets' metric world landmarks after undoing the crop rotation. Only the direction is
//    metric-free; it does not depend on the focal length (the nets' world landmarks are
//    camera-axis aligned, weak-perspective).
//  - body_world: the body net's metric landmarks, metres, hip-centred, camera axes.
//  - face: 468 face-mesh landmarks, image px (z: depth in px scale, relative to the mesh centre).
//  - Confidences are in [0,1]: body keypoints = the net's visibility (sigmoid), derived keypoints
//    = min of their sources; a part = min(conf(parent), conf(child)); hand keypoints = hand flag;
//    face = face flag. A missing part has found = false and confidence 0, nothing else is valid.
// The body part list (parent, child) is kBodyParts below (documented per row); the hand list
// kHandParts (20 parts: wrist -> finger bases, then each finger's 3 bones).
// Fixed size: a Measurements never allocates; copying it is a memcpy.
#pragma once
#include <string>

#include "core/status.h"
#include "measure/landmarks.h"

namespace mtc {
namespace measure {

// Body keypoints of the measurements: BlazePose's 33, then two derived centres.
enum BodyKp : int {
  kMidShoulder = kBodyCount,  // 33: midpoint of the shoulders (the paper's neck joint)
  kMidHip,                    // 34: midpoint of the hips (pelvis)
  kBodyKpCount                // 35
};

struct PartPair {
  int parent, child;
  const char* name;
};
constexpr int kNumBodyParts = 16;
extern const PartPair kBodyParts[kNumBodyParts];
constexpr int kNumHandParts = 20;
extern const PartPair kHandParts[kNumHandParts];

struct Keypoint {
  float x = 0, y = 0;  // image px
  float conf = 0;
};
struct Orientation {
  float x = 0, y = 0, z = 0;  // unit vector, camera frame
  float conf = 0;
};
struct Point3 {
  float x = 0, y = 0, z = 0;
};

struct HandMeasurements {
  bool found = false;
  float flag = 0;        // the hand net's presence score
  float handedness = 0;  // the net's score that this is a right hand (subject's right)
  bool handedness_agrees = false;  // the net's handedness matches the body side it was assigned
  Keypoint kp[kHandCount];
  Orientation part[kNumHandParts];
  Point3 world[kHandCount];  // metres, wrist-relative as the net gives, camera axes
};

struct FootMeasurements {
  Keypoint heel, toe;  // image px (copies of the body's heel / foot-index keypoints)
};

struct Measurements {
  int frame = 0;
  int width = 0, height = 0;  // input frame size, px
  bool body_found = false;
  float body_flag = 0;  // the body net's pose presence score
  Keypoint body[kBodyKpCount];
  Orientation body_part[kNumBodyParts];
  Point3 body_world[kBodyKpCount];
  HandMeasurements hand[2];  // [0] = subject's left, [1] = right
  FootMeasurements foot[2];  // [0] = left, [1] = right
  bool face_found = false;
  float face_flag = 0;
  Keypoint face[kFaceCount];  // conf = face flag
  float face_z[kFaceCount];

  void clear_body();
  void clear_hand(int side);
  void clear_face();
  void clear();  // nothing found
};

// Fills the derived keypoints (kMidShoulder, kMidHip), body part orientations (Eq. 3.1) and
// feet from body[0..32] and body_world[0..32]. Parts whose world segment is shorter than 1 mm
// get confidence 0.
void finish_body(Measurements* m);
// Fills hand->part from hand->world and hand->kp confidences (Eq. 3.1).
void finish_hand(HandMeasurements* h);

// JSON (schema documented in measurements.cpp's header and docs/measurements.md):
std::string to_json(const Measurements& m);
// Parses JSON written by to_json; the message names LABEL (a file) and the first problem.
Status from_json(const std::string& text, const char* label, Measurements* out);

}  // namespace measure
}  // namespace mtc
