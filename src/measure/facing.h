// measure/facing.h — which way the person faces the camera, as BlazePose's landmarks say, and
// the swap of their left/right labelling for a frame judged to be labelled the wrong way round.
//
// Frames and units: 2D keypoints in image px (x right, y down); world landmarks in metres,
// hip-centred, camera axes (x right, y down, z forward), as measure/measurements.h.
//
// Why a swap and a depth mirror: under weak perspective a body X and its mirror image through a
// plane parallel to the image (z -> -z about the hip centre) project to the same 2D points. The
// mirror image of a person, with left and right relabelled, is again a person, facing the other
// way. A net that takes a person seen from behind for one seen from the front (or the reverse)
// therefore gives that relabelled mirror image: its 2D "left" points are the subject's right
// ones and its depths are mirrored. Undoing it is the same operation: swap every left/right
// pair (2D and world), negate the world depths, swap the hands and the feet.
#pragma once

#include "measure/measurements.h"

namespace mtc {
namespace measure {

// The body's facing from the world landmarks: the z component of left x up, with left = (left
// shoulder + left hip) − (right shoulder + right hip) and up = shoulders' centre − hips' centre
// (camera axes, y down, so "up" points to −y on an upright body). Negative: the body faces the
// camera (its front is towards −z); positive: it shows its back. Metres² (about ±0.2 for a
// body seen straight from the front or the back, near 0 in a side view). 0 without a body.
float world_facing(const Measurements& m);

// Swaps the left/right labelling of the body (all 33 BlazePose landmarks: 2D, confidences and
// world landmarks), negates the world landmarks' z (the depth mirror above), swaps the two
// hands (their keypoints and world landmarks are the hand net's own, measured on the pixels, so
// each hand keeps them and only changes side) and recomputes the derived keypoints, part
// orientations (Eq. 3.1) and feet (finish_body). The face is left as it is. Applying it twice
// restores M exactly. Allocation-free.
void swap_facing(Measurements* m);

// The front/back guard on video: BlazePose's facing (world_facing) flipping sign between two
// consecutive frames, each beyond ±clear (clearly front or clearly back), is a relabelling, not
// a turn: a body turns through the side view, where the facing is near 0. The guard keeps the
// labelling that continues the previous frame's facing.
struct FacingGuard {
  float clear = 0.1f;  // m² (capture::kFacingClear)
  bool swap = false;   // the current frame is to be fitted with swap_facing applied
  float prev = 0;      // BlazePose's facing on the previous frame (as measured, before any swap)
  // WF: this frame's world_facing as measured; CONTINUING: the previous frame was this person's
  // and fitted (false: the labelling restarts as BlazePose's). Returns swap.
  bool update(float wf, bool continuing) {
    if (!continuing) {
      swap = false;
    } else if (wf * prev < 0 && (wf > clear || wf < -clear) && (prev > clear || prev < -clear)) {
      swap = !swap;
    }
    prev = wf;
    return swap;
  }
};

}  // namespace measure
}  // namespace mtc
