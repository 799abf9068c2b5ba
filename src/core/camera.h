// core/camera.h — the pinhole camera every stage shares.
//
// Camera frame: metres, x right, y down, z forward (into the scene). Image frame: pixels as in
// core/image.h. K = [fx 0 cx; 0 fy cy; 0 0 1]; a point X = (x, y, z), z > 0, projects to
// u = fx x / z + cx, v = fy y / z + cy. Default intrinsics for a W x H frame:
// fx = fy = max(W, H), cx = W / 2, cy = H / 2 (about 53 degrees across the larger side).
#pragma once
#include <algorithm>

namespace mtc {

struct PinholeCamera {
  double fx = 1, fy = 1, cx = 0, cy = 0;
  int width = 0, height = 0;  // pixels

  static PinholeCamera default_for(int w, int h, double focal_px = 0) {
    PinholeCamera c;
    const double f = focal_px > 0 ? focal_px : double(std::max(w, h));
    c.fx = c.fy = f;
    c.cx = 0.5 * w;
    c.cy = 0.5 * h;
    c.width = w;
    c.height = h;
    return c;
  }
  // Projects camera-frame metres to image pixels; z must be > 0.
  void project(const double X[3], double uv[2]) const {
    const double iz = 1.0 / X[2];
    uv[0] = fx * X[0] * iz + cx;
    uv[1] = fy * X[1] * iz + cy;
  }
  // d(u,v)/d(x,y,z) as a row-major 2x3 block.
  void project_jacobian(const double X[3], double J[6]) const {
    const double iz = 1.0 / X[2], iz2 = iz * iz;
    J[0] = fx * iz; J[1] = 0;       J[2] = -fx * X[0] * iz2;
    J[3] = 0;       J[4] = fy * iz; J[5] = -fy * X[1] * iz2;
  }
};

}  // namespace mtc
