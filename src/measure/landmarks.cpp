// measure/landmarks.cpp — face-mesh contour groups (vertex lists of MediaPipe's canonical face
// topology; subject's left = the side of vertex 263).
#include "measure/landmarks.h"

namespace mtc {
namespace measure {

const int kFaceOvalContour[] = {10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400,
                                377, 152, 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67,
                                109, 10, -1};
const int kFaceLipsOuterContour[] = {61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37,
                                     39, 40, 185, 61, -1};
const int kFaceLeftEyeContour[] = {263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466,
                                   263, -1};
const int kFaceRightEyeContour[] = {33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246, 33, -1};
const int kFaceLeftEyebrowContour[] = {276, 283, 282, 295, 285, 300, 293, 334, 296, 336, -1};
const int kFaceRightEyebrowContour[] = {46, 53, 52, 65, 55, 70, 63, 105, 66, 107, -1};

}  // namespace measure
}  // namespace mtc
