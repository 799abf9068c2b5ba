// measure/overlay.h — draws Measurements onto an RGB8 copy of the frame (image px, the frame's
// own pixel grid): body skeleton (kBodyParts), hands (kHandParts), face-mesh points and contours,
// and each part's 3D orientation P̂ as a short arrow from the part's 2D midpoint along (x, y) of
// P̂, coloured by its z (red: towards the camera, blue: away). Tiny own line/point rasteriser.
#pragma once
#include <cstdint>

#include "core/image.h"
#include "measure/geometry.h"
#include "measure/measurements.h"

namespace mtc {
namespace measure {

struct Rgb {
  uint8_t r, g, b;
};
// Anti-aliasing free, clipped to the image; THICK px wide (>= 1).
void draw_line(ImageU8* img, Vec2 a, Vec2 b, Rgb c, int thick);
void draw_dot(ImageU8* img, Vec2 p, int radius, Rgb c);
void draw_roi(ImageU8* img, const RotatedRect& r, Rgb c);
void draw_measurements(ImageU8* img, const Measurements& m, float min_conf);

}  // namespace measure
}  // namespace mtc
