// measure/landmarks.h — named landmark indices of the nets stage 1 runs, so no code uses bare
// numbers. Index meaning is fixed by the nets (Google's BlazePose GHUM 3D, hand landmark, face
// mesh, as `make models` converts them), documented in MediaPipe's pose/hand/face topology notes.
// "Left"/"right" are the subject's own sides throughout mtc.
#pragma once

namespace mtc {
namespace measure {

// BlazePose: 33 body landmarks, then 6 auxiliary outputs of the net (ld_3d has 39 rows).
enum BodyLm : int {
  kNose = 0,
  kLeftEyeInner, kLeftEye, kLeftEyeOuter,
  kRightEyeInner, kRightEye, kRightEyeOuter,
  kLeftEar, kRightEar,
  kMouthLeft, kMouthRight,
  kLeftShoulder, kRightShoulder,
  kLeftElbow, kRightElbow,
  kLeftWrist, kRightWrist,
  kLeftPinky, kRightPinky,   // pinky knuckle (MCP)
  kLeftIndex, kRightIndex,   // index knuckle (MCP)
  kLeftThumb, kRightThumb,
  kLeftHip, kRightHip,
  kLeftKnee, kRightKnee,
  kLeftAnkle, kRightAnkle,
  kLeftHeel, kRightHeel,
  kLeftFootIndex, kRightFootIndex,  // big-toe tip
  kBodyCount,  // 33
  // auxiliary rows of ld_3d: the alignment pair the net re-predicts for next-frame tracking
  kAuxHipCentre = 33,  // centre of the hips (same keypoint as the detector's first keypoint)
  kAuxScalePoint = 34, // end of the "Vitruvian" radius vector (scale + rotation)
  kBodyNetRows = 39
};

// Hand landmark net: 21 points, wrist then 4 per finger from the base outwards.
enum HandLm : int {
  kWrist = 0,
  kThumbCmc, kThumbMcp, kThumbIp, kThumbTip,
  kIndexMcp, kIndexPip, kIndexDip, kIndexTip,
  kMiddleMcp, kMiddlePip, kMiddleDip, kMiddleTip,
  kRingMcp, kRingPip, kRingDip, kRingTip,
  kPinkyMcp, kPinkyPip, kPinkyDip, kPinkyTip,
  kHandCount  // 21
};

// Face mesh: 468 vertices of MediaPipe's canonical face topology. Named vertices used by mtc
// (ROI alignment, fitting, drawing); groups below list contour vertices.
enum FaceLm : int {
  kFaceNoseTip = 1,
  kFaceRightEyeOuterCorner = 33,   // subject's right eye, outer corner
  kFaceRightEyeInnerCorner = 133,
  kFaceLeftEyeInnerCorner = 362,
  kFaceLeftEyeOuterCorner = 263,
  kFaceUpperLipTop = 0,
  kFaceLowerLipBottom = 17,
  kFaceMouthRightCorner = 61,
  kFaceMouthLeftCorner = 291,
  kFaceChin = 152,
  kFaceForehead = 10,
  kFaceCount = 468
};

// Face contour groups (closed or open polylines over face-mesh vertices), for drawing and for
// fitting terms that weight regions. Each list is terminated by -1.
extern const int kFaceOvalContour[];
extern const int kFaceLipsOuterContour[];
extern const int kFaceLeftEyeContour[];
extern const int kFaceRightEyeContour[];
extern const int kFaceLeftEyebrowContour[];
extern const int kFaceRightEyebrowContour[];

}  // namespace measure
}  // namespace mtc
