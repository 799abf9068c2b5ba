// measure/geometry.h — crops: rotated square ROIs, the 2x3 affine that travels with a crop, and
// the bilinear warp that fills a net's input tensor.
//
// Frames: image pixels (x right, y down, origin at the top-left corner of the top-left pixel;
// pixel (i,j)'s centre is (i+0.5, j+0.5)). A crop of size W x H has its own pixel frame with the
// same convention. Affine2 A maps crop px -> image px:  p_img = A.m * [p_crop; 1].
// Angles are radians, positive = the ROI's "up" axis turned clockwise in the image (MediaPipe's
// convention: rotation r means the crop's x axis points along (cos r, sin r) in the image).
#pragma once
#include <cstdint>

#include "core/image.h"
#include "core/status.h"

namespace mtc {
namespace measure {

struct Vec2 {
  float x = 0, y = 0;
};

// p_img = [a b c; d e f] * [x y 1]^T
struct Affine2 {
  float a = 1, b = 0, c = 0, d = 0, e = 1, f = 0;
  Vec2 apply(Vec2 p) const { return {a * p.x + b * p.y + c, d * p.x + e * p.y + f}; }
  Vec2 apply_linear(Vec2 v) const { return {a * v.x + b * v.y, d * v.x + e * v.y}; }
  Affine2 inverse() const;
  // (this ∘ o)(p) = this(o(p))
  Affine2 compose(const Affine2& o) const;
  float scale() const;  // sqrt |det|: px of the outer frame per px of the inner frame
};

// A rotated rectangle in image px (MediaPipe's NormalizedRect, un-normalised).
struct RotatedRect {
  float cx = 0, cy = 0;   // centre, image px
  float w = 0, h = 0;     // side lengths, image px
  float rotation = 0;     // radians, see header
};

// Angle wrapped into [-pi, pi).
float normalize_radians(float a);

// The crop->image affine for a crop of CROP_W x CROP_H px that covers ROI exactly.
Affine2 roi_to_affine(const RotatedRect& roi, int crop_w, int crop_h);

// Letterbox: fits an IMG_W x IMG_H image into a DST x DST square keeping aspect ratio, centred,
// zero border. Returns the crop->image affine (crop = the net input square).
Affine2 letterbox_affine(int img_w, int img_h, int dst_w, int dst_h);

// Value range of a net input: v = pixel/255 * (hi - lo) + lo.
struct ValueRange {
  float lo = 0, hi = 1;
};

// Border: what crop pixels outside the image get.
//   kZero: taps outside the image count as 0 (a sample within 1 px of the edge fades to 0).
//   kReplicate: taps are clamped to the nearest edge pixel.
//   kZeroOutside: 0 where the sample point lies outside the image rectangle [0,W]x[0,H] (px,
//     pixel edges at integers), taps clamped like kReplicate inside it. This is what MediaPipe's
//     GPU crop does for BORDER_ZERO where the GL context has no clamp-to-border (WebGL: Holistic
//     in the browser): measured on a 512x600 still, the person detector's letterbox made this way
//     gives Holistic's detection to 0.005 px, kZero a detection 23 px away.
enum class Border { kZero, kReplicate, kZeroOutside };

// Fills DST (dst_w*dst_h*3 floats, NHWC RGB) by sampling the RGB8 image SRC bilinearly at
// A(crop pixel centre). No allocation. Fails on a non-RGB source.
Status warp_to_tensor(const ImageU8& src, const Affine2& crop_to_image, int dst_w, int dst_h, ValueRange range,
                      Border border, float* dst);

// True when the ROI's rotated rectangle and the image overlap by at least MIN_FRAC of the smaller
// of the two areas (estimated on a 32x32 grid over the ROI): a hand ROI must stay mostly inside
// the frame; a body ROI of a head-and-shoulders shot, centred on the hips far below the image and
// much larger than it, still counts as in the frame while it covers the image.
bool roi_in_frame(const RotatedRect& roi, int img_w, int img_h, float min_frac);

}  // namespace measure
}  // namespace mtc
