// measure/pof.h — 3D Part Orientation Fields (the paper's Section 3.2, Eq. 3.2) and their
// decoding into part orientations (Section 3.3.1), the interface a POF-predicting net (the
// paper's own CNN) would use to feed the same Measurements as the landmark nets do.
//
// Frames: a field covers a W x H pixel grid (image px or a crop's px; the keypoints given must
// be in the same frame; pixel (i,j)'s centre is (i+0.5, j+0.5)). Each field L_(m,n) is H x W x 3
// floats, interleaved (x, y, z) of the part's unit orientation in the camera frame.
#pragma once
#include "measure/geometry.h"
#include "measure/measurements.h"

namespace mtc {
namespace measure {

// Eq. 3.2: L(x) = P̂ for pixel centres x inside the rectangle of half-width HALF_WIDTH px around
// the segment J_M -> J_N (from J_M to J_N along the segment, |distance to the line| <= half
// width), 0 elsewhere. Writes every pixel of L (W*H*3 floats). No allocation.
void render_pof(Vec2 j_m, Vec2 j_n, const Orientation& dir, float half_width, int w, int h, float* L);

// Section 3.3.1: averages L along the segment J_M -> J_N at SAMPLES evenly spaced points
// (bilinear), and normalises. conf = |mean| (1 when every sample carries the same unit vector,
// lower where the field is noisy or zero); a zero mean gives conf 0 and a zero vector.
Orientation decode_pof(const float* L, int w, int h, Vec2 j_m, Vec2 j_n, int samples);

}  // namespace measure
}  // namespace mtc
