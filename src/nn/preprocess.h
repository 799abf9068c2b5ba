// nn/preprocess.h — the one documented rule that turns a photo into a network input tensor, used
// by `mtc nn-run`, the golden generator (tools/reference/) and the tests.
//
// Rule (image frame: pixels, x right, y down, origin at the top-left pixel's corner):
//   1. centre square crop: side S = min(W, H), left x0 = (W - S) / 2, top y0 = (H - S) / 2
//      (integer division);
//   2. bilinear resize of the S x S crop to N x N (N = the net's input side) with half-pixel
//      centres: output pixel (i, j) samples the image at x = x0 + (j + 0.5) * S / N - 0.5,
//      y = y0 + (i + 0.5) * S / N - 0.5 (pixel centres at integer + 0.5 become integers here),
//      neighbours clamped to the crop, weights in double;
//   3. RGB order, value v / 255 mapped linearly onto the net's input range [lo, hi]:
//      [-1, 1] for blazepose-detector (MediaPipe pose detection), [0, 1] for every other net
//      (pose/hand/face landmark nets, palm detector); movenet-multipose (MoveNet MultiPose, an
//      int32 input) takes [0, 255] rounded to integers.
// The result is an N x N x 3 float32 tensor, NHWC with batch 1. The goldens are made by feeding
// TFJS this exact tensor (tools/reference/make_goldens.sh dumps it with `mtc nn-run
// --dump-input`), so resize differences between libraries never enter the comparison.
#pragma once
#include <string>

#include "core/image.h"
#include "core/status.h"

namespace mtc {
namespace nn {

struct InputRange {
  float lo = 0.f, hi = 1.f;
  bool integer = false;  // values rounded to the nearest integer (a net with an int32 input)
};
// The input range of a net by its model name (file stem, e.g. "blazepose-detector").
InputRange input_range_for(const std::string& net_name);

// Decodes PATH (PNG, JPEG, BMP, ... via stb_image) into RGB8; refuses images over the caps of
// core/image.h. Errors name the file and stb's reason.
Status load_image_rgb(const std::string& path, ImageU8* out);

// Steps 1-3 above into OUT (n * n * 3 floats). IMG must be RGB8.
void preprocess_square(const ImageU8& img, int n, InputRange range, float* out);

}  // namespace nn
}  // namespace mtc
