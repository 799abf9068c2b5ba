// weights_tool/skin_heat.h — linear-blend-skinning weights by heat diffusion over the mesh
// surface ("bone heat", Baran & Popović, Automatic Rigging and Animation of 3D Characters,
// SIGGRAPH 2007; written from the paper's description).
//
// For every bone j, its weight field w_j over the vertices solves
//     (L + M·H) w_j = M·H·p_j
// L      the cotangent Laplacian (stiffness form, negative cotangents clamped to 0 so the system
//        is an M-matrix and every w_j lies in [0, 1]);
// M      the lumped (barycentric) vertex area;
// H_ii   = c / d_i², d_i the distance from vertex i to its nearest *visible* bone (the straight
//        segment vertex -> closest bone point crosses no other triangle of the mesh), c = 1;
// p_j(i) = 1 when bone j is that nearest visible bone (ties shared), else 0.
// The Σ_j w_j = 1 property follows from Σ_j p_j = 1 (same matrix for every bone). The fields
// diffuse along the surface, so an arm hanging next to the waist does not pull the waist, and
// the transition across every joint is smooth. The caller's ALLOWED(vertex, joint) restricts
// which bones a vertex may see and keep (fingers to their own bones, the face to the head);
// weights of disallowed joints are zeroed after the solve and each vertex renormalised.
//
// Units: whatever the mesh uses (the equation is scale invariant: L is dimensionless, M·H too).
#pragma once
#include <array>
#include <functional>
#include <vector>

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Dense>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include "core/status.h"

namespace wt {

struct HeatBone {
  int joint;           // the joint that owns this segment (a joint may own several)
  Eigen::Vector3d a, b;  // segment end points (a == b for a point bone)
};

struct HeatStats {
  int no_visible = 0;  // vertices that saw no bone (fell back to the nearest allowed one)
  int nonpositive_cot = 0;  // edges whose cotangent weight was clamped
  std::vector<int> no_visible_by_joint;  // [num_joints] fallback count by the nearest joint
};

// VERTS [V], TRIS [T][3]; writes W [V][num_joints] (rows sum to 1, entries >= 0).
mtc::Status bone_heat_weights(const std::vector<Eigen::Vector3d>& verts, const std::vector<std::array<int, 3>>& tris,
                              const std::vector<HeatBone>& bones, int num_joints,
                              const std::function<bool(int, int)>& allowed, std::vector<std::vector<double>>* W,
                              HeatStats* stats);

}  // namespace wt
