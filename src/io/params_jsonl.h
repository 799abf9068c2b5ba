// io/params_jsonl.h — params.jsonl: one JSON object per line, one line per frame, flushed after
// every line (a killed run leaves a file that is valid line by line; at most the line being
// written is lost, and a partial last line has no '\n').
//
// ===================================== SCHEMA "mtc.params/0.2" (draft) ===================================
// Every line is one object with these keys, in this order (readers must ignore unknown keys;
// a change that removes or re-means a key bumps the version):
//   "schema":  "mtc.params/0.2"
//   "frame":   integer, 0-based index of the frame in the input stream
//   "time":    seconds, frame / fps (null when the input has no frame rate)
//   "person":  true when a person was found and fitted in this frame; when false, the model
//              keys below are omitted
//   "image":   {"width": px, "height": px}
//   "camera":  {"fx","fy","cx","cy"} pinhole intrinsics in pixels (core/camera.h: image frame,
//              x right, y down, origin at the top-left pixel corner)
//   "theta":   [[ax,ay,az], ...] per joint axis-angle in radians, the model's local joint
//              rotations (62 joints for the full model: body + hands)
//   "phi":     [..] shape coefficients (shared across the sequence)
//   "sigma":   [..] facial expression coefficients
//   "t":       [x,y,z] root translation, camera frame (x right, y down, z forward), metres
//   "confidence": {"body","left_hand","right_hand","face","feet"} each in [0,1]
//   "seen":    {"body","left_hand","right_hand","face","feet"} false for parts not measured in
//              this frame (their parameters come from the prior / previous frame)
// Schema "mtc.params/0.2" (the default world-frame output, `mtc capture` without --frame camera)
// has every key above plus:
//   "world":   after "camera", on every line: {"R": [9 numbers, row-major], "t": [x,y,z]}, the
//              camera-to-world transform X_world = R X_cam + t (capture/world_frame.h: metres,
//              Y up, floor y = 0, origin under the first seen pelvis, +Z its facing direction),
//              as estimated causally from the frames up to this one (so a reader of a live
//              stream can use it at once; motion.bvh/.glb use the whole-sequence estimate, in
//              world.json); null before the first frame with a person.
//   "contact": after "seen", with a person: {"left_heel","left_toe","right_heel","right_toe"}
//              booleans, the sole point under that joint touching the floor in this frame
//              (capture/world_frame.h, FootContactDetector).
// --frame camera writes the 0.1 lines unchanged.
// Several people (`mtc capture --max-people N`, N > 1): each frame writes one line per fitted
// person, the keys above with "person_id" (integer, never reused within a run) after "frame",
// then one line listing who is present:
//   {"schema":"mtc.params/0.2","frame":F,"time":T,"people":[id, ...]}   (ids ascending, may be [])
// A person line always has "person": true. In the world frame it carries "world" (the causal
// estimate over every person fitted up to this frame, the same on every line of the frame) and
// that person's "contact" as the one-person lines do; with --frame camera it has neither key.
// With N = 1 the file is one line per frame as above, without "person_id" and without the
// "people" line. Several-people lines always carry schema 0.2 (kParamsSchemaWorld).
// Numbers: shortest round-trip decimal of the float value (io/text.h); NaN/Inf are written as
// null. Output is byte-identical for identical inputs.
// ===========================================================================================================
#pragma once
#include <cstdint>
#include <string>

#include "core/status.h"
#include "io/file.h"

namespace mtc {
namespace io {

constexpr const char* kParamsSchema = "mtc.params/0.1";
constexpr const char* kParamsSchemaWorld = "mtc.params/0.2";

enum Part { kPartBody = 0, kPartLeftHand, kPartRightHand, kPartFace, kPartFeet, kPartCount };
const char* part_name(int part);  // "body", "left_hand", ...

// One frame's record. Arrays are borrowed (caller-owned), so filling it does not allocate.
struct FrameParams {
  int64_t frame = 0;
  int person_id = -1;  // >= 0: written as "person_id" (several people); -1: omitted
  double time = 0;
  bool time_known = true;
  bool person = false;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  const float* theta = nullptr;  // joint_count x 3
  int joint_count = 0;
  const float* phi = nullptr;
  int phi_count = 0;
  const float* sigma = nullptr;
  int sigma_count = 0;
  float t[3] = {0, 0, 0};
  float confidence[kPartCount] = {0, 0, 0, 0, 0};
  bool seen[kPartCount] = {false, false, false, false, false};
  // Schema 0.2 (null world_R: the 0.1 line): camera-to-world R (9, row-major) and t (3), or
  // world_known false for "world":null; foot contacts in io::Contact order.
  const double* world_R = nullptr;
  const double* world_t = nullptr;
  bool world_known = false;
  bool contact[4] = {false, false, false, false};
};
enum Contact { kLeftHeel = 0, kLeftToe, kRightHeel, kRightToe };

class ParamsWriter {
 public:
  // Creates PATH; LINE_CAPACITY reserves the line buffer (start-up) so write() does not allocate.
  Status open(const std::string& path, size_t line_capacity = 16384);
  // Formats, writes and flushes one line.
  Status write(const FrameParams& p);
  // The frame's "people" line (several people): IDS[0..N), ascending.
  Status write_people(int64_t frame, bool time_known, double time, const int* ids, int n);
  Status close();
  // The line write() would produce, without the newline (tests, stdout output).
  static void format(const FrameParams& p, std::string* line);
  static void format_people(int64_t frame, bool time_known, double time, const int* ids, int n, std::string* line);

 private:
  Status write_line_();
  OutFile f_;
  std::string line_;
};

}  // namespace io
}  // namespace mtc
