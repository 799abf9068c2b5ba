// fit/from_measurements.h — stage 1's Measurements (measure/measurements.h) as the fitter's
// FitFrame for the synthetic skeleton's keypoint layout (fit/skeleton.h).
//
// 2D keypoints: image px and confidences copied (BlazePose body 33 + derived mid-hip/shoulder,
// 21 per hand in MediaPipe order, 12 of the 468 face-mesh landmarks: brows, eye corners, nose tip
// and base, lip top and bottom; no contour, App. C.2). As App. C.2 the hand net's own wrist is
// not used in 2D (the body's wrist is). Part orientations (Eq. 3.1): unit vectors between the
// nets' metric world landmarks (camera axes) of the part's two keypoints, confidence = the
// smaller keypoint confidence; body parts from the body's world landmarks, hand parts from the
// hand's. Upper-body input (both knees below min_leg_confidence) sets FitFrame::upper_body.
#pragma once
#include "fit/fitter.h"
#include "fit/skeleton.h"
#include "measure/measurements.h"

namespace mtc {
namespace fit {

void frame_from_measurements(const measure::Measurements& m, const Layout& layout, FitFrame* f,
                             double min_leg_confidence = 0.5);

}  // namespace fit
}  // namespace mtc
