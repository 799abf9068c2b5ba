// tools/people_eval/detect_list.cpp — the person detector's full set of detections on images,
// as mtc's several-people path uses it. Not part of mtc: tools/people_eval/detections.sh sets it
// beside MoveNet MultiPose (movenet_tfjs.js).
//
// usage: detect_list MODELS_DIR MIN_SCORE IMAGE...
// Prints per image and pass (`whole`: measure::Frontend::detect_people on the letterboxed frame;
// `tiled`: detect_people_tiled with 2 tile rows, what capture::People runs) one line per
// detection: `det FILE ours-PASS SCORE XMIN YMIN XMAX YMAX`, the box being the axis-aligned bounds
// of the body net's alignment ROI (image px), i.e. where the detector says the whole body is.
// And `ours-movenet`: MoveNet MultiPose through mtc's own forward pass and decoding
// (measure::MoveNet, at the converted net's 256 x 256 input), its box.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "io/image_codec.h"
#include "measure/frontend.h"
#include "measure/movenet.h"

using namespace mtc;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: detect_list MODELS_DIR MIN_SCORE IMAGE...\n");
    return 2;
  }
  measure::FrontendOptions opt;
  opt.models_dir = argv[1];
  const float min_score = float(std::atof(argv[2]));
  measure::Frontend fe;
  Status st = fe.init(opt, nullptr);
  if (!st.ok()) {
    std::fprintf(stderr, "detect_list: %s\n", st.message().c_str());
    return 1;
  }
  measure::MoveNet mn;
  if (!(st = mn.init(opt.models_dir, nullptr)).ok()) {
    std::fprintf(stderr, "detect_list: %s\n", st.message().c_str());
    return 1;
  }
  static measure::PersonDetection det[measure::kMaxDetections];
  for (int i = 3; i < argc; ++i) {
    ImageU8 img;
    if (!(st = io::read_image(argv[i], &img)).ok()) {
      std::fprintf(stderr, "detect_list: %s\n", st.message().c_str());
      return 1;
    }
    std::string name = argv[i];
    name = name.substr(name.rfind('/') + 1);
    for (int pass = 0; pass < 2; ++pass) {
      int n = 0;
      if (!(st = fe.detect_people_tiled(img, min_score, pass ? 2 : 0, det, measure::kMaxDetections, &n)).ok()) {
        std::fprintf(stderr, "detect_list: %s: %s\n", argv[i], st.message().c_str());
        return 1;
      }
      for (int d = 0; d < n; ++d) {
        const measure::RotatedRect& r = det[d].roi;
        const float c = std::fabs(std::cos(r.rotation)), s = std::fabs(std::sin(r.rotation));
        const float hw = 0.5f * (r.w * c + r.h * s), hh = 0.5f * (r.w * s + r.h * c);
        std::printf("det %s ours-%s %.4f %.1f %.1f %.1f %.1f\n", name.c_str(), pass ? "tiled" : "whole", det[d].score,
                    r.cx - hw, r.cy - hh, r.cx + hw, r.cy + hh);
      }
    }
    measure::MoveNetPerson mp[measure::kMoveNetPeople];
    int n = 0;
    if (!(st = mn.detect(img, 0.f, mp, &n)).ok()) {
      std::fprintf(stderr, "detect_list: %s: %s\n", argv[i], st.message().c_str());
      return 1;
    }
    for (int d = 0; d < n; ++d)
      std::printf("det %s ours-movenet %.4f %.1f %.1f %.1f %.1f\n", name.c_str(), mp[d].score, mp[d].xmin, mp[d].ymin,
                  mp[d].xmax, mp[d].ymax);
  }
  return 0;
}
