// tests/capture_support.h — capture options shared by the tests that fit bodies only.
#pragma once
#include <string>

#include "capture/capture.h"
#include "support.h"

namespace mtc_test {

// Options for a body-only capture: the folder of models/body.mtcmodel (`make models`; empty, with
// a doctest failure naming it, when missing), no texture tracker, no hand or face nets; a video
// at FPS frames per second when VIDEO.
inline mtc::capture::CaptureOptions body_only_options(bool video, double fps) {
  mtc::capture::CaptureOptions co;
  const std::string model = model_path("body.mtcmodel");
  co.models_dir = model.empty() ? std::string() : model.substr(0, model.rfind('/'));
  co.video = video;
  co.fps = fps;
  co.track = false;
  co.hands = co.face = false;
  return co;
}

}  // namespace mtc_test
