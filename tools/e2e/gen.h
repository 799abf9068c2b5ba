// tools/e2e/gen.h — the rendered benchmark's scenes: which clips, under which conditions, and the
// files Blender (tools/e2e/render.py) renders them from. Used by tools/e2e/e2e.cpp (`e2e gen`).
//
// A clip is a segment of a CMU BVH (every 4th frame of 120 Hz: 30 fps) retargeted onto the body
// model (tools/track_eval/cmu_retarget.h), with one body shape φ, finger poses drawn from the
// hand prior and expressions σ drawn at random (both interpolated over the clip), filmed by a
// static camera placed around the subject. World frame of a clip (metres): the retarget's camera
// frame moved so the pelvis's mean lies at the origin (x right, y down, z away from the frontal
// camera; the subject faces −z at the clip's first frame; the floor is y = floor_y).
// Camera: distance d from an aim point, azimuth a (0: in front of the subject, 90: on the
// subject's left), elevation e (camera above the aim point), looking at it, no roll.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace mtc {
namespace e2e {

struct ClipSpec {
  std::string name;        // c00, c01, ...
  std::string part;        // tuning | heldout
  std::string bvh;         // 01_01.bvh | 01_03.bvh (a file name under tools/assets.sh)
  int first = 0;           // first BVH frame (120 Hz)
  int frames = 10;         // output frames (every 4th BVH frame)
  double azimuth = 0, elevation = 5, distance = 3;  // degrees, degrees, metres (camera to aim point)
  int width = 640, height = 480;
  double focal_factor = 1;  // focal = factor x max(W, H)
  int cut = 0;             // 0 full body, 1 the image's lower edge at the knees, 2 at the waist
  bool occluder = false;   // a box between camera and subject, in front of the legs
  std::string light;       // sun | indoor
  std::string background;  // photo file name (tools/assets.sh)
  uint64_t seed = 1;       // shape, hands, σ, clothing, skin, lights
};

// Backgrounds and motions of each part (the split, see docs/e2e.md): tuning = 01_01 with
// building/leuvenA/aero1 and shape seeds 1000+; held-out = 01_03 with home/leuvenB/aero3 and
// shape seeds 2000+.
inline std::vector<ClipSpec> subset_clips() {
  // name part bvh first frames az el dist W H focal cut occl light bg seed
  std::vector<ClipSpec> v = {
      {"c00", "tuning", "01_01.bvh", 240, 8, 0, 5, 3.0, 640, 480, 1.0, 0, false, "sun", "building.jpg", 1001},
      {"c01", "tuning", "01_01.bvh", 640, 8, 180, 10, 4.5, 1280, 720, 1.3, 0, false, "indoor", "leuvenA.jpg", 1002},
      {"c02", "tuning", "01_01.bvh", 1280, 8, 90, 35, 6.0, 640, 480, 1.2, 0, false, "sun", "aero1.jpg", 1003},
      {"c03", "tuning", "01_01.bvh", 1920, 8, 30, 3, 1.8, 640, 480, 0.8, 1, true, "indoor", "building.jpg", 1004},
      {"c04", "heldout", "01_03.bvh", 240, 8, 20, 5, 3.5, 640, 480, 1.1, 0, false, "sun", "home.jpg", 2001},
      {"c05", "heldout", "01_03.bvh", 1000, 8, 200, 15, 2.5, 640, 480, 0.9, 0, true, "indoor", "leuvenB.jpg", 2002},
      {"c06", "heldout", "01_03.bvh", 2000, 8, 270, 40, 7.5, 1280, 720, 1.6, 0, false, "sun", "aero3.jpg", 2003},
      {"c07", "heldout", "01_03.bvh", 3000, 8, 330, 5, 1.6, 640, 480, 0.8, 2, false, "indoor", "home.jpg", 2004},
      // Six more held-out clips, so that each viewpoint and elevation bin of the held-out part has
      // more than one clip: 2 back views, 2 sides, a frontal high elevation, one far (6 m).
      {"c08", "heldout", "01_03.bvh", 400, 8, 160, 10, 3.0, 640, 480, 1.0, 0, false, "sun", "leuvenB.jpg", 2005},
      {"c09", "heldout", "01_03.bvh", 1400, 8, 100, 25, 4.0, 640, 480, 1.2, 0, false, "indoor", "aero3.jpg", 2006},
      {"c10", "heldout", "01_03.bvh", 2400, 8, 0, 50, 5.0, 640, 480, 1.4, 0, false, "sun", "home.jpg", 2007},
      {"c11", "heldout", "01_03.bvh", 3400, 8, 230, 5, 6.0, 640, 480, 1.5, 0, false, "indoor", "leuvenB.jpg", 2008},
      {"c12", "heldout", "01_03.bvh", 3800, 8, 300, 20, 2.2, 640, 480, 0.9, 0, false, "sun", "aero3.jpg", 2009},
      {"c13", "heldout", "01_03.bvh", 4200, 8, 180, 30, 3.5, 640, 480, 1.1, 0, false, "indoor", "home.jpg", 2010},
  };
  return v;
}

// More tuning clips (`e2e gen --tuning-extra`, TUNE=1 make eval-e2e): the subset's tuning part
// has 3 views a fitting setting can be chosen on; these add 6 clips of 8 frames of the tuning
// motion, backgrounds and shape seeds, spread over azimuth (3 back views) and elevation, at
// 640x480 so they render in minutes. Never used to report: only to choose settings.
inline std::vector<ClipSpec> tuning_extra_clips() {
  // name part bvh first frames az el dist W H focal cut occl light bg seed
  return {
      {"u00", "tuning", "01_01.bvh", 100, 8, 150, 10, 3.5, 640, 480, 1.0, 0, false, "sun", "leuvenA.jpg", 1005},
      {"u01", "tuning", "01_01.bvh", 500, 8, 225, 20, 5.0, 640, 480, 1.4, 0, false, "indoor", "aero1.jpg", 1006},
      {"u02", "tuning", "01_01.bvh", 900, 8, 300, 0, 2.6, 640, 480, 0.9, 0, false, "sun", "building.jpg", 1007},
      {"u03", "tuning", "01_01.bvh", 1500, 8, 170, 30, 4.0, 640, 480, 1.2, 0, false, "indoor", "leuvenA.jpg", 1008},
      {"u04", "tuning", "01_01.bvh", 2100, 8, 60, 5, 3.0, 640, 480, 1.0, 0, false, "sun", "aero1.jpg", 1009},
      {"u05", "tuning", "01_01.bvh", 2500, 8, 200, 45, 6.0, 640, 480, 1.5, 0, false, "indoor", "building.jpg", 1010},
  };
}

// The clip behind tests/test_e2e.cpp's fixture (fixtures/e2e/, tools/e2e/make_fixture.sh): 3
// frames at 320x240 of a held-out motion, a three-quarter front view.
inline std::vector<ClipSpec> fixture_clips() {
  return {{"t00", "heldout", "01_03.bvh", 600, 3, 25, 8, 2.6, 320, 240, 1.0, 0, false, "sun", "home.jpg", 3001}};
}

}  // namespace e2e
}  // namespace mtc
