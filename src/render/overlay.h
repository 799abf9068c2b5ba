// render/overlay.h — drawing results over a frame for a person to look at: the mesh shaded
// with a Lambert headlight, line segments / skeletons, and points.
//
// Frames: RGB8 images (3 channels), pixels as in core/image.h (pixel i covers [i, i + 1));
// 2D positions in pixels, mesh in camera metres (render/raster.h). Nothing allocates.
#pragma once
#include <cstdint>

#include "core/image.h"
#include "render/raster.h"

namespace mtc {
namespace render {

struct Rgb {
  uint8_t r = 255, g = 255, b = 255;
};

// Blends COLOR * shade over every pixel RASTER covers, shade = ambient + (1 - ambient) * |cos|
// of the angle between the triangle normal and the ray to the camera (headlight Lambert).
// RASTER must hold MESH rasterized at FRAME's size.
Status draw_shaded_mesh(ImageU8* frame, const Rasterizer& raster, const MeshView& mesh, Rgb color, float alpha = 0.6f,
                        float ambient = 0.25f);

// A segment from (x0, y0) to (x1, y1), `thickness` pixels wide (pixels whose centre is closer than
// thickness/2 to the segment), clipped to the frame.
void draw_line(ImageU8* frame, double x0, double y0, double x1, double y1, Rgb color, double thickness = 2.0);
// A filled disc of the given radius at (x, y).
void draw_point(ImageU8* frame, double x, double y, double radius, Rgb color);
// Lines between points[2*a] and points[2*b] for each pair (a, b) of PAIRS (num_pairs x 2), and a
// dot at each endpoint; pairs with an index outside [0, num_points) or a NaN point are skipped.
void draw_skeleton(ImageU8* frame, const double* points, int num_points, const int* pairs, int num_pairs, Rgb line,
                   Rgb joint, double thickness = 2.0);

// The decimal digits of VALUE (>= 0) at (x, y) (top-left corner of the first digit), each digit a
// 3 x 5 block font scaled to SCALE pixels per cell, on a dark box one cell wider on every side
// so it reads over any frame; clipped to the frame.
void draw_number(ImageU8* frame, int x, int y, int value, int scale, Rgb color);
// A distinct colour for person ID (a fixed palette of 8, then repeating).
Rgb person_color(int id);

}  // namespace render
}  // namespace mtc
