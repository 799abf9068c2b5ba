// measure/facing.cpp — see facing.h.
#include "measure/facing.h"

#include <utility>

namespace mtc {
namespace measure {

namespace {

// BlazePose's left/right landmark pairs (landmarks.h): eyes (3 each), ears, mouth corners, then
// shoulders to foot tips, each left row followed by its right row.
constexpr int kPairs[][2] = {{kLeftEyeInner, kRightEyeInner}, {kLeftEye, kRightEye}, {kLeftEyeOuter, kRightEyeOuter},
                             {kLeftEar, kRightEar},           {kMouthLeft, kMouthRight}, {kLeftShoulder, kRightShoulder},
                             {kLeftElbow, kRightElbow},       {kLeftWrist, kRightWrist}, {kLeftPinky, kRightPinky},
                             {kLeftIndex, kRightIndex},       {kLeftThumb, kRightThumb}, {kLeftHip, kRightHip},
                             {kLeftKnee, kRightKnee},         {kLeftAnkle, kRightAnkle}, {kLeftHeel, kRightHeel},
                             {kLeftFootIndex, kRightFootIndex}};

}  // namespace

float world_facing(const Measurements& m) {
  if (!m.body_found) return 0;
  const Point3* w = m.body_world;
  const float lx = w[kLeftShoulder].x + w[kLeftHip].x - w[kRightShoulder].x - w[kRightHip].x;
  const float ly = w[kLeftShoulder].y + w[kLeftHip].y - w[kRightShoulder].y - w[kRightHip].y;
  const float ux = 0.5f * (w[kLeftShoulder].x + w[kRightShoulder].x - w[kLeftHip].x - w[kRightHip].x);
  const float uy = 0.5f * (w[kLeftShoulder].y + w[kRightShoulder].y - w[kLeftHip].y - w[kRightHip].y);
  return lx * uy - ly * ux;
}

void swap_facing(Measurements* m) {
  for (const auto& p : kPairs) {
    std::swap(m->body[p[0]], m->body[p[1]]);
    std::swap(m->body_world[p[0]], m->body_world[p[1]]);
  }
  for (int i = 0; i < kBodyCount; ++i) m->body_world[i].z = -m->body_world[i].z;
  std::swap(m->hand[0], m->hand[1]);
  for (int s = 0; s < 2; ++s) m->hand[s].handedness_agrees = (m->hand[s].handedness >= 0.5f) == (s == 1);
  finish_body(m);
}

}  // namespace measure
}  // namespace mtc
