// capture/retarget.h — names and rest poses that retargeting tools recognise, for the 62-joint
// skeleton of model/body_model.h (body 0..21, left hand 22..41, right hand 42..61).
//
// Naming schemes (SkeletonNames):
//   mtc     the model's own names (hip_l, shoulder_l = upper arm, l_index1, ...).
//   mixamo  Mixamo's (without the "mixamorig:" prefix): Hips, Spine, Spine1, Spine2, Neck, Head,
//           LeftShoulder (the clavicle), LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg,
//           LeftFoot, LeftToeBase, LeftHandThumb1..4, LeftHandIndex1..4, ..., LeftHandPinky1..4
//           (4 = the fingertip, as Mixamo rigs name it).
//   unity   Unity's HumanBodyBones: Hips, Spine, Chest, UpperChest, Neck, Head, LeftShoulder,
//           LeftUpperArm, LeftLowerArm, LeftHand, LeftUpperLeg, LeftLowerLeg, LeftFoot, LeftToes,
//           LeftThumbProximal/Intermediate/Distal, ... LeftLittle...; the fingertips, which
//           HumanBodyBones lacks, are LeftThumbTip, LeftIndexTip, ... (is_humanoid_bone false).
// Left and right are the person's own.
//
// T-pose rest (tpose_rest): per joint a rest rotation B_j (in the axes of the given offsets)
// that turns each arm bone to point straight out sideways (person's left +X, right −X) and
// each leg bone straight down; the hand and foot follow their wrist and ankle rigidly. The
// new rest offsets are o'_j = B_parent o_j and a local rotation R_j relative to the model's
// A-pose rest becomes R'_j = B_parent R_j B_jᵀ relative to the T-pose (the same posed bones:
// global rotations Rg'_j = Rg_j B_jᵀ and the joint positions are unchanged).
#pragma once
#include <string>
#include <vector>

#include "io/desc.h"

namespace mtc {
namespace capture {

enum class SkeletonNames { kMtc, kMixamo, kUnity };

// false for an unknown NAME.
bool parse_skeleton_names(const std::string& name, SkeletonNames* out);
// Name of joint J (0..61) in SCHEME.
const char* joint_name(SkeletonNames scheme, int j);
// Fingertips (3 + 4k of each hand block): leaves that carry no rotation of their own.
bool is_fingertip(int j);
// true when joint J's Unity name is a HumanBodyBones member (everything but the fingertips).
inline bool is_humanoid_bone(int j) { return !is_fingertip(j); }

// B_j (row-major 3x3 each, J x 9) for SKEL (62 joints, offsets in camera axes or model axes:
// DOWN is the rest's down direction, (0, 1, 0) for camera axes, (0, −1, 0) for model axes).
void tpose_rest(const io::SkeletonDesc& skel, const double down[3], std::vector<double>* B);
// Offsets of the T-pose rest: o'_j = B_parent o_j.
void tpose_offsets(const io::SkeletonDesc& skel, const std::vector<double>& B, io::SkeletonDesc* out);
// R'_j = B_parent R_j B_jᵀ for every frame of MOTION (RotationKind::Matrix), in place.
void tpose_motion(const io::SkeletonDesc& skel, const std::vector<double>& B, io::MotionFrames* motion);

}  // namespace capture
}  // namespace mtc
