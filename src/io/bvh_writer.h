// io/bvh_writer.h — Biovision BVH: the skeleton's hierarchy and per-frame rotations.
//
// HIERARCHY: joints in depth-first order (children in index order), each "JOINT name" with
// OFFSET = SkeletonDesc offset * scale; the root has OFFSET 0 0 0 and 6 channels
// "Xposition Yposition Zposition Zrotation Xrotation Yrotation" (its position channels carry the
// root's world position, so every reader agrees on where it is); other joints have the 3
// rotation channels. A joint with no children gets an "End Site" at half its own offset.
// MOTION: "Frames: F", "Frame Time: 1/fps", one line per frame, values in the hierarchy's
// depth-first order, angles in degrees.
// Euler order ZXY (the channel order): the local rotation is R = Rz(z) * Rx(x) * Ry(y), acting
// on column vectors in the parent's frame. Decomposition: x = asin(R21), z = atan2(-R01, R11),
// y = atan2(-R20, R22); at gimbal lock (|R21| ~ 1) y = 0 and z = atan2(R10, R00).
// Numbers: fixed 6 decimals (BVH readers use scanf-style parsing). Written atomically.
#pragma once
#include <string>
#include <vector>

#include "core/status.h"
#include "io/desc.h"

namespace mtc {
namespace io {

struct BvhOptions {
  double scale = 1.0;          // metres -> BVH units (100 for centimetres)
  bool camera_to_yup = false;  // see io/desc.h
  // Per joint (empty: none): a leaf joint marked here is not a JOINT but its parent's "End
  // Site", at its own offset (fingertips: leaves whose rotation moves nothing). Its parent must
  // have no other child.
  std::vector<bool> end_site;
};

Status write_bvh(const std::string& path, const SkeletonDesc& skel, const MotionFrames& motion, const BvhOptions& opt);

// Row-major R -> ZXY Euler angles in radians (z, x, y) such that R = Rz Rx Ry.
void matrix_to_euler_zxy(const float R[9], double* z, double* x, double* y);

}  // namespace io
}  // namespace mtc
