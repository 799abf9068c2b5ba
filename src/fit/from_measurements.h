// fit/from_measurements.h — stage 1's Measurements (measure/measurements.h) as the fitter's
// FitFrame for any KeypointSource layout: Layout::meas_kind/side/row say which landmark
// measures each keypoint (fit/skeleton.h and fit/model_source.h fill them).
//
// 2D keypoints: image px and confidences copied (BlazePose body 33 + derived mid-hip/shoulder,
// 21 per hand in MediaPipe order, the face-mesh landmarks the layout lists: brows, eyes, nose,
// lips, no contour, App. C.2). As App. C.2 the hand net's own wrist is
// not used in 2D (the body's wrist is). Part orientations (Eq. 3.1): unit vectors between the
// nets' metric world landmarks (camera axes) of the part's two keypoints, confidence = the
// smaller keypoint confidence; body parts from the body's world landmarks, hand parts from the
// hand's. A leg is seen when its knee and ankle confidences reach min_leg_confidence and its
// heel and toe are inside the frame; unseen legs' terms are dropped, and with neither leg seen
// the frame is upper-body input (FitFrame::upper_body, Section 4.5).
#pragma once
#include "fit/fitter.h"
#include "measure/measurements.h"

namespace mtc {
namespace fit {

void frame_from_measurements(const measure::Measurements& m, const Layout& layout, FitFrame* f,
                             double min_leg_confidence = 0.5);

// With the world's down direction g known in the camera frame (unit): turns every part
// orientation f->dir by the smallest rotation taking the image's down direction ŷ = (0, 1, 0)
// to g. The landmark nets' world landmarks come out upright in the camera frame as if the
// camera were level (measured on the rendered benchmark: the body's tilt error is about the
// camera's elevation, docs/e2e.md), so their vertical is the camera's ŷ, not gravity.
void orientations_to_gravity(const double g[3], FitFrame* f);

}  // namespace fit
}  // namespace mtc
