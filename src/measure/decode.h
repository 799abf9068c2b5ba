// measure/decode.h — small decoders of landmark-net outputs shared by the pipeline and tests.
// Frames: "normalised crop units" are crop px / crop size ([0,1] over the net input, x right,
// y down); heatmaps are H x W x C floats (NHWC, batch 1).
#pragma once

namespace mtc {
namespace measure {

// MediaPipe's heatmap refinement of one landmark (channel LM): weighted mean of the heatmap over
// a 7x7 window around the landmark's cell, applied when the window's maximum reaches 0.5. The
// heatmap is already a sigmoid. Coordinates follow MediaPipe's convention: cell index / size (no
// half-cell offset; measured against the Holistic peer, the half-cell variant is 2x worse). A
// landmark whose cell is outside the heatmap is left as it is. MediaPipe refines every row the
// heatmap has a channel for (the body's 39, alignment rows included).
// *NX, *NY: normalised crop units, updated in place.
void refine_from_heatmap(const float* hm, int hw, int hh, int ch, int lm, float* nx, float* ny);

}  // namespace measure
}  // namespace mtc
