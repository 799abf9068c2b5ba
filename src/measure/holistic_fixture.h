// measure/holistic_fixture.h — reader of the MediaPipe Holistic reference landmarks written by
// tools/holistic_peer/drive.js (format documented there), plus the agreement metrics the issue
// asks for. Units: image px (x right, y down, origin at the top-left corner), pose_world metres.
// hand[0] = subject's left, hand[1] = right.
#pragma once
#include <string>

#include "core/status.h"
#include "measure/geometry.h"
#include "measure/landmarks.h"
#include "measure/measurements.h"

namespace mtc {
namespace measure {

struct HolisticFrame {
  std::string name;
  int width = 0, height = 0;
  float send_ms = 0;     // the peer's time for this frame (ms); stills: from a reset graph
  float tracked_ms = 0;  // stills: median time re-sending the same image without reset (0: absent)
  int pose_n = 0, hand_n[2] = {0, 0}, face_n = 0;
  float pose[kBodyCount][4];        // x, y, z, visibility
  float pose_world[kBodyCount][4];
  float hand[2][kHandCount][4];
  float face[kFaceCount][4];
  // the person detection, on frames that ran the detector: score, hip centre, scale point (px)
  bool has_detection = false;
  float detection_score = 0;
  Vec2 detection_kp[2];
  // the body ROI the peer made from this frame's filtered alignment landmarks for the next frame
  // (px; rotation in radians, MediaPipe's sign = ours)
  bool has_roi = false;
  RotatedRect next_roi;
};

// Reads up to MAX frames from PATH into OUT; *COUNT (optional) = frames read. Fails naming the
// file and line on a malformed block.
Status load_holistic_frames(const std::string& path, HolisticFrame* out, int max, int* count = nullptr);

// Agreement of ours with the peer, as the issue defines it.
struct Agreement {
  int body_n = 0;           // body keypoints both sides mark visible (>= 0.5)
  float body_mean_px = 0;   // mean 2D distance over them
  float body_box_h = 0;     // the peer's person box height (px) over its visible keypoints
  int hand_n[2] = {0, 0};
  float hand_mean_px[2] = {0, 0};
  float hand_box[2] = {0, 0};  // the peer's hand box size (max side, px)
  float face_mean_px = 0;
  float face_box = 0;
  bool same_found = true;   // body / each hand / face found by both or by neither
  std::string found_note;   // which differ
};
Agreement compare_with_holistic(const Measurements& ours, const HolisticFrame& ref, float min_visibility);

}  // namespace measure
}  // namespace mtc
