// capture/foot_contact.h — contact-aware clean-up of a whole clip in the world frame: feet that
// stay planted while they touch the floor.
//
// Input: the 62-joint skeleton (offsets in camera axes, model/body_model.h's tree) and its
// motion with the root in the world frame expressed in camera axes (capture/outputs.cpp: the
// space S with X_world = C X_S, C = diag(1, −1, −1), so the floor is S_y = 0, up is −S_y and
// the floor's directions are S_x, S_z), RotationKind::Matrix.
// Per frame and foot (forward kinematics): the heel and toe sole points, SOLE_H metres below the
// ankle / toe joint along the joint's rest down (+y in camera axes). A foot is planted in a frame
// when its heel sole point is within contact_height of the floor (and, if contact_speed > 0,
// moves less than that along it). Each run of planted frames (at least min_stance_frames) is a
// stance; its anchor is the mean ankle position over the run, its foot orientation that of the
// run's middle frame.
//   1. Root: in every frame with a planted foot the root moves along the floor by the mean of
//      (anchor − ankle) over the planted feet; between stances the shift is interpolated
//      linearly (held before the first and after the last), so the root path stays continuous.
//   2. Legs: in a stance the hip and knee of the planted leg are re-solved (two-bone IK: the knee
//      bends in its current plane to the hip–target distance, then the hip turns the leg onto
//      the target) so the ankle reaches anchor, blended in and out over blend_frames at the
//      stance's ends; the foot takes the stance's orientation (slerp-blended likewise; the
//      ankle's local rotation absorbs the change), the toes follow.
// Bone lengths are unchanged; the pelvis-relative pose changes only in the legs.
#pragma once
#include "io/desc.h"

namespace mtc {
namespace capture {

// contact_height chosen on a tuning clip (tools/anim/foot_sliding.sh: track_eval synth seed 7,
// yaw 40°; the README's figures are on seed 2, yaw 0°). A speed test (contact_speed > 0) is off:
// monocular depth jitter moves even a planted foot by ~10 cm per frame in the raw fit, so speed
// rejected almost every stance there.
struct FootPlantOptions {
  double contact_height = 0.06;  // m
  double contact_speed = 0;      // m/s along the floor; 0: no speed test
  int blend_frames = 3;
  int min_stance_frames = 3;     // shorter runs are not planted
};

struct FootPlantReport {
  int stances = 0;
  int planted_frames[2] = {0, 0};  // per foot (left, right)
};

// SOLE_H[4]: rest heights of the sole points under the left ankle, left toe, right ankle, right
// toe (SolePoint order of capture/world_frame.h). Modifies MOTION in place.
void plant_feet(const io::SkeletonDesc& skel, const double sole_h[4], const FootPlantOptions& opt,
                io::MotionFrames* motion, FootPlantReport* report);

}  // namespace capture
}  // namespace mtc
