// app/cmd_capture.cpp — `mtc capture INPUT -o DIR`: the product. INPUT is an image
// (JPEG/PNG/BMP), a folder of frames, a Y4M file, "-" (Y4M on stdin: `ffmpeg -i clip.mp4 -f
// yuv4mpegpipe - | mtc capture - -o out/`) or an MJPEG AVI (io/frame_source.h). Every frame goes
// through capture::Capture (stage 1 + 2, capture/capture.h) and capture::Outputs
// (capture/outputs.h: params.jsonl, joints.csv, motion.bvh, motion.glb, --obj, --overlay).
//
// Exit codes: 0 all frames processed; 1 the run could not go on (unreadable input, a video that
// ends mid-frame, disk full, ...: every frame before it is written and the files are closed
// validly); 2 usage; 130 interrupted by SIGINT/SIGTERM (current frame finished, files closed).
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "app/commands.h"
#include "capture/capture.h"
#include "capture/outputs.h"
#include "core/image.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"

namespace {

volatile sig_atomic_t g_stop = 0;  // set by the signal handler only (async-signal-safe)
extern "C" void on_signal(int sig) { g_stop = sig; }

int usage() {
  std::fprintf(stderr,
               "usage: mtc capture INPUT -o DIR [options]\n"
               "  INPUT            image (jpg/png/bmp), folder of frames, Y4M file, - (Y4M on stdin), MJPEG AVI\n"
               "  -o DIR           output folder (params.jsonl, joints.csv, motion.bvh, motion.glb)\n"
               "  --upper-body     head-and-shoulders footage (paper Section 4.5)\n"
               "  --focal PX       focal length in pixels (default max(width, height))\n"
               "  --threads N      worker threads (1..64, default 2); output does not depend on it\n"
               "  --fps F          frame rate for inputs that carry none (images, folders) or to override\n"
               "  --start N        first frame (0-based)       --frames N   at most N frames\n"
               "  --obj            per-frame OBJ meshes (DIR/obj/)\n"
               "  --overlay        per-frame PNG overlays (DIR/overlay/) and DIR/overlay.avi\n"
               "  --body-net NET   lite | full | heavy (default full)\n"
               "  --models DIR     where the .mtcnet files are (default models, or $MTC_MODELS; an EMBED=1\n"
               "                   build defaults to embedded:, the weights linked in, no file opened)\n"
               "  --model M        body (models/body.mtcmodel, default) | skeleton (62 joints, proxy mesh)\n"
               "  --no-track       no stage-3 tracking refinement (default on for video with the body model)\n"
               "  --no-hands --no-face   skip those nets\n"
               "  --quiet          no progress line\n");
  return 2;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool parse_num(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == 0 && std::isfinite(*v);
}

int run(int argc, char** argv) {
  using namespace mtc;
  capture::CaptureOptions co;
  if (const char* m = std::getenv("MTC_MODELS")) co.models_dir = m;
  std::string input, outdir;
  int threads = 2;
  double fps = 0, start = 0, frames = -1;
  bool quiet = false, obj = false, overlay = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&](const char* what) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "mtc capture: %s needs a value\n", what);
        return nullptr;
      }
      return argv[++i];
    };
    auto num = [&](const char* what, double lo, double hi, double* out) -> bool {
      const char* v = val(what);
      if (!v) return false;
      if (!parse_num(v, out) || *out < lo || *out > hi) {
        std::fprintf(stderr, "mtc capture: %s %s: expected a number in [%g, %g]\n", what, v, lo, hi);
        return false;
      }
      return true;
    };
    const char* v = nullptr;
    double d = 0;
    if (a == "-o") {
      if (!(v = val("-o"))) return usage();
      outdir = v;
    } else if (a == "--upper-body") {
      co.upper_body = true;
    } else if (a == "--focal") {
      if (!num("--focal", 1, 1e6, &co.focal_px)) return 2;
    } else if (a == "--threads") {
      if (!num("--threads", 1, 64, &d)) return 2;
      threads = int(d);
    } else if (a == "--fps") {
      if (!num("--fps", 0.001, 1e4, &fps)) return 2;
    } else if (a == "--start") {
      if (!num("--start", 0, 1e9, &start)) return 2;
    } else if (a == "--frames") {
      if (!num("--frames", 1, 1e9, &frames)) return 2;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--obj") {
      obj = true;
    } else if (a == "--overlay") {
      overlay = true;
    } else if (a == "--body-net") {
      if (!(v = val("--body-net"))) return usage();
      co.body_net = v;
    } else if (a == "--models") {
      if (!(v = val("--models"))) return usage();
      co.models_dir = v;
    } else if (a == "--model") {
      if (!(v = val("--model"))) return usage();
      co.model = v;
    } else if (a == "--no-track") {
      co.track = false;
    } else if (a == "--no-hands") {
      co.hands = false;
    } else if (a == "--no-face") {
      co.face = false;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-' && a != "-") {
      std::fprintf(stderr, "mtc capture: unknown option %s\n", a.c_str());
      return usage();
    } else if (input.empty()) {
      input = a;
    } else {
      std::fprintf(stderr, "mtc capture: more than one input (%s, %s)\n", input.c_str(), a.c_str());
      return usage();
    }
  }
  if (input.empty() || outdir.empty()) return usage();

  io::FrameSourceOptions so;
  so.fps = fps;
  so.start = int64_t(start);
  so.max_frames = frames > 0 ? int64_t(frames) : -1;
  std::unique_ptr<io::FrameSource> src;
  Status st = io::open_frame_source(input, so, &src);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  co.video = std::strcmp(src->kind(), "image") != 0;
  ThreadPool pool(threads);
  capture::Capture cap;
  st = cap.init(co, src->width(), src->height(), &pool);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  if (co.track && co.video && !cap.tracking() && !quiet)
    std::fprintf(stderr, "mtc capture: note: stage 3 tracking needs the body model (--model body); running stages 1-2\n");
  int64_t expected = src->frame_count() >= 0 ? src->frame_count() - so.start : -1;
  if (expected >= 0 && so.max_frames > 0 && expected > so.max_frames) expected = so.max_frames;
  capture::OutputOptions oo;
  oo.dir = outdir;
  oo.obj = obj;
  oo.overlay = overlay;
  oo.fps = src->fps();
  oo.expected_frames = expected > 0 ? expected : 0;
  capture::Outputs out;
  st = out.open(oo, &cap);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }

  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;  // no SA_RESTART: a blocking read on stdin returns
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  ImageU8 frame;
  frame.reserve(src->width(), src->height(), 3);
  capture::FrameResult* res = new capture::FrameResult;  // ~10 KB: off the stack, once
  int64_t n = 0, n_person = 0, n_tracked = 0;
  double sum1 = 0, sum2 = 0, sum3 = 0, sum_out = 0, sum_det = 0, sum_body = 0, sum_hands = 0, sum_face = 0;
  const double t_start = now_s();
  Status fail;
  bool progress_open = false;
  while (!g_stop) {
    bool end = false;
    st = src->next(&frame, &end);
    if (g_stop) break;
    if (!st.ok()) {
      fail = st;
      break;
    }
    if (end) break;
    const int idx = int(src->frame_index());
    st = cap.process(frame, idx, res);
    if (!st.ok()) {
      fail = Status::Errorf("%s: %s", src->label().c_str(), st.message().c_str());
      break;
    }
    const double t0 = now_s();
    st = out.write(*res, frame);
    sum_out += (now_s() - t0) * 1000;
    if (!st.ok()) {
      fail = st;
      break;
    }
    ++n;
    n_person += res->person ? 1 : 0;
    n_tracked += res->tracked ? 1 : 0;
    sum1 += res->ms_stage1;
    sum2 += res->ms_stage2;
    sum3 += res->ms_stage3;
    const measure::FrontendTimes& ft = cap.frontend().times();
    sum_det += ft.detector, sum_body += ft.body, sum_hands += ft.hands, sum_face += ft.face;
    if (!quiet) {
      const double el = now_s() - t_start, rate = el > 0 ? n / el : 0;
      if (expected > 0) {
        const double eta = rate > 0 ? (expected - n) / rate : 0;
        std::fprintf(stderr, "\rframe %d (%lld/%lld)  %.1f fps  ETA %.0f s  %s   ", idx, (long long)n,
                     (long long)expected, rate, eta, res->person ? "person" : "nobody");
      } else {
        std::fprintf(stderr, "\rframe %d (%lld)  %.1f fps  %s   ", idx, (long long)n, rate,
                     res->person ? "person" : "nobody");
      }
      progress_open = true;
    }
  }
  delete res;
  if (progress_open) std::fprintf(stderr, "\n");
  const Status cst = out.close();
  const double el = now_s() - t_start;
  const double dn = n > 0 ? double(n) : 1.0;
  char stage3[64];
  if (cap.tracking())
    std::snprintf(stage3, sizeof stage3, "%.1f (%lld frames refined)", sum3 / dn, (long long)n_tracked);
  else
    std::snprintf(stage3, sizeof stage3, "off");
  std::fprintf(stderr,
               "mtc capture: %lld frames, %lld with a person, %.2f s (%.1f fps)\n"
               "  mean ms per frame: stage 1 %.1f (detector %.1f, body %.1f, hands %.1f, face %.1f), "
               "stage 2 %.1f, stage 3 %s, outputs %.1f\n",
               (long long)n, (long long)n_person, el, el > 0 ? n / el : 0.0, sum1 / dn, sum_det / dn, sum_body / dn,
               sum_hands / dn, sum_face / dn, sum2 / dn, stage3, sum_out / dn);
  if (n > 0 && n_person == 0)
    std::fprintf(stderr, "mtc capture: warning: no person found in any frame of %s\n", src->label().c_str());
  if (cst.ok()) {
    std::fprintf(stderr, "  wrote:");
    for (const std::string& f : out.files()) std::fprintf(stderr, " %s", f.c_str());
    std::fprintf(stderr, "\n");
  }
  int rc = 0;
  if (!fail.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n  (%lld frames before it were written)\n", fail.message().c_str(),
                 (long long)n);
    rc = 1;
  }
  if (!cst.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", cst.message().c_str());
    rc = 1;
  }
  if (g_stop) {
    std::fprintf(stderr, "mtc capture: interrupted by signal %d after %lld frames; outputs closed\n", int(g_stop),
                 (long long)n);
    rc = 130;
  }
  return rc;
}

mtc::app::Registrar reg{"capture", "images / folders / Y4M / MJPEG AVI -> params.jsonl, joints.csv, BVH, glTF, OBJ, overlays",
                        &run};

}  // namespace
