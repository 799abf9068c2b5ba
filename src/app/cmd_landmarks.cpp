// app/cmd_landmarks.cpp — `mtc landmarks INPUT -o DIR`: stage 1 alone. For every frame of INPUT
// (an image, a folder of frames, a Y4M/MJPEG-AVI video; io/frame_source.h) writes
//   DIR/frame_NNNNNN.json   Measurements, schema "mtc.measurements/1" (measure/measurements.cpp)
//   DIR/frame_NNNNNN.png    overlay: skeleton, hands, face mesh, part orientations, ROIs
// and prints per-frame timings. Consecutive frames are a video: ROIs are tracked.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "app/commands.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"
#include "io/image_codec.h"
#include "measure/frontend.h"
#include "measure/overlay.h"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: mtc landmarks INPUT -o DIR [--body-net lite|full|heavy] [--hand-net lite|full]\n"
               "       [--models DIR] [--threads N] [--no-hands] [--no-face] [--no-tracking]\n"
               "       [--no-heatmap-refine] [--max-frames N] [--no-overlay]\n");
  return 2;
}

int run(int argc, char** argv) {
  using namespace mtc;
  measure::FrontendOptions opt;
  std::string input, outdir;
  int threads = 1;
  long max_frames = -1;
  bool overlay = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&](const char* what) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "mtc landmarks: %s needs a value\n", what);
        return nullptr;
      }
      return argv[++i];
    };
    const char* v = nullptr;
    if (a == "-o") {
      if (!(v = val("-o"))) return usage();
      outdir = v;
    } else if (a == "--body-net") {
      if (!(v = val("--body-net"))) return usage();
      opt.body_net = v;
    } else if (a == "--hand-net") {
      if (!(v = val("--hand-net"))) return usage();
      opt.hand_net = v;
    } else if (a == "--models") {
      if (!(v = val("--models"))) return usage();
      opt.models_dir = v;
    } else if (a == "--threads") {
      if (!(v = val("--threads"))) return usage();
      threads = std::atoi(v);
      if (threads < 1 || threads > 64) {
        std::fprintf(stderr, "mtc landmarks: --threads %s: expected 1..64\n", v);
        return 2;
      }
    } else if (a == "--max-frames") {
      if (!(v = val("--max-frames"))) return usage();
      max_frames = std::atol(v);
    } else if (a == "--no-hands") {
      opt.hands = false;
    } else if (a == "--no-face") {
      opt.face = false;
    } else if (a == "--no-tracking") {
      opt.tracking = false;
    } else if (a == "--no-heatmap-refine") {
      opt.heatmap_refine = false;
    } else if (a == "--no-overlay") {
      overlay = false;
    } else if (!a.empty() && a[0] == '-' && a != "-") {
      std::fprintf(stderr, "mtc landmarks: unknown option %s\n", a.c_str());
      return usage();
    } else if (input.empty()) {
      input = a;
    } else {
      return usage();
    }
  }
  if (input.empty() || outdir.empty()) return usage();
  const std::string mk = "mkdir -p '" + outdir + "'";
  if (outdir.find('\'') != std::string::npos || std::system(mk.c_str()) != 0) {
    std::fprintf(stderr, "mtc landmarks: cannot create output folder %s\n", outdir.c_str());
    return 1;
  }
  ThreadPool pool(threads);
  measure::Frontend fe;
  Status st = fe.init(opt, &pool);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  io::FrameSourceOptions so;
  so.max_frames = max_frames;
  std::unique_ptr<io::FrameSource> src;
  st = io::open_frame_source(input, so, &src);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  ImageU8 frame, canvas;
  frame.reserve(src->width(), src->height(), 3);
  canvas.reserve(src->width(), src->height(), 3);
  measure::Measurements m;
  double sum_tracked = 0;
  int n_tracked = 0, n = 0;
  for (;;) {
    bool end = false;
    st = src->next(&frame, &end);
    if (!st.ok()) break;
    if (end) break;
    const int idx = int(src->frame_index());
    st = fe.process(frame, idx, &m);
    if (!st.ok()) break;
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%06d", idx);
    const std::string base = outdir + name;
    FILE* f = std::fopen((base + ".json").c_str(), "wb");
    if (!f) {
      st = Status::Errorf("%s.json: cannot write", base.c_str());
      break;
    }
    const std::string js = measure::to_json(m);
    const bool wrote = std::fwrite(js.data(), 1, js.size(), f) == js.size();
    if (std::fclose(f) != 0 || !wrote) {
      st = Status::Errorf("%s.json: write failed", base.c_str());
      break;
    }
    if (overlay) {
      canvas.reset(frame.width(), frame.height(), 3);
      std::memcpy(canvas.data(), frame.data(), frame.size());
      if (fe.body_roi_valid) measure::draw_roi(&canvas, fe.body_roi, {255, 255, 0});
      for (int s = 0; s < 2; ++s)
        if (fe.hand_roi_valid[s]) measure::draw_roi(&canvas, fe.hand_roi[s], {255, 128, 0});
      if (fe.face_roi_valid) measure::draw_roi(&canvas, fe.face_roi, {128, 255, 255});
      measure::draw_measurements(&canvas, m, 0.5f);
      st = io::write_png(base + ".png", canvas);
      if (!st.ok()) break;
    }
    const measure::FrontendTimes& t = fe.times();
    std::printf("frame %d: body %s hands %s/%s face %s | %.1f ms (%s: detector %.1f body %.1f hands %.1f face %.1f)\n",
                idx, m.body_found ? "yes" : "no", m.hand[0].found ? "L" : "-", m.hand[1].found ? "R" : "-",
                m.face_found ? "yes" : "no", t.total, t.detected ? "detected" : "tracked", t.detector, t.body,
                t.hands, t.face);
    if (!t.detected && m.body_found) {
      sum_tracked += t.total;
      ++n_tracked;
    }
    ++n;
  }
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  std::printf("%d frames -> %s", n, outdir.c_str());
  if (n_tracked) std::printf("; tracked frames: mean %.1f ms (%d threads)", sum_tracked / n_tracked, threads);
  std::printf("\n");
  return 0;
}

mtc::app::Registrar reg{"landmarks", "stage 1 only: body/hand/face landmarks + part orientations per frame (JSON + overlay PNG)", &run};

}  // namespace
