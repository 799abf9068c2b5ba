// app/cmd_landmarks.cpp — `mtc landmarks INPUT -o DIR`: stage 1 alone. For every frame of INPUT
// (an image, a folder of frames, a Y4M/MJPEG-AVI video; io/frame_source.h) writes
//   DIR/frame_NNNNNN.json   Measurements, schema "mtc.measurements/1" (measure/measurements.cpp)
//   DIR/frame_NNNNNN.png    overlay: skeleton, hands, face mesh, part orientations, ROIs
// and prints per-frame timings. Consecutive frames are a video: ROIs are tracked.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "app/commands.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"
#include "io/image_codec.h"
#include "measure/frontend.h"
#include "measure/holistic_fixture.h"
#include "measure/overlay.h"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: mtc landmarks INPUT -o DIR [--body-net lite|full|heavy] [--hand-net lite|full]\n"
               "       [--models DIR] [--threads N] [--no-hands] [--no-face] [--no-tracking]\n"
               "       [--no-heatmap-refine] [--max-frames N] [--no-overlay] [--roi-refine N]\n"
               "       [--part-roi-refine N] [--no-roi-smoothing] [--fps F] [--detector NAME] [--compare HOLISTIC.txt]\n"
               "--detector: person detector models/NAME.mtcnet (default blazepose-detector-holistic, the\n"
               "           weights Holistic runs; blazepose-detector = the TFJS export, use --roi-refine 1)\n"
               "--fps: frame rate of a folder of frames (timestamps for the body ROI smoothing;\n"
               "       videos carry their own, default 30)\n"
               "--compare: per-frame agreement with MediaPipe Holistic reference landmarks\n"
               "           (fixtures/holistic/*.txt from tools/holistic_peer/run.sh), frame i <-> block i\n");
  return 2;
}

int run(int argc, char** argv) {
  using namespace mtc;
  measure::FrontendOptions opt;
  std::string input, outdir;
  int threads = 1;
  long max_frames = -1;
  bool overlay = true;
  double fps = 0;
  std::string compare;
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
    } else if (a == "--compare") {
      if (!(v = val("--compare"))) return usage();
      compare = v;
    } else if (a == "--no-hands") {
      opt.hands = false;
    } else if (a == "--no-face") {
      opt.face = false;
    } else if (a == "--no-tracking") {
      opt.tracking = false;
    } else if (a == "--no-heatmap-refine") {
      opt.heatmap_refine = false;
    } else if (a == "--part-roi-refine") {
      if (!(v = val("--part-roi-refine"))) return usage();
      opt.refine_part_roi = std::atoi(v);
    } else if (a == "--roi-refine") {
      if (!(v = val("--roi-refine"))) return usage();
      opt.refine_detected_roi = std::atoi(v);
    } else if (a == "--detector") {
      if (!(v = val("--detector"))) return usage();
      opt.detector = v;
    } else if (a == "--no-roi-smoothing") {
      opt.smooth_body_roi = false;
    } else if (a == "--fps") {
      if (!(v = val("--fps"))) return usage();
      fps = std::atof(v);
      if (!(fps > 0 && fps < 1e4)) {
        std::fprintf(stderr, "mtc landmarks: --fps %s: expected a positive frame rate\n", v);
        return 2;
      }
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
  io::FrameSourceOptions so;
  so.max_frames = max_frames;
  so.fps = fps;
  std::unique_ptr<io::FrameSource> src;
  Status st = io::open_frame_source(input, so, &src);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  if (std::strcmp(src->kind(), "image") == 0) opt.tracking = false;  // a still: no next frame
  ThreadPool pool(threads);
  measure::Frontend fe;
  st = fe.init(opt, &pool);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  std::vector<measure::HolisticFrame> refs;
  int nref = 0;
  if (!compare.empty()) {
    refs.resize(5000);
    st = measure::load_holistic_frames(compare, refs.data(), int(refs.size()), &nref);
    if (!st.ok()) {
      std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
      return 1;
    }
  }
  double sum_body = 0, sum_hand = 0, sum_face = 0, sum_peer_ms = 0;
  int n_body = 0, n_hand = 0, n_face = 0, n_same = 0, n_cmp = 0, n_peer = 0;
  ImageU8 frame, canvas;
  frame.reserve(src->width(), src->height(), 3);
  canvas.reserve(src->width(), src->height(), 3);
  measure::Measurements m;
  double sum_tracked = 0;
  std::vector<double> wall_ms, cpu_ms, est_ms;  // tracked frames
  int n_tracked = 0, n = 0;
  for (;;) {
    bool end = false;
    st = src->next(&frame, &end);
    if (!st.ok()) break;
    if (end) break;
    const int idx = int(src->frame_index());
    st = fe.process(frame, idx, &m, src->fps() > 0 ? idx / src->fps() : -1.0);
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
    std::printf("frame %d: body %s hands %s/%s face %s | %.1f ms (%s: detector %.1f body %.1f hands %.1f face %.1f; "
                "cpu %.1f ms%s)\n",
                idx, m.body_found ? "yes" : "no", m.hand[0].found ? "L" : "-", m.hand[1].found ? "R" : "-",
                m.face_found ? "yes" : "no", t.total, t.detected ? "detected" : "tracked", t.detector, t.body,
                t.hands, t.face, t.cpu, t.concurrent ? ", nets concurrent" : "");
    if (n < nref) {
      const measure::HolisticFrame& r = refs[size_t(n)];
      const measure::Agreement ag = measure::compare_with_holistic(m, r, 0.5f);
      ++n_cmp;
      n_same += ag.same_found ? 1 : 0;
      if (n > 0) {
        sum_peer_ms += r.send_ms;
        ++n_peer;
      }
      std::printf("  vs holistic %s: body %.2f%% of box h (%d kp)", r.name.c_str(),
                  ag.body_box_h > 0 ? 100 * ag.body_mean_px / ag.body_box_h : 0.0, ag.body_n);
      if (ag.body_n) {
        sum_body += ag.body_mean_px / ag.body_box_h;
        ++n_body;
      }
      for (int s2 = 0; s2 < 2; ++s2)
        if (ag.hand_n[s2]) {
          std::printf(" hand%c %.2f%%", s2 ? 'R' : 'L', 100 * ag.hand_mean_px[s2] / ag.hand_box[s2]);
          sum_hand += ag.hand_mean_px[s2] / ag.hand_box[s2];
          ++n_hand;
        }
      if (ag.face_box > 0) {
        std::printf(" face %.2f%%", 100 * ag.face_mean_px / ag.face_box);
        sum_face += ag.face_mean_px / ag.face_box;
        ++n_face;
      }
      std::printf(" %s%s (peer %.1f ms)\n", ag.same_found ? "same parts" : "DIFFERENT: ", ag.found_note.c_str(),
                  r.send_ms);
    }
    std::fflush(stdout);
    if (!t.detected && m.body_found) {
      sum_tracked += t.total;
      ++n_tracked;
      wall_ms.push_back(t.total);
      cpu_ms.push_back(t.cpu);
      if (t.concurrent) {
        // idle-machine wall estimate: the tasks (in their queue order) greedily on THREADS
        // workers, plus the calling thread's CPU time outside them (the serial part)
        double busy[64] = {0}, tasks = 0;
        for (int k = 0; k < 4; ++k) {
          if (t.task_cpu[k] <= 0) continue;
          int w = 0;
          for (int j = 1; j < threads; ++j)
            if (busy[j] < busy[w]) w = j;
          busy[w] += t.task_cpu[k];
          tasks += t.task_cpu[k];
        }
        double span = 0;
        for (int j = 0; j < threads; ++j) span = std::max(span, busy[j]);
        (void)tasks;
        est_ms.push_back(span + t.serial_cpu);
      }
    }
    ++n;
  }
  if (!st.ok()) {
    std::fprintf(stderr, "mtc landmarks: %s\n", st.message().c_str());
    return 1;
  }
  std::printf("%d frames -> %s", n, outdir.c_str());
  if (n_tracked) {
    std::sort(wall_ms.begin(), wall_ms.end());
    std::sort(cpu_ms.begin(), cpu_ms.end());
    std::printf("; tracked frames: mean %.1f ms (%d threads), median wall %.1f ms, median cpu %.1f ms (all threads)",
                sum_tracked / n_tracked, threads, wall_ms[wall_ms.size() / 2], cpu_ms[cpu_ms.size() / 2]);
    if (!est_ms.empty()) {
      std::sort(est_ms.begin(), est_ms.end());
      std::printf(", concurrent nets: median wall estimated from task CPU times %.1f ms", est_ms[est_ms.size() / 2]);
    }
  }
  std::printf("\n");
  if (n_cmp)
    std::printf("vs holistic over %d frames: body mean %.2f%% of box height (%d frames), hands %.2f%% of box (%d), "
                "face %.2f%% of box (%d), same parts found in %d/%d; peer mean %.1f ms/frame after the first\n",
                n_cmp, n_body ? 100 * sum_body / n_body : 0.0, n_body, n_hand ? 100 * sum_hand / n_hand : 0.0, n_hand,
                n_face ? 100 * sum_face / n_face : 0.0, n_face, n_same, n_cmp, n_peer ? sum_peer_ms / n_peer : 0.0);
  return 0;
}

mtc::app::Registrar reg{"landmarks", "stage 1 only: body/hand/face landmarks + part orientations per frame (JSON + overlay PNG)", &run};

}  // namespace
